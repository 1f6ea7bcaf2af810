"""Throughput of the PGMORL environments: single env, vector envs, and MuJoCo's own limits.

Prints one table of env-steps per second (control steps, times copies, per wall-clock second)
for each env id given (default ``mo-HalfCheetah-v2``, the cheapest physics and so the hardest
case for Python overhead):

- ``raw mj_step``: ``mj_step(model, data, nstep=frame_skip)`` in a Python loop on our model,
  writing the controls: the limit of any single env;
- ``ours, unwrapped`` and ``ours, gymnasium.make``: our single env, bare and with the wrappers
  of ``gymnasium.make`` (order enforcing, time limit);
- ``gymnasium <id>`` / ``MO-Gymnasium <id>``: the nearest stock envs (MO-Gymnasium only if
  installed; it is a test-only dependency);
- ``SyncVectorEnv x8``: gymnasium's synchronous vector env over 8 of ours (MO-Gymnasium's
  ``MOSyncVectorEnv``, the same class with room for vector rewards, when installed);
- ``ours, batched xN``: :class:`mo_mujoco_envs.vector.MOMujocoVectorEnv` with N = 8, 16, 32;
- ``mujoco.rollout open loop x16``: one ``mujoco.rollout`` call over a whole precomputed
  control sequence for 16 copies on 2 threads, the limit of batched stepping.

Ratios are to ``raw mj_step`` for single envs and to the open-loop rollout for vector envs.
Times are wall-clock (the vector envs use 2 threads, so CPU time would mislead), the best of
several rounds that run every row in turn, because the machine may be shared; run it twice and
keep the better.

    python benchmarks/envs.py [--env mo-Hopper-v3 ...] [--steps 1000] [--repeats 7]
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import tempfile
import time
import warnings
from collections.abc import Callable, Iterator

import gymnasium
import mujoco
import mujoco.rollout
import numpy as np

import mo_mujoco_envs

# our id -> (gymnasium's nearest id, MO-Gymnasium's nearest id)
NEAREST = {
    "mo-HalfCheetah-v2": ("HalfCheetah-v5", "mo-halfcheetah-v5"),
    "mo-Hopper-v2": ("Hopper-v5", "mo-hopper-2obj-v5"),
    "mo-Hopper-v3": ("Hopper-v5", "mo-hopper-v5"),
    "mo-Swimmer-v2": ("Swimmer-v5", "mo-swimmer-v5"),
    "mo-Walker2d-v2": ("Walker2d-v5", "mo-walker2d-v5"),
    "mo-Ant-v2": ("Ant-v5", "mo-ant-2obj-v5"),
    "mo-Humanoid-v2": ("Humanoid-v5", "mo-humanoid-v5"),
}
ROLLOUT_COPIES = 16


@contextlib.contextmanager
def quiet_stock_assets() -> Iterator[None]:
    """Build stock envs without their noise: half_cheetah.xml's deprecated settotalmass makes
    MuJoCo warn, print to stderr and write MUJOCO_LOG.TXT into the working directory."""
    sys.stdout.flush()
    sys.stderr.flush()
    cwd, saved = os.getcwd(), [os.dup(1), os.dup(2)]
    with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        os.chdir(tmp)
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 1)
            os.dup2(devnull.fileno(), 2)
        try:
            yield
        finally:
            for fd, copy in enumerate(saved, start=1):
                os.dup2(copy, fd)
                os.close(copy)
            os.chdir(cwd)


def timed(run: Callable[[], None]) -> float:
    start = time.perf_counter()
    run()
    return time.perf_counter() - start


def single_env_runner(env: gymnasium.Env, actions: np.ndarray) -> Callable[[], None]:
    def run() -> None:
        env.reset(seed=0)
        for action in actions:
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()

    return run


def vector_env_runner(envs: gymnasium.vector.VectorEnv, actions: np.ndarray) -> Callable:
    def run() -> None:
        envs.reset(seed=0)
        for action in actions:
            envs.step(action)

    return run


def raw_physics_runner(env_class, actions: np.ndarray) -> Callable[[], None]:
    model = env_class.build_model()
    data = mujoco.MjData(model)
    controls = np.clip(actions, *model.actuator_ctrlrange.T)  # the envs' clipping, done ahead

    def run() -> None:
        mujoco.mj_resetData(model, data)
        for control in controls:
            data.ctrl[:] = control
            mujoco.mj_step(model, data, nstep=env_class.frame_skip)

    return run


def open_loop_rollout_runner(env_class, steps: int, rng: np.random.Generator) -> Callable:
    model = env_class.build_model()
    data = mujoco.MjData(model)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, state, spec)
    initial = np.tile(state, (ROLLOUT_COPIES, 1))
    low, high = model.actuator_ctrlrange.T
    control = rng.uniform(low, high, size=(ROLLOUT_COPIES, steps * env_class.frame_skip, model.nu))
    threads = [mujoco.MjData(model) for _ in range(2)]
    pool = mujoco.rollout.Rollout(nthread=2)

    def run() -> None:
        pool.rollout(model, threads, initial, control)

    return run


def sync_vector_env(env_id: str, n: int) -> gymnasium.vector.VectorEnv:
    try:
        from mo_gymnasium.wrappers.vector import MOSyncVectorEnv
    except ImportError:

        class Scalarised(gymnasium.Wrapper):
            def step(self, action):
                obs, reward, terminated, truncated, info = self.env.step(action)
                return obs, float(reward.sum()), terminated, truncated, info

        return gymnasium.vector.SyncVectorEnv(
            [lambda: Scalarised(gymnasium.make(env_id)) for _ in range(n)]
        )
    return MOSyncVectorEnv([lambda: gymnasium.make(env_id) for _ in range(n)])


def stock_single_envs(env_id: str) -> list[tuple[str, gymnasium.Env]]:
    gym_id, mo_id = NEAREST[env_id]
    with quiet_stock_assets():
        envs = [(f"gymnasium {gym_id}", gymnasium.make(gym_id, disable_env_checker=True))]
        try:
            import mo_gymnasium
        except ImportError:
            return envs
        envs.append((f"MO-Gymnasium {mo_id}", mo_gymnasium.make(mo_id)))
    return envs


def benchmark(env_id: str, steps: int, repeats: int) -> list[tuple[str, float, str]]:
    """Rows (label, env-steps/s, ratio text) for ``env_id``.

    The rows are measured in interleaved rounds, each row's best round kept, so that a burst
    of load from other processes cannot penalise one row alone.
    """
    env_class = type(gymnasium.make(env_id).unwrapped)
    rng = np.random.default_rng(0)
    single = gymnasium.make(env_id)
    space = single.action_space
    actions = rng.uniform(space.low, space.high, size=(steps, *space.shape)).astype(np.float32)

    # (label, runner, env-steps per run, kind): kind "single" or "vector", for the ratios
    rows = [("raw mj_step (our model)", raw_physics_runner(env_class, actions), steps, "single")]
    singles = [("ours, unwrapped", single.unwrapped), ("ours, gymnasium.make", single)]
    for label, env in singles + stock_single_envs(env_id):
        rows.append((label, single_env_runner(env, actions), steps, "single"))
    vectors = [("SyncVectorEnv x8", sync_vector_env(env_id, 8))]
    vectors += [
        (f"ours, batched x{n}", gymnasium.make_vec(env_id, num_envs=n)) for n in (8, 16, 32)
    ]
    for label, envs in vectors:
        n = envs.num_envs
        batch_steps = max(steps // n, 50)
        batch = rng.uniform(space.low, space.high, size=(batch_steps, n, *space.shape))
        rows.append((label, vector_env_runner(envs, batch), batch_steps * n, "vector"))
    copies_steps = max(steps // ROLLOUT_COPIES, 50)
    rows.append(
        (
            f"mujoco.rollout open loop x{ROLLOUT_COPIES}",
            open_loop_rollout_runner(env_class, copies_steps, rng),
            copies_steps * ROLLOUT_COPIES,
            "vector",
        )
    )

    best = {label: np.inf for label, *_ in rows}
    for _, run, *_ in rows:
        run()  # warm-up
    for _ in range(repeats):
        for label, run, *_ in rows:
            best[label] = min(best[label], timed(run))
    rates = {label: n / best[label] for label, _, n, _ in rows}
    references = {"single": rates[rows[0][0]], "vector": rates[rows[-1][0]]}
    names = {"single": "raw", "vector": "open loop"}
    return [
        (label, rates[label], f"{rates[label] / references[kind]:.2f}x {names[kind]}")
        for label, _, _, kind in rows
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--env", action="append", choices=mo_mujoco_envs.ENV_IDS)
    parser.add_argument("--steps", type=int, default=1000, help="env-steps per measurement")
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    warnings.filterwarnings("ignore", message=".*mo-Hopper-v2 is out of date")
    print(f"mujoco {mujoco.__version__}, gymnasium {gymnasium.__version__}, {os.cpu_count()} CPUs")
    for env_id in args.env or ["mo-HalfCheetah-v2"]:
        rows = benchmark(env_id, args.steps, args.repeats)
        width = max(len(label) for label, *_ in rows)
        print(f"\n{env_id}: env-steps/s (best of {args.repeats} interleaved rounds)")
        for label, rate, ratio in rows:
            print(f"  {label:<{width}}  {rate:>9,.0f}  {ratio}")


if __name__ == "__main__":
    main()
