"""The reproduction protocol: PGMORL's per-environment settings and the named presets.

The paper compares its algorithms "with all the shared hyperparameters set to be the same and
the same total interaction steps in each environment"; the shared hyperparameters are PGMORL's
(Xu et al., 2020), whose run scripts (https://github.com/mit-gfx/PGMORL, ``scripts/<env>.py``
on top of the defaults of ``morl/run.py`` and ``morl/arguments.py``) set them per environment.
:data:`PGMORL_SETTINGS` holds them in PGMORL's own argument names, and
:meth:`PGMORLEnvSettings.source` names the file each value comes from.

A :class:`Preset` turns them into pgmm's config fields for every algorithm that shares a
setting (:meth:`Preset.values`); ``pgmm train --preset`` and ``pgmm bench --preset`` both go
through :func:`resolve_settings`, where explicit options win over the preset.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

PGMORL_REPOSITORY = "https://github.com/mit-gfx/PGMORL"
RUN_DEFAULTS = "morl/run.py"  # the PPO settings every PGMORL run starts from
ARGUMENT_DEFAULTS = "morl/arguments.py"  # argparse defaults neither run.py nor a script overrides

Tables = dict[str, dict[str, Any]]


@dataclass(frozen=True)
class PGMORLEnvSettings:
    """One environment as PGMORL's run script runs it, in PGMORL's argument names."""

    env_id: str
    script: str
    """The run script in mit-gfx/PGMORL that sets the values in :attr:`from_script`."""
    num_env_steps: int
    """``--num-env-steps``: env steps per task (the budget of each of the n policies)."""
    num_tasks: int
    """``--num-tasks``: n, the policies (and preferences) trained at once."""
    warm_up_iterations: int
    rl_update_num: int
    delta_weight: float
    """``--delta-weight``: lattice step of the initial preferences (0.2: 6 for m = 2)."""
    pbuffer_num: int
    pbuffer_size: int
    sparsity: float
    """``--sparsity``: η of PGMORL's task-selection metric H − η·S, in raw return units."""
    num_weight_candidates: int
    eval_num: int
    num_processes: int
    """``--num-processes``: parallel env copies per task (run.py: 4)."""
    num_steps: int = 2048
    """``--num-steps``: steps per env copy per PPO iteration (run.py: 2048)."""
    gamma: float = 0.995
    from_script: frozenset[str] = field(default_factory=frozenset)
    """Which of the fields above the script sets; the others come from :data:`RUN_DEFAULTS`."""

    @property
    def samples_per_task(self) -> int:
        """Env steps per task per PPO iteration: ``num_processes × num_steps``."""
        return self.num_processes * self.num_steps

    @property
    def total_steps(self) -> int:
        """Interaction of the whole run: ``num_env_steps`` for each of the n tasks."""
        return self.num_env_steps * self.num_tasks

    def source(self, name: str) -> str:
        """The mit-gfx/PGMORL file that sets field ``name``."""
        if name not in {f.name for f in dataclasses.fields(self)}:
            raise ValueError(f"name: expected a field of PGMORLEnvSettings, got {name!r}")
        return self.script if name in self.from_script else RUN_DEFAULTS


def _script(env_id: str, script: str, **values: Any) -> PGMORLEnvSettings:
    return PGMORLEnvSettings(
        env_id=env_id, script=script, from_script=frozenset(values), **_RUN_PY | values
    )


# What morl/run.py passes to every run (a script's own value wins): --num-processes 4,
# --num-steps 2048, --gamma 0.995. Every script sets the other fields itself.
_RUN_PY: dict[str, Any] = {"num_processes": 4, "num_steps": 2048, "gamma": 0.995}

# The values below are read off the scripts in mit-gfx/PGMORL (each sets the same values for
# every algorithm it runs: pgmorl, ra, moead, pfa, random).
_TWO_OBJECTIVES = {
    "delta_weight": 0.2,
    "pbuffer_num": 100,
    "pbuffer_size": 2,
    "num_weight_candidates": 7,
    "num_tasks": 6,
    "sparsity": 1.0,
}
PGMORL_SETTINGS: dict[str, PGMORLEnvSettings] = {
    s.env_id: s
    for s in (
        _script(
            "mo-HalfCheetah-v2",
            "scripts/halfcheetah-v2.py",
            num_env_steps=5_000_000,
            warm_up_iterations=80,
            rl_update_num=20,
            eval_num=1,
            **_TWO_OBJECTIVES,
        ),
        _script(
            "mo-Hopper-v2",
            "scripts/hopper-v2.py",
            num_env_steps=8_000_000,
            warm_up_iterations=200,
            rl_update_num=40,
            eval_num=1,
            **_TWO_OBJECTIVES,
        ),
        _script(
            "mo-Swimmer-v2",
            "scripts/swimmer-v2.py",
            num_env_steps=2_000_000,
            warm_up_iterations=40,
            rl_update_num=10,
            eval_num=1,
            **_TWO_OBJECTIVES,
        ),
        _script(
            "mo-Walker2d-v2",
            "scripts/walker2d-v2.py",
            num_env_steps=5_000_000,
            warm_up_iterations=80,
            rl_update_num=20,
            eval_num=1,
            **_TWO_OBJECTIVES,
        ),
        _script(
            "mo-Ant-v2",
            "scripts/ant-v2.py",
            num_env_steps=8_000_000,
            warm_up_iterations=200,
            rl_update_num=40,
            eval_num=1,
            **_TWO_OBJECTIVES,
        ),
        _script(
            "mo-Humanoid-v2",
            "scripts/humanoid-v2.py",
            num_env_steps=20_000_000,
            warm_up_iterations=200,
            rl_update_num=40,
            num_processes=8,
            gamma=0.99,
            eval_num=6,
            **_TWO_OBJECTIVES,
        ),
        _script(
            "mo-Hopper-v3",
            "scripts/hopper-v3.py",
            num_env_steps=8_000_000,
            warm_up_iterations=200,
            rl_update_num=40,
            delta_weight=0.25,
            eval_num=1,
            pbuffer_num=20,
            pbuffer_size=2,
            num_weight_candidates=7,
            num_tasks=15,
            sparsity=1e6,
        ),
    )
}

# Envs whose PGMORL observation differs from ours: under MuJoCo 2.0 Humanoid's 84 cfrc_ext
# entries were all zero (gym issues #1541, #1711); --preset paper reproduces that.
_PGMORL_OBSERVATIONS: dict[str, dict[str, Any]] = {"mo-Humanoid-v2": {"contact_forces": False}}

# Algorithms whose config has a field for n (the policies / preferences trained at once).
_TASK_FIELDS: dict[str, tuple[str, ...]] = {
    "pg-meta-morl": ("num_tasks",),
    "meta-morl": ("num_tasks", "finetune_tasks"),
    "ra": ("num_tasks",),
    "moead": ("num_tasks",),
    "pgmorl": ("num_tasks",),
    "nsga2": ("population_size",),
}


def pgmorl_settings(env_id: str) -> PGMORLEnvSettings:
    """PGMORL's settings for ``env_id``; ``ValueError`` naming ``env_id`` if it has none."""
    if env_id not in PGMORL_SETTINGS:
        raise ValueError(
            f"env_id: PGMORL has no run script for {env_id!r}; expected one of "
            f"{sorted(PGMORL_SETTINGS)}"
        )
    return PGMORL_SETTINGS[env_id]


def protocol_values(
    env_id: str,
    algo: str,
    *,
    total_steps: int | None = None,
    steps_per_task: int | None = None,
) -> Tables:
    """PGMORL's settings for ``env_id`` as pgmm config values of ``algo``, by section.

    ``total_steps`` and ``steps_per_task`` replace PGMORL's budget and samples per task per
    iteration (for a smaller run); PGMORL's schedules in iterations (warm-up, update interval,
    NSGA-II's refinement) then keep their share of the budget, rounded to whole iterations.
    """
    s = pgmorl_settings(env_id)
    samples = steps_per_task or s.samples_per_task
    budget = total_steps or s.total_steps
    share = budget / s.total_steps  # 1 at PGMORL's own budget

    def iterations(count: int) -> int:  # PGMORL's iterations of its samples, in env steps
        return max(1, round(count * s.samples_per_task * share / samples)) * samples

    ppo: dict[str, Any] = {"steps_per_task": samples, "gamma": s.gamma}
    # PGMORL's processes are our env copies; another batch size resolves them per env.
    ppo["num_envs"] = s.num_processes if samples == s.samples_per_task else None
    run: dict[str, Any] = {"env_id": env_id, "total_steps": budget, "eval_episodes": s.eval_num}
    run.update(_PGMORL_OBSERVATIONS.get(env_id, {}))
    algorithm: dict[str, Any] = {name: s.num_tasks for name in _TASK_FIELDS.get(algo, ())}
    if algo == "pgmorl":
        algorithm.update(
            warmup_steps=iterations(s.warm_up_iterations),
            update_steps=iterations(s.rl_update_num),
            num_buffers=s.pbuffer_num,
            buffer_size=s.pbuffer_size,
            eta=s.sparsity,
            weight_candidates=s.num_weight_candidates,
        )
    elif algo == "nsga2":  # a generation is PGMORL's interval between two selections
        algorithm["refine_steps"] = iterations(s.rl_update_num)
    return {"run": run, "ppo": ppo, "algorithm": algorithm}


@dataclass(frozen=True)
class Preset:
    """A named grid and the settings of its runs."""

    name: str
    description: str
    envs: tuple[str, ...]
    algos: tuple[str, ...]
    seeds: int
    pgmorl_protocol: bool
    """Apply PGMORL's per-environment settings (:func:`protocol_values`)."""
    total_steps: int | Mapping[str, int] | None = None
    """Budget of every run, or per env; ``None``: PGMORL's (with ``pgmorl_protocol``)."""
    steps_per_task: int | None = None
    """Samples per task per iteration; ``None``: PGMORL's (with ``pgmorl_protocol``)."""
    adaptation_envs: tuple[str, ...] = ()
    """Where ``--adaptation`` makes Fig. 5 (empty: every env of the grid)."""
    adaptation_preferences: int = 30
    adaptation_iterations: int = 15
    extra: Mapping[str, Tables] = field(default_factory=dict)
    """Per algorithm, config values by section applied on top."""

    def budget(self, env_id: str) -> int | None:
        if isinstance(self.total_steps, Mapping):
            return self.total_steps.get(env_id)
        return self.total_steps

    def values(self, env_id: str, algo: str) -> Tables:
        """The config values this preset sets for one run, by section."""
        if self.pgmorl_protocol:
            tables = protocol_values(
                env_id,
                algo,
                total_steps=self.budget(env_id),
                steps_per_task=self.steps_per_task,
            )
        else:
            tables = {"run": {"env_id": env_id}, "ppo": {}, "algorithm": {}}
            if self.budget(env_id) is not None:
                tables["run"]["total_steps"] = self.budget(env_id)
            if self.steps_per_task is not None:
                tables["ppo"]["steps_per_task"] = self.steps_per_task
        for section, values in self.extra.get(algo, {}).items():
            tables[section].update(values)
        return tables


TABLE_I_ALGOS = ("ra", "moead", "meta-morl", "pg-meta-morl")

PRESETS: dict[str, Preset] = {
    p.name: p
    for p in (
        Preset(
            name="paper",
            description="the paper's grid: Table I's seven environments and four algorithms, "
            "5 seeds, PGMORL's per-environment settings and budgets (12M-120M steps a run)",
            envs=tuple(PGMORL_SETTINGS),
            algos=TABLE_I_ALGOS,
            seeds=5,
            pgmorl_protocol=True,
            adaptation_envs=("mo-Ant-v2", "mo-Humanoid-v2"),
        ),
        Preset(
            name="campaign",
            description="the paper's protocol at 1M steps a run on all seven environments, "
            "Table I's algorithms plus PGMORL, 3 seeds; 2,048 samples per task per iteration "
            "(PGMORL: 8,192) so that every run gets tens of iterations",
            envs=tuple(PGMORL_SETTINGS),
            algos=(*TABLE_I_ALGOS, "pgmorl"),
            seeds=3,
            pgmorl_protocol=True,
            total_steps=1_000_000,
            steps_per_task=2048,
            adaptation_envs=("mo-Ant-v2", "mo-Humanoid-v2"),
        ),
        Preset(
            name="quick",
            description="one environment (mo-HalfCheetah-v2), 2 seeds, 800k steps a run, "
            "pgmm's default PPO settings: a comparison in about 15 minutes on 2 cores",
            envs=("mo-HalfCheetah-v2",),
            algos=TABLE_I_ALGOS,
            seeds=2,
            pgmorl_protocol=False,
            total_steps=800_000,
            adaptation_iterations=5,
            # PGMORL's and NSGA-II's schedules are in env steps per policy; shrink them with the
            # budget (about 133k steps per policy) so that both get past their first stage.
            extra={
                "pgmorl": {"algorithm": {"warmup_steps": 24_576, "update_steps": 8192}},
                "nsga2": {"algorithm": {"refine_steps": 8192}},
            },
        ),
    )
}


def preset(name: str) -> Preset:
    """The preset called ``name``; ``ValueError`` naming ``preset`` otherwise."""
    if name not in PRESETS:
        raise ValueError(f"preset: expected one of {sorted(PRESETS)}, got {name!r}")
    return PRESETS[name]


def merge_tables(*layers: Mapping[str, Mapping[str, Any]]) -> Tables:
    """Section-wise union of config values; later layers win."""
    merged: Tables = {"run": {}, "ppo": {}, "algorithm": {}}
    for layer in layers:
        for section, values in layer.items():
            if section not in merged:
                raise ValueError(f"section: expected one of {sorted(merged)}, got {section!r}")
            merged[section].update(values)
    return merged


def protocol_table(env_ids: tuple[str, ...] | None = None) -> str:
    """Markdown table of PGMORL's per-environment settings (the README shows it)."""
    rows = [
        "| Environment | samples per task per iteration | n | gamma | eval episodes | "
        "budget (steps per task × n) | PGMORL warm-up / update iterations | source |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for env_id in env_ids or tuple(PGMORL_SETTINGS):
        s = pgmorl_settings(env_id)
        rows.append(
            f"| {env_id} | {s.num_processes} × {s.num_steps} = {s.samples_per_task:,} | "
            f"{s.num_tasks} | {s.gamma} | {s.eval_num} | "
            f"{_millions(s.num_env_steps)} × {s.num_tasks} = {_millions(s.total_steps)} | "
            f"{s.warm_up_iterations} / {s.rl_update_num} | `{s.script}` |"
        )
    return "\n".join(rows) + "\n"


def _millions(steps: int) -> str:
    value = steps / 1e6
    return f"{value:g}M" if math.isclose(value, round(value, 1)) else f"{steps:,}"


@dataclass(frozen=True)
class PaperRow:
    """One environment of the paper's Table I: mean H and S over 5 seeds, in the paper's units."""

    h_exponent: int
    """H is printed in units of 10^h_exponent."""
    h: tuple[float, float, float, float]
    """H of RA, MOEA/D, Meta-MORL and PG-Meta-MORL (:data:`TABLE_I_ALGOS` order)."""
    s_exponent: int
    s: tuple[float, float, float, float]


# Table I of the paper, typed in from its text (the ranks and average ranks it prints follow
# from these values; :func:`pgmm.bench.paper_table` recomputes them, and a test checks them).
# Budgets: PGMORL's, see :func:`pgmorl_settings` (5M-20M steps per task x n tasks).
PAPER_TABLE_I: dict[str, PaperRow] = {
    "mo-HalfCheetah-v2": PaperRow(6, (5.66, 5.69, 5.21, 5.72), 3, (21.73, 17.81, 4.25, 5.96)),
    "mo-Hopper-v2": PaperRow(7, (2.13, 2.09, 1.18, 1.94), 4, (4.00, 3.24, 3.92, 0.50)),
    "mo-Swimmer-v2": PaperRow(4, (2.67, 1.58, 1.16, 2.34), 1, (8.40, 0.30, 2.17, 1.10)),
    "mo-Walker2d-v2": PaperRow(6, (3.49, 3.63, 2.17, 3.57), 4, (0.47, 2.09, 3.68, 0.02)),
    "mo-Ant-v2": PaperRow(6, (6.07, 6.37, 2.53, 6.60), 4, (4.61, 2.40, 0.85, 0.57)),
    "mo-Humanoid-v2": PaperRow(7, (3.29, 4.25, 2.11, 4.51), 4, (7.93, 1.14, 0.97, 0.25)),
    "mo-Hopper-v3": PaperRow(10, (3.29, 3.58, 2.52, 3.62), 3, (0.78, 0.72, 9.87, 4.56)),
}
