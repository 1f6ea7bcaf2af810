"""Throughput of the PGMORL environments against MuJoCo's own limits.

The first table (issue 10, target 5) times, for each env id given (default: all seven), one
single env against raw physics, with float64 and with float32 actions (the action space's
dtype), side by side in one run:

- ``raw mj_step``: ``mj_step(model, data, frame_skip)`` on our model in a Python loop writing
  the controls, resetting where the env's episodes end, to the same start states: the very
  states the env visits, so that both pay for the same contacts. It is the limit of any single
  env of this model;
- ``unwrapped``: our env itself; ``gymnasium.make``: with the wrappers ``make`` adds
  (``TimeLimit``, ``OrderEnforcing``; the passive checker is disabled by the registration).

Every row's final state is checked bit for bit against the env's, so all rows simulate the
same trajectory. The ratios are env-steps/s over raw env-steps/s, on the CPU time of the
thread (``time.thread_time``: the machine is shared, and wall-clock time would charge other
processes' load to whichever row it fell on). Each row's run is timed in laps of 100 steps;
a row's time is the sum of its laps' best times over several rounds that run every row in
turn, so that other processes' bursts, which also evict the caches a step relies on, miss
some round of every lap. The overhead column is the gymnasium.make path's cost per step
beyond the physics.

``--peers`` adds, per env, the nearest stock envs (gymnasium's, and MO-Gymnasium's if
installed; other models, so only a rough comparison), gymnasium's ``SyncVectorEnv`` over 8 of
ours (MO-Gymnasium's ``MOSyncVectorEnv`` when installed), our batched
:class:`mo_mujoco_envs.vector.MOMujocoVectorEnv` with N = 8, 16, 32 and one ``mujoco.rollout``
call over a precomputed control sequence for 16 copies on 2 threads, the limit of batched
stepping. Those rows are timed on the wall clock (the vector envs run 2 threads); single envs
are compared with raw ``mj_step``, vector envs with the open-loop rollout.

    python benchmarks/envs.py [--env mo-Hopper-v3 ...] [--steps 1000] [--repeats 15] [--peers]
"""

from __future__ import annotations

import argparse
import contextlib
import datetime
import os
import platform
import sys
import tempfile
import time
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass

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
DTYPES = (np.float64, np.float32)
LAP = 100  # steps per timed lap of the first table


@dataclass
class Plan:
    """The trajectory an env follows under ``actions``: where its episodes end, the start
    state of each episode, the controls it applies and the state it ends in."""

    actions: np.ndarray
    ends: list[bool]
    starts: list[tuple[np.ndarray, np.ndarray]]
    controls: np.ndarray
    final_qpos: np.ndarray

    @property
    def laps(self) -> list[bool]:
        """True after each step that ends a timed lap."""
        steps = len(self.ends)
        return [(t + 1) % LAP == 0 or t + 1 == steps for t in range(steps)]


def plan_episodes(env_id: str, actions: np.ndarray) -> Plan:
    env = gymnasium.make(env_id)
    data = env.unwrapped.data
    env.reset(seed=0)
    starts, ends = [(data.qpos.copy(), data.qvel.copy())], []
    for action in actions:
        *_, terminated, truncated, _ = env.step(action)
        ends.append(terminated or truncated)
        if ends[-1]:
            env.reset()
            starts.append((data.qpos.copy(), data.qvel.copy()))
    controls = np.asarray(actions, dtype=np.float64)
    if env.unwrapped.clip_actions:
        controls = np.clip(controls, *env.unwrapped.model.actuator_ctrlrange.T)
    return Plan(actions, ends, starts, controls, data.qpos.copy())


Runner = Callable[[Callable[[], float]], list[float]]  # clock -> the time of each lap


def raw_physics_runner(env_class: type, plan: Plan) -> tuple[Runner, Callable]:
    model = env_class.build_model()
    data = mujoco.MjData(model)
    frame_skip = env_class.frame_skip

    def restart(qpos: np.ndarray, qvel: np.ndarray) -> None:
        mujoco.mj_resetData(model, data)
        data.qpos[:] = qpos
        data.qvel[:] = qvel
        mujoco.mj_forward(model, data)

    def run(clock: Callable[[], float]) -> list[float]:
        laps, start = [], clock()
        starts = iter(plan.starts)
        restart(*next(starts))
        for control, end, lap in zip(plan.controls, plan.ends, plan.laps, strict=True):
            data.ctrl[:] = control
            mujoco.mj_step(model, data, frame_skip)
            if end:
                restart(*next(starts))
            if lap:
                laps.append(-start + (start := clock()))
        return laps

    return run, lambda: data.qpos


def single_env_runner(env: gymnasium.Env, plan: Plan) -> tuple[Runner, Callable]:
    def run(clock: Callable[[], float]) -> list[float]:
        laps, start = [], clock()
        env.reset(seed=0)
        for action, end, lap in zip(plan.actions, plan.ends, plan.laps, strict=True):
            env.step(action)
            if end:
                env.reset()
            if lap:
                laps.append(-start + (start := clock()))
        return laps

    return run, lambda: env.unwrapped.data.qpos


def own_episodes_runner(env: gymnasium.Env, actions: np.ndarray) -> Callable[[], None]:
    """A stock env, following its own episode ends."""

    def run() -> None:
        env.reset(seed=0)
        for action in actions:
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()

    return run


def best_times(
    runners: dict[str, Callable[[], None]], repeats: int, clock: Callable[[], float]
) -> dict[str, float]:
    """The best of ``repeats`` rounds per runner (after a warm-up run); each round runs every
    runner in turn, so that a burst of load from other processes cannot penalise one row alone.
    """
    for run in runners.values():
        run()
    best = dict.fromkeys(runners, np.inf)
    for _ in range(repeats):
        for label, run in runners.items():
            start = clock()
            run()
            best[label] = min(best[label], clock() - start)
    return best


def best_lap_times(
    runners: dict[str, Runner], repeats: int, clock: Callable[[], float]
) -> dict[str, float]:
    """Per runner, the sum over its laps of each lap's best time in ``repeats`` rounds; each
    round runs every runner in turn. Short laps let the best of a few rounds find, for each
    part of the trajectory, a moment when no other process disturbed the caches."""
    best = {label: np.full(len(run(clock)), np.inf) for label, run in runners.items()}
    for _ in range(repeats):
        for label, run in runners.items():
            np.minimum(best[label], run(clock), out=best[label])
    return {label: float(laps.sum()) for label, laps in best.items()}


def target_row(env_id: str, steps: int, repeats: int) -> dict[str, float]:
    """env-steps/s of raw physics and of our single env, per action dtype, on the same states."""
    env = gymnasium.make(env_id)
    env_class = type(env.unwrapped)
    space = env.action_space
    rng = np.random.default_rng(0)
    actions = rng.uniform(space.low, space.high, size=(steps, *space.shape)).astype(np.float64)
    runners = {}
    for dtype in DTYPES:
        name = np.dtype(dtype).name
        plan = plan_episodes(env_id, actions.astype(dtype))
        for label, (run, final) in {
            f"raw {name}": raw_physics_runner(env_class, plan),
            f"unwrapped {name}": single_env_runner(env.unwrapped, plan),
            f"make {name}": single_env_runner(env, plan),
        }.items():
            run(time.thread_time)  # every row simulates the same trajectory
            if final().tobytes() != plan.final_qpos.tobytes():
                raise RuntimeError(f"{env_id}, {label}: the run left the env's trajectory")
            runners[label] = run
    times = best_lap_times(runners, repeats, time.thread_time)
    return {label: steps / seconds for label, seconds in times.items()}


def print_target_table(rows: dict[str, dict[str, float]], repeats: int) -> None:
    print(
        f"\nsingle env vs raw mj_step of the same model and states (thread CPU time, laps of "
        f"{LAP} steps, best of {repeats} interleaved rounds); target: every ratio >= 0.80x"
    )
    header = (
        f"{'env':<18}  {'raw f64/s':>9}  {'raw f32/s':>9}  {'unwrapped f64':>13}  "
        f"{'unwrapped f32':>13}  {'make f64':>8}  {'make f32':>8}  {'make overhead/step':>18}"
    )
    print(header)
    print("-" * len(header))
    for env_id, rate in rows.items():
        ratios = [
            rate[f"{kind} {dtype}"] / rate[f"raw {dtype}"]
            for kind in ("unwrapped", "make")
            for dtype in ("float64", "float32")
        ]
        overhead = [
            1e6 * (1.0 / rate[f"make {dtype}"] - 1.0 / rate[f"raw {dtype}"])
            for dtype in ("float64", "float32")
        ]
        print(
            f"{env_id:<18}  {rate['raw float64']:>9,.0f}  {rate['raw float32']:>9,.0f}  "
            f"{ratios[0]:>12.2f}x  {ratios[1]:>12.2f}x  {ratios[2]:>7.2f}x  {ratios[3]:>7.2f}x  "
            f"{overhead[0]:>6.1f} / {overhead[1]:>4.1f} µs"
        )


# --- --peers ------------------------------------------------------------------------------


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


def vector_env_runner(envs: gymnasium.vector.VectorEnv, actions: np.ndarray) -> Callable:
    def run() -> None:
        envs.reset(seed=0)
        for action in actions:
            envs.step(action)

    return run


def open_loop_rollout_runner(env_class: type, steps: int, rng: np.random.Generator) -> Callable:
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


def peer_rows(env_id: str, steps: int, repeats: int) -> list[tuple[str, float, str]]:
    """Rows (label, env-steps/s, ratio text) of the peers of ``env_id``, on the wall clock."""
    env_class = type(gymnasium.make(env_id).unwrapped)
    rng = np.random.default_rng(0)
    space = gymnasium.make(env_id).action_space
    actions = rng.uniform(space.low, space.high, size=(steps, *space.shape)).astype(np.float32)
    plan = plan_episodes(env_id, actions)
    raw, _ = raw_physics_runner(env_class, plan)
    ours, _ = single_env_runner(gymnasium.make(env_id), plan)
    rows = {
        "raw mj_step (our model)": (lambda: raw(time.perf_counter), steps, "single"),
        "ours, gymnasium.make": (lambda: ours(time.perf_counter), steps, "single"),
    }
    for label, env in stock_single_envs(env_id):
        rows[label] = (own_episodes_runner(env, actions), steps, "single")
    vectors = [("SyncVectorEnv x8", sync_vector_env(env_id, 8))]
    vectors += [
        (f"ours, batched x{n}", gymnasium.make_vec(env_id, num_envs=n)) for n in (8, 16, 32)
    ]
    for label, envs in vectors:
        n = envs.num_envs
        batch_steps = max(steps // n, 50)
        batch = rng.uniform(space.low, space.high, size=(batch_steps, n, *space.shape))
        rows[label] = (vector_env_runner(envs, batch), batch_steps * n, "vector")
    copies_steps = max(steps // ROLLOUT_COPIES, 50)
    rollout = open_loop_rollout_runner(env_class, copies_steps, rng)
    rows[f"mujoco.rollout open loop x{ROLLOUT_COPIES}"] = (
        rollout,
        copies_steps * ROLLOUT_COPIES,
        "vector",
    )
    times = best_times(
        {label: run for label, (run, *_) in rows.items()}, repeats, time.perf_counter
    )
    rates = {label: n / times[label] for label, (_, n, _) in rows.items()}
    labels = list(rows)
    references = {"single": rates[labels[0]], "vector": rates[labels[-1]]}
    names = {"single": "raw", "vector": "open loop"}
    return [
        (label, rates[label], f"{rates[label] / references[kind]:.2f}x {names[kind]}")
        for label, (_, _, kind) in rows.items()
    ]


def cpu_name() -> str:
    with contextlib.suppress(OSError), open("/proc/cpuinfo") as cpuinfo:
        for line in cpuinfo:
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    return platform.processor() or platform.machine()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--env", action="append", choices=mo_mujoco_envs.ENV_IDS)
    parser.add_argument("--steps", type=int, default=1000, help="env-steps per measurement")
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--peers", action="store_true", help="also time stock and vector envs")
    args = parser.parse_args()
    env_ids = args.env or list(mo_mujoco_envs.ENV_IDS)
    print(
        f"{datetime.date.today()}, {cpu_name()}, "
        f"{os.cpu_count()} CPUs, Python {platform.python_version()}, numpy {np.__version__}, "
        f"mujoco {mujoco.__version__}, gymnasium {gymnasium.__version__}"
    )
    rows = {env_id: target_row(env_id, args.steps, args.repeats) for env_id in env_ids}
    print_target_table(rows, args.repeats)
    if args.peers:
        for env_id in env_ids:
            peers = peer_rows(env_id, args.steps, args.repeats)
            width = max(len(label) for label, *_ in peers)
            print(
                f"\n{env_id}: env-steps/s (wall clock, best of {args.repeats} interleaved rounds)"
            )
            for label, rate, ratio in peers:
                print(f"  {label:<{width}}  {rate:>9,.0f}  {ratio}")


if __name__ == "__main__":
    main()
