"""Settings of the whole test suite: the one hypothesis profile, registered and loaded here."""

try:
    from hypothesis import HealthCheck, settings
except ModuleNotFoundError:  # the envs and ray tox envs install no hypothesis: no property tests
    pass
else:
    # Property tests stay fast and deterministic in CI: a modest number of examples, no deadline
    # (the first call of a code path can be slow on a loaded machine), no example database files.
    settings.register_profile(
        "pgmm-tests",
        max_examples=100,
        deadline=None,
        database=None,
        derandomize=True,
        suppress_health_check=[HealthCheck.too_slow],
    )
    settings.load_profile("pgmm-tests")
