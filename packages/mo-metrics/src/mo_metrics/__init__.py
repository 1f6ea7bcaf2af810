"""Multi-objective quality indicators for MORL, numpy only."""

__version__ = "0.1.0"
