"""The seven PGMORL multi-objective MuJoCo environments, on gymnasium 1.x and current MuJoCo.

Importing the package registers the ids below with gymnasium, each with a batched
``vector_entry_point`` (:class:`mo_mujoco_envs.vector.MOMujocoVectorEnv`); without the import,
``gymnasium.make("mo_mujoco_envs:mo-Hopper-v3")`` imports it on the fly. Rewards are vectors
(the MO-Gymnasium convention), so the ids disable gymnasium's scalar-reward passive checker.

=====================  ==========  ================================  ============
id                     objectives  names                             steps
=====================  ==========  ================================  ============
``mo-HalfCheetah-v2``  2           run, energy                       500
``mo-Hopper-v2``       2           run, jump                         500
``mo-Hopper-v3``       3           run, jump, energy                 500
``mo-Swimmer-v2``      2           forward, energy                   500
``mo-Walker2d-v2``     2           speed, energy                     500
``mo-Ant-v2``          2           x_speed, y_speed                  500
``mo-Humanoid-v2``     2           run, energy                       1000
=====================  ==========  ================================  ============

``mo-Hopper-v3`` is PGMORL's name for the 3-objective Hopper, not a newer version of
``mo-Hopper-v2``: its registry entry names it as an unversioned id, so gymnasium does not warn
that v2 is out of date, and importing the package changes no warning filter.

Examples
--------
>>> import gymnasium
>>> import mo_mujoco_envs
>>> env = gymnasium.make("mo-HalfCheetah-v2")
>>> obs, info = env.reset(seed=0)
>>> obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
>>> obs.shape, reward.shape, env.unwrapped.reward_dim
((17,), (2,), 2)
>>> bool(reward[0] == info["reward_forward"] + info["reward_alive"])
True
"""

import gymnasium

from mo_mujoco_envs.ant import MOAntEnv
from mo_mujoco_envs.base import MOMujocoEnv
from mo_mujoco_envs.half_cheetah import MOHalfCheetahEnv
from mo_mujoco_envs.hopper import MOHopperEnv, MOHopperV3Env
from mo_mujoco_envs.humanoid import MOHumanoidEnv
from mo_mujoco_envs.swimmer import MOSwimmerEnv
from mo_mujoco_envs.vector import MOMujocoVectorEnv
from mo_mujoco_envs.walker2d import MOWalker2dEnv

__version__ = "0.1.0"

__all__ = [
    "ENV_IDS",
    "MOAntEnv",
    "MOHalfCheetahEnv",
    "MOHopperEnv",
    "MOHopperV3Env",
    "MOHumanoidEnv",
    "MOMujocoEnv",
    "MOMujocoVectorEnv",
    "MOSwimmerEnv",
    "MOWalker2dEnv",
]

# id -> (env class, name of its factory in mo_mujoco_envs.vector)
_REGISTRY: dict[str, tuple[type[MOMujocoEnv], str]] = {
    "mo-HalfCheetah-v2": (MOHalfCheetahEnv, "half_cheetah_v2"),
    "mo-Hopper-v2": (MOHopperEnv, "hopper_v2"),
    "mo-Hopper-v3": (MOHopperV3Env, "hopper_v3"),
    "mo-Swimmer-v2": (MOSwimmerEnv, "swimmer_v2"),
    "mo-Walker2d-v2": (MOWalker2dEnv, "walker2d_v2"),
    "mo-Ant-v2": (MOAntEnv, "ant_v2"),
    "mo-Humanoid-v2": (MOHumanoidEnv, "humanoid_v2"),
}
ENV_IDS: tuple[str, ...] = tuple(_REGISTRY)

for _env_id, (_env_class, _factory) in _REGISTRY.items():
    if _env_id not in gymnasium.registry:  # a re-import must not warn about overriding
        gymnasium.register(
            id=_env_id,
            entry_point=f"{_env_class.__module__}:{_env_class.__name__}",
            vector_entry_point=f"mo_mujoco_envs.vector:{_factory}",
            max_episode_steps=_env_class.default_max_episode_steps,
            # gymnasium's passive checker wants a scalar reward and would warn on every make
            # (MO-Gymnasium's make disables it likewise); tests/envs runs check_env itself.
            disable_env_checker=True,
        )

# gymnasium parses "mo-Hopper-v3" as version 3 of "mo-Hopper" and, on every make of
# mo-Hopper-v2, warns that v2 is out of date. The two are different benchmarks (2 and 3
# objectives), so v3's entry is relabelled as the unversioned name "mo-Hopper-v3", which the
# same id spells (gymnasium's get_env_id(namespace, name, version) still gives spec.id).
_hopper_v3 = gymnasium.spec("mo-Hopper-v3")
_hopper_v3.name, _hopper_v3.version = "mo-Hopper-v3", None
