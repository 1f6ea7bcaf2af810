"""The seven PGMORL multi-objective MuJoCo environments."""

__version__ = "0.1.0"
