"""PG-Meta-MORL and baselines on a batched multi-objective PPO core."""

__version__ = "0.1.0"
