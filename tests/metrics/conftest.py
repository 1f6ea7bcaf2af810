"""Shared test settings for mo-metrics."""

from hypothesis import HealthCheck, settings

# Property tests stay fast and deterministic in CI: a modest number of examples, no deadline
# (the first call of a code path can be slow on a loaded machine), no example database files.
settings.register_profile(
    "mo-metrics",
    max_examples=100,
    deadline=None,
    database=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)
