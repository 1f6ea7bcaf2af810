"""Shared settings and helpers of the pgmm-algo tests."""

import numpy as np
import pytest
import torch

from pgmm.nets import StackedPolicy
from pgmm.ppo import PPOBatch

# One intra-op thread, as the package's default config: faster for these small networks on a
# shared machine, and the results do not depend on the thread count.
torch.set_num_threads(1)


def random_batch(k, s, generator, obs_dim=4, act_dim=2, m=2) -> PPOBatch:
    """K policies' worth of S random PPO samples (float64 observations, as from rollouts)."""
    return PPOBatch(
        obs=torch.randn(k, s, obs_dim, generator=generator, dtype=torch.float64),
        actions=torch.randn(k, s, act_dim, generator=generator),
        log_prob=torch.randn(k, s, generator=generator) - 2.5,
        advantages=torch.randn(k, s, generator=generator),
        returns=torch.randn(k, s, m, generator=generator),
    )


def make_constant_policy(directions, *, reward_dim: int = 2) -> StackedPolicy:
    """A stack for the toy env whose policy k always pushes along ``directions[k]``.

    The action mean is the constant ``directions[k]`` and the std is e^-20, so sampled
    actions equal the mean to float precision.
    """
    directions = np.asarray(directions, dtype=np.float32)
    generator = torch.Generator().manual_seed(0)
    policy = StackedPolicy(len(directions), 3, 2, reward_dim, generator=generator)
    with torch.no_grad():
        policy.actor_w2.zero_()
        policy.actor_b2.copy_(torch.from_numpy(directions)[:, None, :])
        policy.log_std.fill_(-20.0)
    return policy


@pytest.fixture
def constant_policy():
    """:func:`make_constant_policy`."""
    return make_constant_policy


# --- the toy env as registered ids, so the algorithms, trainer and CLI can run on it ----------
def _toy_vector_entry_point(
    num_envs: int, *, autoreset_mode=None, nan_after=None, num_threads=None, **kwargs
):
    # num_threads: pgmm passes the physics threads; the toy env steps in numpy, without threads
    from gymnasium.vector import AutoresetMode

    from tests.algo.toy_env import make_toy_vector_env

    if autoreset_mode not in (None, AutoresetMode.SAME_STEP, "SameStep"):
        raise ValueError(
            f"autoreset_mode: the toy env supports SAME_STEP only, got {autoreset_mode}"
        )
    env = make_toy_vector_env(num_envs, **kwargs)
    if nan_after is not None:
        env = _NaNAfter(env, nan_after)
    return env


class _NaNAfter:
    """Wraps a vector env so that its rewards turn NaN after ``steps`` calls of ``step``."""

    def __init__(self, env, steps):
        self._env, self._left = env, steps

    def __getattr__(self, name):
        return getattr(self._env, name)

    def step(self, actions):
        obs, rewards, terminated, truncated, info = self._env.step(actions)
        self._left -= 1
        if self._left < 0:
            rewards = np.full_like(rewards, np.nan)
        return obs, rewards, terminated, truncated, info


def _register_toy_envs() -> None:
    import gymnasium

    # A callable entry point: no import path to get right under pytest's importlib mode.
    entry = _toy_vector_entry_point
    for env_id, kwargs in (
        ("mo-ToyPointMass-v0", {}),
        ("mo-ToyPointMass3-v0", {"reward_dim": 3}),
        ("mo-ToyNaN-v0", {"nan_after": 150}),
    ):
        if env_id not in gymnasium.registry:
            gymnasium.register(env_id, entry_point=None, vector_entry_point=entry, kwargs=kwargs)


_register_toy_envs()
