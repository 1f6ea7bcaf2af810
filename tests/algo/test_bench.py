"""`pgmm bench`: grid, resume, Table I layout with ranks, figures."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from pgmm.bench import (
    BenchPlan,
    CellStats,
    MissingAdaptationData,
    adaptation_curves,
    average_ranks,
    build_table,
    make_plan,
    run_bench,
)
from pgmm.config import MOEADConfig, PGMetaMORLConfig, RAConfig

TINY_PPO = {"steps_per_task": 64, "num_envs": 2, "update_epochs": 1, "num_minibatches": 2}


def test_average_ranks_by_hand():
    assert average_ranks([3.0, 1.0, 2.0], larger_is_better=True) == [1.0, 3.0, 2.0]
    assert average_ranks([3.0, 1.0, 2.0], larger_is_better=False) == [3.0, 1.0, 2.0]
    assert average_ranks([1.0, 1.0, 0.0, 1.0], larger_is_better=True) == [2.0, 2.0, 4.0, 2.0]


def test_table_layout_and_ranks_match_a_hand_made_example():
    plan = BenchPlan(envs=("envA", "envB"), algos=("ra", "pg-meta-morl"), seeds=(0, 1))
    stats = {
        ("envA", "ra", "H"): CellStats(5.0e6, 0.1e6, 2),
        ("envA", "pg-meta-morl", "H"): CellStats(6.0e6, 0.2e6, 2),
        ("envA", "ra", "S"): CellStats(30.0, 1.0, 2),
        ("envA", "pg-meta-morl", "S"): CellStats(20.0, 1.0, 2),
        ("envB", "ra", "H"): CellStats(4.0e4, 0.0, 2),
        ("envB", "pg-meta-morl", "H"): CellStats(2.0e4, 0.0, 2),
        ("envB", "ra", "S"): CellStats(1.0, 0.0, 2),
        ("envB", "pg-meta-morl", "S"): CellStats(3.0, 0.0, 2),
        ("envA", "ra", "learning_steps"): CellStats(1.0e6, 0.0, 2),
        ("envA", "pg-meta-morl", "learning_steps"): CellStats(0.98e6, 0.0, 2),
        ("envA", "ra", "eval_steps"): CellStats(0.05e6, 0.0, 2),
        ("envA", "pg-meta-morl", "eval_steps"): CellStats(0.31e6, 0.0, 2),
    }
    markdown, rows = build_table(plan, stats)
    lines = markdown.splitlines()
    assert "| Environment | Metric | RA | PG-Meta-MORL |" in lines
    assert "| envA | H (×10^6) | 5.00 ± 0.10 (2) | **6.00 ± 0.20 (1)** |" in lines
    assert "| envA | S (×10^1) | 3.00 ± 0.10 (2) | **2.00 ± 0.10 (1)** |" in lines
    assert "| envB | H (×10^4) | **4.00 ± 0.00 (1)** | 2.00 ± 0.00 (2) |" in lines
    assert "| Average rank | H | 1.50 | 1.50 |" in lines
    assert "| Average rank | S | 1.50 | 1.50 |" in lines
    # what each algorithm spent, where it is known (envB's runs did not report it)
    assert "| envA | steps: learning + evaluation (×10^6) | 1.00 + 0.05 | 0.98 + 0.31 |" in lines
    assert not any(line.startswith("| envB | steps") for line in lines)
    assert "reference point: the origin" in markdown
    assert "negative entry are left out" in markdown
    ranks = {(r["env"], r["metric"], r["algo"]): r["rank"] for r in rows}
    assert ranks["envB", "S", "ra"] == 1.0
    assert ranks["average", "H", "pg-meta-morl"] == 1.5
    spent = {(r["env"], r["metric"], r["algo"]): r["mean"] for r in rows if r["rank"] == ""}
    assert spent["envA", "eval_steps", "pg-meta-morl"] == 0.31e6


def test_presets_and_bad_options():
    paper = make_plan(preset="paper")
    assert len(paper.envs) == 7
    assert paper.algos == ("ra", "moead", "meta-morl", "pg-meta-morl")
    assert paper.settings("mo-Humanoid-v2", "ra", 0).run.total_steps == 120_000_000
    assert paper.settings("mo-Swimmer-v2", "moead", 0).run.total_steps == 12_000_000
    assert len(paper.seeds) == 5
    assert paper.figure_envs() == ("mo-Ant-v2", "mo-Humanoid-v2")
    # explicit options win over the preset, for every run of the grid
    small = make_plan(preset="paper", total_steps=10**6, ppo_overrides={"steps_per_task": 4096})
    settings = small.settings("mo-Hopper-v3", "pg-meta-morl", 3)
    assert (settings.run.total_steps, settings.run.seed) == (10**6, 3)
    assert settings.ppo.steps_per_task == 4096
    assert settings.algorithm.num_tasks == 15
    with pytest.raises(ValueError, match=r"^preset: expected one of"):
        make_plan(preset="huge")
    with pytest.raises(ValueError, match=r"^algos: unknown algorithm 'dqn'"):
        make_plan(algos=["dqn"], total_steps=10)
    with pytest.raises(ValueError, match=r"^envs: unknown environment 'mo-Nowhere-v0'"):
        make_plan(envs=["mo-Nowhere-v0"], total_steps=10)
    with pytest.raises(ValueError, match=r"^total_steps: required without a preset"):
        make_plan(envs=["mo-HalfCheetah-v2"])


def test_a_two_by_two_grid_writes_table_and_figures_and_resumes(tmp_path):
    plan = make_plan(
        envs=["mo-ToyPointMass-v0", "mo-ToyPointMass3-v0"],
        algos=["ra", "moead"],
        seeds=1,
        total_steps=384,
        ppo_overrides=TINY_PPO,
        algorithm_configs={
            "ra": RAConfig(num_tasks=3),
            "moead": MOEADConfig(num_tasks=3, neighbourhood=2, share_interval=1),
        },
    )
    log = []
    markdown = run_bench(plan, tmp_path, log=log.append)
    assert sum(line.startswith("run:") for line in log) == 4
    assert markdown.count("| mo-ToyPointMass") == 6  # 2 envs x (steps, H, S)
    with (tmp_path / "table.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert {r["algo"] for r in rows} == {"ra", "moead"}
    assert len([r for r in rows if r["env"] != "average"]) == 16  # 2 x 2 x (H, S, L, E)
    for r in rows:
        if r["metric"] == "learning_steps":
            assert 0 < float(r["mean"]) <= 384  # the budget of learning steps holds
    for env in plan.envs:
        assert (tmp_path / f"fronts_{env}.png").read_bytes()[:4] == b"\x89PNG"
    # a second call skips the finished runs and rewrites the same table
    log.clear()
    assert run_bench(plan, tmp_path, log=log.append) == markdown
    assert sum(line.startswith("skip") for line in log) == 4


def _tiny_pg_meta_morl_plan(envs: list[str], *, seeds: int, preferences: int, iterations: int):
    """A pg-meta-morl grid of a few seconds, with Fig. 5 settings."""
    return make_plan(
        envs=envs,
        algos=["pg-meta-morl"],
        seeds=seeds,
        total_steps=512,
        ppo_overrides=TINY_PPO,
        algorithm_configs={"pg-meta-morl": PGMetaMORLConfig(num_tasks=3, candidates=8)},
        adaptation_preferences=preferences,
        adaptation_iterations=iterations,
    )


def test_adaptation_figure(tmp_path):
    plan = _tiny_pg_meta_morl_plan(["mo-ToyPointMass-v0"], seeds=2, preferences=4, iterations=2)
    log: list[str] = []
    run_bench(plan, tmp_path, adaptation=True, log=log.append)
    progress = [line for line in log if line.startswith("adaptation: ")]
    assert len(progress) == 8  # started and done, for 2 seeds x 2 initialisations
    assert progress[0] == (
        "adaptation: mo-ToyPointMass-v0 seed 0, from the meta-policy: 4 preferences x 2 iterations"
    )
    assert progress[3].startswith("adaptation: mo-ToyPointMass-v0 seed 0, from scratch: done")
    assert (tmp_path / "adaptation_mo-ToyPointMass-v0.png").read_bytes()[:4] == b"\x89PNG"

    curves = json.loads((tmp_path / "adaptation_mo-ToyPointMass-v0.json").read_text())
    assert curves["seeds"] == [0, 1]  # every seed of the grid
    for init in ("meta-policy", "random"):
        assert len(curves[init]["per_seed"]) == 2
        assert all(len(v) == 3 for v in curves[init]["per_seed"])  # before + 2 iterations
        per_seed = np.asarray(curves[init]["per_seed"])
        np.testing.assert_allclose(curves[init]["mean"], per_seed.mean(axis=0))
        np.testing.assert_allclose(curves[init]["std"], per_seed.std(axis=0))
    table = (tmp_path / "adaptation_mo-ToyPointMass-v0.md").read_text()
    assert "mean ± std over seeds 0, 1" in table
    assert table.count("\n| ") == 4  # header + iterations 0, 1, 2
    # the results as committed (no .pt files) rebuild the same curves, table and figure
    for pt in tmp_path.rglob("*.pt"):
        pt.unlink()
    (tmp_path / "adaptation_mo-ToyPointMass-v0.json").unlink()
    log.clear()
    run_bench(plan, tmp_path, adaptation=True, table_only=True, log=log.append)
    assert log == []  # nothing ran
    again = json.loads((tmp_path / "adaptation_mo-ToyPointMass-v0.json").read_text())
    assert again == curves
    assert (tmp_path / "adaptation_mo-ToyPointMass-v0.md").read_text() == table


def test_table_only_draws_fig5_of_the_environments_that_have_runs(tmp_path):
    settings = dict(seeds=1, preferences=2, iterations=1)
    one = _tiny_pg_meta_morl_plan(["mo-ToyPointMass-v0"], **settings)
    run_bench(one, tmp_path, log=lambda _: None)
    both = _tiny_pg_meta_morl_plan(["mo-ToyPointMass-v0", "mo-ToyPointMass3-v0"], **settings)
    log: list[str] = []
    run_bench(both, tmp_path, adaptation=True, table_only=True, log=log.append)
    assert (tmp_path / "adaptation_mo-ToyPointMass-v0.png").exists()
    assert not (tmp_path / "adaptation_mo-ToyPointMass3-v0.png").exists()
    assert log[-1].startswith("adaptation: needs a finished pg-meta-morl run for mo-ToyPointMass3")
    assert log[-1].endswith("; no Fig. 5 for mo-ToyPointMass3-v0")
    # asked for directly, the missing data is an error (a ValueError naming what is missing)
    with pytest.raises(MissingAdaptationData, match="mo-ToyPointMass3-v0"):
        adaptation_curves(both, tmp_path, "mo-ToyPointMass3-v0", log=log.append)


def test_plan_json_lists_every_environment_run_into_the_folder(tmp_path):
    kwargs = dict(
        algos=["ra"],
        seeds=1,
        total_steps=192,
        ppo_overrides=TINY_PPO,
        algorithm_configs={"ra": RAConfig(num_tasks=3)},
    )
    for env in ("mo-ToyPointMass-v0", "mo-ToyPointMass3-v0", "mo-ToyPointMass-v0"):
        run_bench(make_plan(envs=[env], **kwargs), tmp_path, log=lambda _: None)
    plan = json.loads((tmp_path / "plan.json").read_text())
    assert plan["envs"] == ["mo-ToyPointMass-v0", "mo-ToyPointMass3-v0"]
    # other settings: the record is this plan's alone
    run_bench(
        make_plan(envs=["mo-ToyPointMass3-v0"], **{**kwargs, "seeds": 2}),
        tmp_path,
        log=lambda _: None,
    )
    plan = json.loads((tmp_path / "plan.json").read_text())
    assert plan["envs"] == ["mo-ToyPointMass3-v0"]
    assert plan["seeds"] == [0, 1]


def test_table_only_needs_an_existing_folder(tmp_path):
    plan = make_plan(envs=["mo-ToyPointMass-v0"], algos=["ra"], seeds=1, total_steps=192)
    with pytest.raises(ValueError, match=r"^out: .* is not a benchmark folder"):
        run_bench(plan, tmp_path / "missing", table_only=True)


def test_a_benchmark_folder_with_other_settings_is_refused(tmp_path):
    kwargs = dict(
        envs=["mo-ToyPointMass-v0"],
        algos=["ra"],
        seeds=1,
        ppo_overrides=TINY_PPO,
        algorithm_configs={"ra": RAConfig(num_tasks=3)},
    )
    run_bench(make_plan(total_steps=192, **kwargs), tmp_path, log=lambda _: None)
    with pytest.raises(ValueError, match="holds a run with other settings"):
        run_bench(make_plan(total_steps=384, **kwargs), tmp_path, log=lambda _: None)
