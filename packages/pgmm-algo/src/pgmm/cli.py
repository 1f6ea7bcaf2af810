"""The ``pgmm`` command line: thin over :mod:`pgmm.trainer`, :mod:`pgmm.adaptation` and friends.

Every config field is an option (``--steps-per-task 1024``, ``--no-lr-decay``); a TOML file given
with ``--config`` sets them by section (``[run]``, ``[ppo]``, ``[algorithm]``); options on the
command line win over the file, which wins over the defaults in :mod:`pgmm.config`.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
import tomllib
import typing
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pgmm._options import add_config_options, coerce, flag
from pgmm.algorithms import algorithm_names, config_class
from pgmm.config import PPOConfig, RunConfig
from pgmm.protocol import PRESETS, merge_tables, preset
from pgmm.settings import Settings, settings_from_tables

if typing.TYPE_CHECKING:
    from pgmm.archive import ParetoArchive

# torch, the physics and the learners are imported by the commands that use them, so that
# `pgmm --help`, `pgmm train --help` and `pgmm envs` start in a fraction of a second.


class CLIError(Exception):
    """A user error: printed as one line, exit status 2."""


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``pgmm`` command."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = _build_parser(_pre_parse_algo(argv))
    args = parser.parse_args(argv)
    try:
        return int(args.handler(args) or 0)
    except KeyboardInterrupt:
        print(f"pgmm {args.command}: interrupted", file=sys.stderr)
        return 130
    except _user_errors() as exc:  # an except clause's classes are looked up on an exception
        print(f"pgmm {args.command}: error: {_as_typed(str(exc), args)}", file=sys.stderr)
        return 2
    except _divergence_error() as exc:
        print(f"pgmm {args.command}: training stopped: {exc}", file=sys.stderr)
        return 1
    except _grid_error() as exc:
        print(f"pgmm {args.command}: {exc}", file=sys.stderr)
        return 1


# Parsed names that are not options: a library error naming `run` means the RUN folder.
_NOT_OPTIONS = ("command", "handler", "run")


def _as_typed(message: str, args: argparse.Namespace) -> str:
    """A library error's message, the argument it names shown as the option that sets it.

    The library names config fields and parameters (``total_steps: expected ...``); here the
    user sets them with options (``--total-steps``). A config field is renamed only when this
    command line set it: one from the ``--config`` file keeps its name, the file's key.
    """
    name, sep, reason = message.partition(": ")
    if not sep:
        return message
    options = {}
    for key, value in vars(args).items():
        if "." in key:  # a config field: present only when given (default=SUPPRESS)
            field = key.split(".", 1)[1]
            options[field] = "--no-" + flag(field)[2:] if value is False else flag(field)
        elif key not in _NOT_OPTIONS:  # argparse's dest of --x-y is x_y
            options[key] = "--" + key.replace("_", "-")
    return f"{options[name]}: {reason}" if name in options else message


def _user_errors() -> tuple[type[Exception], ...]:
    from pgmm.runs import RunFolderError

    return (CLIError, ValueError, RunFolderError)


def _divergence_error() -> type[Exception]:
    from pgmm.workbench import TrainingDivergedError

    return TrainingDivergedError


def _grid_error() -> type[Exception]:
    from pgmm.executors import GridError

    return GridError


def _pre_parse_algo(argv: list[str]) -> str:
    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("--algo", default="pg-meta-morl")
    known, _ = pre.parse_known_args(argv)
    return known.algo if known.algo in algorithm_names() else "pg-meta-morl"


def _build_parser(algo: str) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="pgmm",
        description="PG-Meta-MORL and baselines for multi-objective continuous control.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser(
        "train",
        help="train an algorithm and print the Pareto front it found",
        description="Train; with no options, a short PG-Meta-MORL run on mo-HalfCheetah-v2.",
    )
    p.add_argument(
        "--algo", default=None, choices=algorithm_names(), help="algorithm (default: pg-meta-morl)"
    )
    p.add_argument(
        "--out", type=Path, help="run folder to create (default: runs/<env>-s<seed>-<time>)"
    )
    p.add_argument("--config", type=Path, help="TOML file with [run], [ppo], [algorithm] tables")
    p.add_argument("--resume", type=Path, metavar="RUN", help="continue the run in this folder")
    p.add_argument(
        "--quiet", action="store_true", help="one log line per iteration, no progress bar"
    )
    board = p.add_mutually_exclusive_group()
    board.add_argument(
        "--tensorboard",
        nargs="?",
        const=True,
        default=None,
        metavar="DIR",
        help="write TensorBoard scalars to DIR (no DIR: RUN/tensorboard); by default they go to "
        "RUN/tensorboard when tensorboard is installed",
    )
    board.add_argument(
        "--no-tensorboard",
        dest="tensorboard",
        action="store_false",
        default=None,
        help="no TensorBoard logs",
    )
    p.add_argument(
        "--preset",
        choices=sorted(PRESETS),
        help="the settings of a named protocol for --env (e.g. paper: PGMORL's per-environment "
        "settings and budget); --config and the options below win over it",
    )
    p.add_argument(
        "--dry-run",
        action="store_true",
        help="print the resolved configuration as JSON (as config.json records it) and exit",
    )
    for section, cls in (
        ("run", RunConfig),
        ("ppo", PPOConfig),
        ("algorithm", config_class(algo)),
    ):
        group = p.add_argument_group(f"[{section}] settings")
        add_config_options(group, cls, section)
    p.set_defaults(handler=_cmd_train)

    p = sub.add_parser("adapt", help="adapt a run's meta-policy to a new preference (few-shot)")
    p.add_argument("run", type=Path, metavar="RUN")
    p.add_argument("--weights", required=True, help="the preference, e.g. 0.3,0.7 (sums to 1)")
    p.add_argument("--iterations", type=int, default=15, help="PPO iterations (default: 15)")
    p.add_argument(
        "--init",
        choices=("meta", "random"),
        default="meta",
        help="start from the meta-policy (default) or a random policy, the paper's comparison",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--save", type=Path, help="write the adapted policy's weights here")
    p.add_argument("--threads", type=int, help=_THREADS_HELP)
    p.set_defaults(handler=_cmd_adapt)

    p = sub.add_parser("eval", help="re-evaluate a run's archive; print the front, HV, sparsity")
    p.add_argument("run", type=Path, metavar="RUN")
    p.add_argument("--episodes", type=int, default=1, help="episodes per policy (default: 1)")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(handler=_cmd_eval)

    p = sub.add_parser("plot", help="PNG of the front and of HV / sparsity over env steps")
    p.add_argument("run", type=Path, metavar="RUN")
    p.add_argument("--out", type=Path, help="PNG file (default: RUN/front.png)")
    p.set_defaults(handler=_cmd_plot)

    _add_render_parsers(sub)

    p = sub.add_parser(
        "bench",
        help="rerun the paper's comparison grid: Table I, Fig. 4 fronts, Fig. 5 adaptation",
    )
    p.add_argument(
        "--preset",
        choices=sorted(PRESETS),
        help="a named grid: "
        + "; ".join(f"{name}: {p.description}" for name, p in sorted(PRESETS.items()))
        + " (options below win)",
    )
    p.add_argument("--envs", help="comma-separated environment ids")
    p.add_argument("--algos", help=f"comma-separated algorithms ({', '.join(algorithm_names())})")
    p.add_argument("--seeds", type=int, help="seeds per (env, algo): 0..N-1")
    p.add_argument("--total-steps", help="learning-step budget of every run (e.g. 3e6)")
    p.add_argument("--steps-per-task", help="PPO rollout steps per policy per iteration")
    p.add_argument("--out", type=Path, required=True, help="benchmark folder (resumable)")
    p.add_argument("--jobs", type=int, default=1, help="runs in parallel (default: 1)")
    p.add_argument(
        "--budget-includes-evaluation",
        action="store_true",
        default=None,
        help="every run stops when its learning plus evaluation steps reach its budget",
    )
    p.add_argument(
        "--adaptation", action="store_true", help="also make Fig. 5 (adaptation_<env>.png)"
    )
    p.add_argument(
        "--table-only",
        action="store_true",
        help="run nothing: rebuild the table and figures from the finished runs in --out",
    )
    _add_grid_options(p)
    p.set_defaults(handler=_cmd_bench)

    p = sub.add_parser("envs", help="list the multi-objective environments")
    p.set_defaults(handler=_cmd_envs)
    return parser


def _add_render_parsers(sub: Any) -> None:
    p = sub.add_parser(
        "render",
        help="video of archived policies acting (deterministic episodes, captioned)",
        description="Record deterministic episodes of a run's archived policies into a GIF or "
        "an mp4 (mp4 needs the video extra: pip install 'pgmm-algo[video]'). Default: 5 "
        "policies spread along the front, side by side. Headless: MUJOCO_GL=egl (the default).",
    )
    p.add_argument("run", type=Path, metavar="RUN")
    which = p.add_mutually_exclusive_group()
    which.add_argument("--policy", help="archive ids to show, comma-separated (e.g. 12,40)")
    which.add_argument(
        "--weights",
        action="append",
        help="show the archived policy trained for the nearest preference, e.g. 0.3,0.7 "
        "(repeat for several)",
    )
    p.add_argument(
        "--count", type=int, default=5, help="policies spread along the front (default: 5)"
    )
    p.add_argument("--episodes", type=int, default=1, help="episodes per policy (default: 1)")
    p.add_argument(
        "--layout",
        choices=("side-by-side", "sequence"),
        default="side-by-side",
        help="all policies at once in a grid (default) or one after another",
    )
    p.add_argument("--columns", type=int, help="grid columns (default: up to 5 in one row)")
    p.add_argument("--size", default="256x192", help="picture size WxH (default: 256x192)")
    p.add_argument(
        "--every", type=int, help="a frame every N env steps (default: real time, <= 25 fps)"
    )
    p.add_argument("--max-steps", type=int, help="cut episodes to N steps (default: whole)")
    p.add_argument("--seed", type=int, default=0, help="reset seed of the first episode")
    p.add_argument(
        "--camera", default="track", help="model camera (default: track, following the robot)"
    )
    p.add_argument("--shadows", action="store_true", help="draw shadows (slow in software GL)")
    p.add_argument("--out", type=Path, required=True, help="FILE.mp4 or FILE.gif")
    p.set_defaults(handler=_cmd_render)

    p = sub.add_parser(
        "report",
        help="one self-contained HTML page of a run (or of a bench folder)",
        description="Write an HTML file with everything embedded (opens from disk, offline): "
        "for a run, the labelled front, animations of policies spread along it, H and S over "
        "learning steps and the table of front policies; for a `pgmm bench` folder, the table "
        "with ranks and the fronts of every environment.",
    )
    p.add_argument("run", type=Path, metavar="RUN", help="run folder or bench folder")
    p.add_argument("--out", type=Path, help="HTML file (default: RUN/report.html)")
    p.add_argument(
        "--animations", type=int, default=5, help="policies to animate (default: 5; 0: none)"
    )
    p.add_argument(
        "--animation-steps", type=int, default=150, help="env steps per animation (default: 150)"
    )
    p.add_argument(
        "--animation-size", default="240x180", help="animation size WxH (default: 240x180)"
    )
    p.set_defaults(handler=_cmd_report)


def _parse_size(text: str, option: str) -> tuple[int, int]:
    try:
        width, height = (int(part) for part in text.lower().split("x"))
    except ValueError:
        raise CLIError(f"{option}: expected WIDTHxHEIGHT such as 256x192, got {text!r}") from None
    if width <= 0 or height <= 0:
        raise CLIError(f"{option}: expected positive sizes, got {text!r}")
    return width, height


def _cmd_render(args: argparse.Namespace) -> int:
    from pgmm.envs import env_dims
    from pgmm.render import render_run, use_headless_gl
    from pgmm.runs import RunFolder

    use_headless_gl()
    run = RunFolder.open(args.run)
    settings = Settings.from_dict(run.config())
    ids = weights = None
    if args.policy is not None:
        try:
            ids = [int(part) for part in args.policy.split(",") if part.strip()]
        except ValueError:
            raise CLIError(f"--policy: expected comma-separated ids, got {args.policy!r}") from None
    if args.weights is not None:
        m = env_dims(settings.run.env_id).reward_dim
        weights = [_parse_weights(text, m) for text in args.weights]
    for option, value in (("--count", args.count), ("--episodes", args.episodes)):
        if value <= 0:
            raise CLIError(f"{option}: expected a positive number, got {value}")
    width, height = _parse_size(args.size, "--size")
    result = render_run(
        run,
        args.out,
        ids=ids,
        weights=weights,
        count=args.count,
        episodes=args.episodes,
        layout=args.layout,
        columns=args.columns,
        width=width,
        height=height,
        every=args.every,
        max_steps=args.max_steps,
        seed=args.seed,
        camera=args.camera or None,
        shadows=args.shadows,
    )
    names = _objective_names(settings.run.env_id)
    for clip in result.clips:
        returns = clip.returns.mean(axis=0)
        print(
            f"#{clip.entry_id} ω=({', '.join(f'{w:.3f}' for w in clip.preference)}): "
            + ", ".join(f"{n} {f:.2f}" for n, f in zip(names, returns, strict=True))
            + f" over {', '.join(str(n) for n in clip.lengths)} steps"
        )
    w, h = result.size
    print(f"wrote {args.out} ({result.frames} frames, {w}x{h}, {result.fps:.3g} fps)")
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    from pgmm.render import use_headless_gl
    from pgmm.report import write_report

    use_headless_gl()
    if args.animations < 0:
        raise CLIError(f"--animations: expected a non-negative number, got {args.animations}")
    if args.animation_steps <= 0:
        raise CLIError(f"--animation-steps: expected a positive number, got {args.animation_steps}")
    out = args.out or args.run / "report.html"
    path = write_report(
        args.run,
        out,
        animations=args.animations,
        animation_steps=args.animation_steps,
        animation_size=_parse_size(args.animation_size, "--animation-size"),
    )
    print(f"wrote {path}")
    return 0


def _settings_from_args(args: argparse.Namespace) -> Settings:
    """Defaults < the preset (for the chosen env) < the --config file < command-line options."""
    algo = args.algo or "pg-meta-morl"
    toml: dict[str, dict[str, Any]] = {"run": {}, "ppo": {}, "algorithm": {}}
    if args.config is not None:
        toml = _read_toml(args.config, toml)
    classes = {"run": RunConfig, "ppo": PPOConfig, "algorithm": config_class(algo)}
    given: dict[str, dict[str, Any]] = {"run": {}, "ppo": {}, "algorithm": {}}
    for key, value in vars(args).items():
        if "." in key:
            section, name = key.split(".", 1)
            given[section][name] = coerce(classes[section], name, value)
    layers = [toml, given]
    if args.preset is not None:
        env_id = given["run"].get("env_id") or toml["run"].get("env_id") or RunConfig().env_id
        layers.insert(0, preset(args.preset).values(str(env_id), algo))
    return settings_from_tables(algo, merge_tables(*layers))


def _read_toml(path: Path, tables: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise CLIError(f"--config: {path} does not exist") from None
    except tomllib.TOMLDecodeError as exc:
        raise CLIError(f"--config: {path} is not valid TOML ({exc})") from None
    for key, value in data.items():
        if key not in tables or not isinstance(value, dict):
            raise CLIError(
                f"--config: unexpected {key!r} in {path}; expected the tables [run], [ppo], "
                "[algorithm]"
            )
        tables[key] = dict(value)
    return tables


def _cmd_train(args: argparse.Namespace) -> int:
    from pgmm.runs import RunFolder
    from pgmm.trainer import train
    from pgmm.workbench import env_kwargs

    progress = "log" if args.quiet else "bar"
    if args.resume is not None:
        run = RunFolder.open(args.resume)
        settings = Settings.from_dict(run.config())
        changed = sorted(
            flag(key.split(".", 1)[1])
            for key in vars(args)
            if "." in key and key not in _RESUME_MAY_CHANGE
        )
        if changed or args.config is not None or args.algo is not None or args.preset:
            given = changed + (["--config"] if args.config is not None else [])
            given += ["--algo"] if args.algo is not None else []
            given += ["--preset"] if args.preset is not None else []
            raise CLIError(
                f"--resume: a run continues with the settings it was created with; only "
                f"--total-steps and --threads may change (got {', '.join(given)})"
            )
        if hasattr(args, "run.total_steps"):
            steps = coerce(RunConfig, "total_steps", getattr(args, "run.total_steps"))
            settings = dataclasses.replace(
                settings, run=dataclasses.replace(settings.run, total_steps=steps)
            )
        if hasattr(args, "run.threads"):
            threads = coerce(RunConfig, "threads", getattr(args, "run.threads"))
            settings = dataclasses.replace(
                settings, run=dataclasses.replace(settings.run, threads=threads)
            )
        if args.dry_run:
            print(json.dumps({"config": settings.resolved().to_dict()}, indent=2, sort_keys=True))
            return 0
        out = args.resume
    else:
        settings = _settings_from_args(args)
        if args.dry_run:
            _check_env(settings.run.env_id)
            resolved = settings.resolved()
            env_kwargs(resolved.run)  # refuses options the env does not have
            print(json.dumps({"config": resolved.to_dict()}, indent=2, sort_keys=True))
            return 0
        out = args.out or Path("runs") / (
            f"{settings.run.env_id}-s{settings.run.seed}-{time.strftime('%Y%m%d-%H%M%S')}"
        )
    _check_env(settings.run.env_id)
    _note_short_rollouts(settings)
    result = train(
        settings,
        out,
        resume=args.resume is not None,
        progress=progress,
        tensorboard=args.tensorboard,
    )
    archive = result.archive
    positive = settings.run.positive_front_only
    print(f"run folder: {result.run_folder}")
    print(
        f"{settings.algo} on {settings.run.env_id}: {result.learning_steps} learning steps, "
        f"{result.eval_steps} evaluation steps"
    )
    print(f"Pareto front ({len(archive)} policies):")
    print(_front_table(archive, _objective_names(settings.run.env_id)))
    print(
        f"hypervolume {archive.hypervolume(positive_only=positive):.6g}, "
        f"sparsity {archive.sparsity(positive_only=positive):.6g}"
    )
    return 0


def _note_short_rollouts(settings: Settings) -> None:
    from pgmm.envs import env_dims

    horizon = env_dims(settings.run.env_id).max_episode_steps
    ppo = settings.ppo.with_env_copies_for(horizon)
    if horizon and ppo.rollout_length < horizon:
        print(
            f"note: each env copy runs {ppo.rollout_length} steps per rollout, less than the "
            f"{horizon}-step episodes of {settings.run.env_id}: training never sees the rest "
            "of an episode (raise --steps-per-task or lower --num-envs)",
            file=sys.stderr,
        )


def _objective_names(env_id: str) -> tuple[str, ...]:
    from pgmm.envs import env_dims

    return env_dims(env_id).objective_names


def _check_env(env_id: str) -> None:
    from pgmm.envs import check_env_id

    check_env_id(env_id)


def _parse_weights(text: str, reward_dim: int) -> np.ndarray:
    from pgmm._validation import preference_matrix

    try:
        weights = [float(x) for x in text.split(",")]
    except ValueError:
        raise CLIError(f"--weights: expected comma-separated numbers, got {text!r}") from None
    try:
        return preference_matrix([weights], "--weights", reward_dim)[0]
    except ValueError as error:
        raise CLIError(str(error)) from None


def _cmd_adapt(args: argparse.Namespace) -> int:
    from pgmm.adaptation import adapt_run
    from pgmm.runs import RunFolder

    if args.iterations <= 0:
        raise CLIError(f"--iterations: expected a positive number, got {args.iterations}")
    run = RunFolder.open(args.run)
    settings = Settings.from_dict(run.config())
    from pgmm.envs import env_dims

    weights = _parse_weights(args.weights, env_dims(settings.run.env_id).reward_dim)
    if args.threads is not None and args.threads <= 0:
        raise CLIError(f"--threads: expected a positive number, got {args.threads}")
    result = adapt_run(
        run,
        weights[None, :],
        iterations=args.iterations,
        init=args.init,
        seed=args.seed,
        threads=args.threads,
    )
    objectives = result.objectives[0]
    print(
        f"adapted from the {'meta-policy' if args.init == 'meta' else 'random policy'} to "
        f"ω = ({', '.join(f'{w:.3f}' for w in weights)}) in {args.iterations} iterations "
        f"({result.learning_steps} learning steps, {result.eval_steps} evaluation steps)"
    )
    print("objective vector: " + ", ".join(f"{f:.3f}" for f in objectives))
    if args.save is not None:
        from pgmm.runs import atomic_torch_save

        atomic_torch_save(
            args.save, {"policy": result.policy_states[0], "preference": weights.tolist()}
        )
        print(f"weights written to {args.save}")
    return 0


def _cmd_eval(args: argparse.Namespace) -> int:
    from pgmm.adaptation import evaluate_run
    from pgmm.runs import RunFolder

    if args.episodes <= 0:
        raise CLIError(f"--episodes: expected a positive number, got {args.episodes}")
    run = RunFolder.open(args.run)
    archive = evaluate_run(run, episodes=args.episodes, seed=args.seed)
    settings = Settings.from_dict(run.config())
    positive = settings.run.positive_front_only
    print(f"re-evaluated {len(archive)} non-dominated policies ({args.episodes} episode(s) each):")
    print(_front_table(archive, _objective_names(settings.run.env_id)))
    print(
        f"hypervolume {archive.hypervolume(positive_only=positive):.6g}, "
        f"sparsity {archive.sparsity(positive_only=positive):.6g}"
    )
    return 0


def _cmd_plot(args: argparse.Namespace) -> int:
    from pgmm.plotting import plot_run
    from pgmm.runs import RunFolder

    run = RunFolder.open(args.run)
    out = args.out or run.path / "front.png"
    plot_run(run, out)
    print(f"wrote {out}")
    return 0


def _split(text: str | None) -> list[str] | None:
    return [part.strip() for part in text.split(",") if part.strip()] if text else None


def _cmd_bench(args: argparse.Namespace) -> int:
    from pgmm.bench import make_plan, run_bench

    total = None
    if args.total_steps is not None:
        total = coerce(RunConfig, "total_steps", args.total_steps)
    ppo = {}
    if args.steps_per_task is not None:
        ppo["steps_per_task"] = coerce(PPOConfig, "steps_per_task", args.steps_per_task)
    run = {}
    if args.budget_includes_evaluation:
        run["budget_includes_evaluation"] = True
    plan = make_plan(
        preset=args.preset,
        envs=_split(args.envs),
        algos=_split(args.algos),
        seeds=args.seeds,
        total_steps=total,
        ppo_overrides=ppo,
        run_overrides=run,
    )
    grid = _grid_kwargs(args)
    if args.dry_run:
        from pgmm.bench import grid_summary

        print(grid_summary(plan, args.out))
        return 0
    markdown = run_bench(
        plan,
        args.out,
        jobs=args.jobs,
        adaptation=args.adaptation,
        table_only=args.table_only,
        **grid,
    )
    print(markdown)
    print(f"wrote {args.out / 'table.md'}, {args.out / 'table.csv'} and the figures")
    return 0


_THREADS_HELP = (
    "physics threads of the run's vector envs (default: the CPUs this machine has, up to the "
    "env copies); with 2 or more the run also evaluates beside its PPO updates and updates "
    "half of a stack in a worker process, with 1 it keeps to one core"
)

# A resumed run may change these (neither changes its results); every other setting is fixed.
_RESUME_MAY_CHANGE = ("run.total_steps", "run.threads")


def _add_grid_options(p: argparse.ArgumentParser) -> None:
    """Where the grid runs: `pgmm bench --backend local|ray` and the options that go with it."""
    g = p.add_argument_group("where the runs train")
    g.add_argument(
        "--backend",
        choices=("local", "ray"),
        default="local",
        help="local: processes on this machine (--jobs); ray: one Ray task per run, on the "
        "cluster at --address or a new local Ray instance (needs the [ray] extra)",
    )
    g.add_argument(
        "--address",
        metavar="HOST:PORT",
        help="(ray) join the Ray cluster whose head runs there (`ray start --head`); run "
        "`pgmm bench` on a node of that cluster (default: start a local Ray instance)",
    )
    g.add_argument(
        "--threads",
        type=int,
        help="physics threads of each run, and the CPUs a Ray task asks for (default: local, "
        "the machine's CPUs shared among --jobs; ray, 1)",
    )
    g.add_argument(
        "--max-retries",
        type=int,
        default=3,
        help="(ray) times a run whose worker or node died is retried, resuming from its last "
        "synced checkpoint (default: 3)",
    )
    g.add_argument(
        "--sync-every",
        type=float,
        default=30.0,
        metavar="SECONDS",
        help="(ray) seconds between two copies of a running run's folder sent back to the "
        "driver; a retried run resumes from the last copy (default: 30)",
    )
    g.add_argument(
        "--dry-run",
        action="store_true",
        help="print the grid's runs and learning steps, and exit without training",
    )


def _grid_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    if args.backend == "ray":
        from pgmm.ray_backend import require_ray

        require_ray()
    elif args.address is not None:
        raise CLIError("--address: only with --backend ray")
    if args.threads is not None and args.threads <= 0:
        raise CLIError(f"--threads: expected a positive number, got {args.threads}")
    if args.max_retries < 0:
        raise CLIError(f"--max-retries: expected 0 or more, got {args.max_retries}")
    if not args.sync_every >= 0:
        raise CLIError(f"--sync-every: expected 0 or more seconds, got {args.sync_every}")
    return {
        "backend": args.backend,
        "address": args.address,
        "threads": args.threads,
        "max_retries": args.max_retries,
        "sync_seconds": args.sync_every,
    }


def _cmd_envs(args: argparse.Namespace) -> int:
    if "mujoco" not in sys.modules:
        # Listing the envs compiles their models but never renders: spare mujoco's import of
        # an OpenGL context (this process ends after printing).
        os.environ["MUJOCO_GL"] = "disable"
    print(_envs_table())
    return 0


def _envs_table() -> str:
    """The trainable environments: id, objectives, observation/action sizes, horizon."""
    from pgmm.envs import env_dims, trainable_env_ids

    rows = [("id", "objectives", "obs", "act", "max steps")]  # objectives: their names
    for env_id in trainable_env_ids():
        dims = env_dims(env_id)
        horizon = dims.max_episode_steps
        rows.append(
            (
                env_id,
                ", ".join(dims.objective_names),
                str(dims.obs_dim),
                str(dims.act_dim),
                "-" if horizon is None else str(horizon),
            )
        )
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)) for r in rows)


def _front_table(archive: ParetoArchive, objective_names: Sequence[str] | None = None) -> str:
    """A plain-text table of the archive: preference, objective vector, step found."""
    m = archive.reward_dim
    names = list(objective_names) if objective_names else [f"F{i + 1}" for i in range(m)]
    header = ["#"] + [f"w{i + 1}" for i in range(m)] + names + ["step"]
    rows = []
    order = np.argsort(-archive.objectives[:, 0]) if len(archive) else np.zeros(0, dtype=np.intp)
    for rank, idx in enumerate(order):
        e = archive.entries[idx]
        rows.append(
            [str(rank)]
            + [f"{w:.3f}" for w in e.preference]
            + [f"{f:.2f}" for f in e.objectives]
            + [str(e.step)]
        )
    widths = [
        max(len(h), *(len(r[i]) for r in rows)) if rows else len(h) for i, h in enumerate(header)
    ]
    lines = ["  ".join(h.rjust(w) for h, w in zip(header, widths, strict=True))]
    lines += ["  ".join(c.rjust(w) for c, w in zip(r, widths, strict=True)) for r in rows]
    return "\n".join(lines)


__all__ = ["main"]
