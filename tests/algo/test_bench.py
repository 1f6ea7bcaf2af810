"""`pgmm bench`: grid, resume, Table I layout with ranks, figures."""

from __future__ import annotations

import csv

import pytest

from pgmm.bench import (
    BenchPlan,
    CellStats,
    average_ranks,
    build_table,
    make_plan,
    run_bench,
)
from pgmm.config import MOEADConfig, PGMetaMORLConfig, PPOConfig, RAConfig

TINY_PPO = {"steps_per_task": 64, "num_envs": 2, "update_epochs": 1, "num_minibatches": 2}


def test_average_ranks_by_hand():
    assert average_ranks([3.0, 1.0, 2.0], larger_is_better=True) == [1.0, 3.0, 2.0]
    assert average_ranks([3.0, 1.0, 2.0], larger_is_better=False) == [3.0, 1.0, 2.0]
    assert average_ranks([1.0, 1.0, 0.0, 1.0], larger_is_better=True) == [2.0, 2.0, 4.0, 2.0]


def test_table_layout_and_ranks_match_a_hand_made_example():
    plan = BenchPlan(
        envs=("envA", "envB"),
        algos=("ra", "pg-meta-morl"),
        seeds=(0, 1),
        total_steps={"envA": 1, "envB": 1},
        ppo=PPOConfig(),
    )
    stats = {
        ("envA", "ra", "H"): CellStats(5.0e6, 0.1e6, 2),
        ("envA", "pg-meta-morl", "H"): CellStats(6.0e6, 0.2e6, 2),
        ("envA", "ra", "S"): CellStats(30.0, 1.0, 2),
        ("envA", "pg-meta-morl", "S"): CellStats(20.0, 1.0, 2),
        ("envB", "ra", "H"): CellStats(4.0e4, 0.0, 2),
        ("envB", "pg-meta-morl", "H"): CellStats(2.0e4, 0.0, 2),
        ("envB", "ra", "S"): CellStats(1.0, 0.0, 2),
        ("envB", "pg-meta-morl", "S"): CellStats(3.0, 0.0, 2),
    }
    markdown, rows = build_table(plan, stats)
    lines = markdown.splitlines()
    assert "| Environment | Metric | RA | PG-Meta-MORL |" in lines
    assert "| envA | H (×10^6) | 5.00 ± 0.10 (2) | **6.00 ± 0.20 (1)** |" in lines
    assert "| envA | S (×10^1) | 3.00 ± 0.10 (2) | **2.00 ± 0.10 (1)** |" in lines
    assert "| envB | H (×10^4) | **4.00 ± 0.00 (1)** | 2.00 ± 0.00 (2) |" in lines
    assert "| Average rank | H | 1.50 | 1.50 |" in lines
    assert "| Average rank | S | 1.50 | 1.50 |" in lines
    assert "reference point: the origin" in markdown
    assert "negative entry are left out" in markdown
    ranks = {(r["env"], r["metric"], r["algo"]): r["rank"] for r in rows}
    assert ranks["envB", "S", "ra"] == 1.0
    assert ranks["average", "H", "pg-meta-morl"] == 1.5


def test_presets_and_bad_options():
    paper = make_plan(preset="paper")
    assert len(paper.envs) == 7
    assert paper.total_steps["mo-Humanoid-v2"] == 120_000_000
    assert paper.total_steps["mo-Swimmer-v2"] == 12_000_000
    assert len(paper.seeds) == 5
    with pytest.raises(ValueError, match="--preset"):
        make_plan(preset="huge")
    with pytest.raises(ValueError, match="--algo: unknown algorithm 'dqn'"):
        make_plan(algos=["dqn"], total_steps=10)
    with pytest.raises(ValueError, match="--total-steps: required without --preset"):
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
    assert markdown.count("| mo-ToyPointMass") == 4  # 2 envs x (H, S)
    with (tmp_path / "table.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert {r["algo"] for r in rows} == {"ra", "moead"}
    assert len([r for r in rows if r["env"] != "average"]) == 8
    for env in plan.envs:
        assert (tmp_path / f"fronts_{env}.png").read_bytes()[:4] == b"\x89PNG"
    # a second call skips the finished runs and rewrites the same table
    log.clear()
    assert run_bench(plan, tmp_path, log=log.append) == markdown
    assert sum(line.startswith("skip") for line in log) == 4


def test_adaptation_figure(tmp_path):
    plan = make_plan(
        envs=["mo-ToyPointMass-v0"],
        algos=["pg-meta-morl"],
        seeds=1,
        total_steps=512,
        ppo_overrides=TINY_PPO,
        algorithm_configs={"pg-meta-morl": PGMetaMORLConfig(num_tasks=3, candidates=8)},
        adaptation_preferences=4,
        adaptation_iterations=2,
    )
    run_bench(plan, tmp_path, adaptation=True, log=lambda _: None)
    assert (tmp_path / "adaptation_mo-ToyPointMass-v0.png").read_bytes()[:4] == b"\x89PNG"
    import json

    curves = json.loads((tmp_path / "adaptation_mo-ToyPointMass-v0.json").read_text())
    assert set(curves) == {"meta-policy", "random"}
    assert all(len(v) == 3 for v in curves.values())  # before training + 2 iterations


def test_a_benchmark_folder_with_other_settings_is_refused(tmp_path):
    kwargs = dict(
        envs=["mo-ToyPointMass-v0"], algos=["ra"], seeds=1, ppo_overrides=TINY_PPO,
        algorithm_configs={"ra": RAConfig(num_tasks=3)},
    )  # fmt: skip
    run_bench(make_plan(total_steps=192, **kwargs), tmp_path, log=lambda _: None)
    with pytest.raises(ValueError, match="holds a run with other settings"):
        run_bench(make_plan(total_steps=384, **kwargs), tmp_path, log=lambda _: None)
