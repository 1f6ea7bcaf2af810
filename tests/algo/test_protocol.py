"""PGMORL's per-environment settings (mit-gfx/PGMORL scripts/*.py) and the presets built on them.

The expected values are typed in from PGMORL's run scripts (and morl/run.py for what every run
shares), independently of the table in pgmm.protocol, so a slip in either one fails here.
"""

from __future__ import annotations

import json

import pytest

from pgmm.bench import paper_table, paper_table_ranks
from pgmm.cli import main
from pgmm.protocol import (
    PGMORL_SETTINGS,
    PRESETS,
    pgmorl_settings,
    preset,
    protocol_table,
    protocol_values,
)

# env: (script, --num-env-steps, --num-tasks, processes, gamma, --eval-num, warm-up, update,
#       --delta-weight, --pbuffer-num, --sparsity)
PGMORL_SCRIPTS = {
    "mo-HalfCheetah-v2": ("halfcheetah-v2", 5e6, 6, 4, 0.995, 1, 80, 20, 0.2, 100, 1.0),
    "mo-Hopper-v2": ("hopper-v2", 8e6, 6, 4, 0.995, 1, 200, 40, 0.2, 100, 1.0),
    "mo-Swimmer-v2": ("swimmer-v2", 2e6, 6, 4, 0.995, 1, 40, 10, 0.2, 100, 1.0),
    "mo-Walker2d-v2": ("walker2d-v2", 5e6, 6, 4, 0.995, 1, 80, 20, 0.2, 100, 1.0),
    "mo-Ant-v2": ("ant-v2", 8e6, 6, 4, 0.995, 1, 200, 40, 0.2, 100, 1.0),
    "mo-Humanoid-v2": ("humanoid-v2", 20e6, 6, 8, 0.99, 6, 200, 40, 0.2, 100, 1.0),
    "mo-Hopper-v3": ("hopper-v3", 8e6, 15, 4, 0.995, 1, 200, 40, 0.25, 20, 1e6),
}


@pytest.mark.parametrize("env_id", sorted(PGMORL_SCRIPTS))
def test_the_table_holds_pgmorls_script_values(env_id):
    script, steps, n, processes, gamma, evals, warmup, update, delta, pbuffers, eta = (
        PGMORL_SCRIPTS[env_id]
    )
    s = pgmorl_settings(env_id)
    assert s.script == f"scripts/{script}.py"
    assert (s.num_env_steps, s.num_tasks, s.num_processes, s.num_steps) == (
        steps,
        n,
        processes,
        2048,
    )
    assert (s.gamma, s.eval_num, s.warm_up_iterations, s.rl_update_num) == (
        gamma,
        evals,
        warmup,
        update,
    )
    assert (s.delta_weight, s.pbuffer_num, s.pbuffer_size, s.sparsity) == (delta, pbuffers, 2, eta)
    assert s.num_weight_candidates == 7
    assert s.samples_per_task == processes * 2048
    assert s.total_steps == steps * n
    # every value names its file: the script where it sets it, morl/run.py otherwise
    assert s.source("num_env_steps") == s.source("num_tasks") == s.script
    assert s.source("num_steps") == "morl/run.py"
    expected = s.script if env_id == "mo-Humanoid-v2" else "morl/run.py"
    assert s.source("num_processes") == s.source("gamma") == expected
    with pytest.raises(ValueError, match="name: expected a field"):
        s.source("learning_rate")


def test_n_preferences_fill_the_lattice_of_pgmorls_delta_weight():
    for s in PGMORL_SETTINGS.values():
        m = 3 if s.env_id == "mo-Hopper-v3" else 2
        divisions = round(1 / s.delta_weight)
        from math import comb

        assert s.num_tasks == comb(divisions + m - 1, m - 1)


@pytest.mark.parametrize("algo", ["ra", "moead", "meta-morl", "pg-meta-morl", "pgmorl", "nsga2"])
def test_paper_values_apply_the_shared_settings_to_every_algorithm(algo):
    values = protocol_values("mo-Humanoid-v2", algo)
    assert values["run"] == {
        "env_id": "mo-Humanoid-v2",
        "total_steps": 120_000_000,
        "eval_episodes": 6,
        "contact_forces": False,
    }
    assert values["ppo"] == {"steps_per_task": 16_384, "num_envs": 8, "gamma": 0.99}
    task_fields = {"nsga2": ["population_size"], "meta-morl": ["num_tasks", "finetune_tasks"]}
    for name in task_fields.get(algo, ["num_tasks"]):
        assert values["algorithm"][name] == 6


def test_pgmorl_schedules_in_iterations_become_env_steps():
    values = protocol_values("mo-Hopper-v3", "pgmorl")["algorithm"]
    assert values["warmup_steps"] == 200 * 8192
    assert values["update_steps"] == 40 * 8192
    assert (values["num_buffers"], values["buffer_size"], values["eta"]) == (20, 2, 1e6)
    assert values["num_tasks"] == 15
    assert protocol_values("mo-Swimmer-v2", "nsga2")["algorithm"]["refine_steps"] == 10 * 8192


def test_a_smaller_budget_keeps_each_schedules_share():
    # the campaign: 1M steps, 2,048 samples per task; HalfCheetah's warm-up is 80 x 8192 of
    # PGMORL's 30M, so 1/30 of it in whole iterations of 2,048: round(10.67) = 11
    values = protocol_values(
        "mo-HalfCheetah-v2", "pgmorl", total_steps=1_000_000, steps_per_task=2048
    )
    assert values["algorithm"]["warmup_steps"] == 11 * 2048
    assert values["algorithm"]["update_steps"] == 3 * 2048  # round(20 * 4 / 30) = 3
    assert values["ppo"] == {"steps_per_task": 2048, "num_envs": None, "gamma": 0.995}
    assert values["run"]["total_steps"] == 1_000_000
    hopper = protocol_values("mo-Hopper-v3", "pgmorl", total_steps=10**6, steps_per_task=2048)
    assert hopper["algorithm"]["update_steps"] == 2048  # at least one iteration


def test_presets():
    assert set(PRESETS) == {"paper", "campaign", "quick"}
    campaign = preset("campaign")
    assert campaign.algos == ("ra", "moead", "meta-morl", "pg-meta-morl", "pgmorl")
    assert campaign.envs == tuple(PGMORL_SETTINGS)
    assert campaign.seeds == 3
    assert campaign.values("mo-Hopper-v3", "ra")["algorithm"] == {"num_tasks": 15}
    quick = preset("quick").values("mo-Hopper-v3", "pg-meta-morl")
    assert quick["run"]["total_steps"] == 800_000
    assert quick["algorithm"] == {}
    with pytest.raises(ValueError, match=r"^preset: expected one of"):
        preset("huge")
    with pytest.raises(ValueError, match=r"^env_id: PGMORL has no run script"):
        preset("paper").values("mo-ToyPointMass-v0", "ra")


def test_the_readme_table_lists_every_environment():
    table = protocol_table()
    for env_id in PGMORL_SETTINGS:
        assert f"| {env_id} |" in table
    assert "| mo-Humanoid-v2 | 8 × 2048 = 16,384 | 6 | 0.99 | 6 | 20M × 6 = 120M |" in table


def _dry_run(capsys, *argv):
    assert main(["train", *argv, "--dry-run"]) == 0
    return json.loads(capsys.readouterr().out)["config"]


def test_dry_run_prints_the_resolved_config_and_writes_nothing(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    hopper = _dry_run(capsys, "--env", "mo-Hopper-v3", "--preset", "paper")
    assert hopper["algorithm"]["num_tasks"] == 15
    assert hopper["ppo"]["steps_per_task"] == 8192
    assert hopper["ppo"]["num_envs"] == 4
    assert hopper["run"]["total_steps"] == 120_000_000
    assert set(hopper) == {"algo", "run", "ppo", "algorithm"}
    # the command line wins over the preset
    small = _dry_run(
        capsys, "--env", "mo-Hopper-v3", "--preset", "paper", "--num-tasks", "10",
        "--total-steps", "1e6", "--algo", "ra",
    )  # flags beside their values  # fmt: skip
    assert (small["algo"], small["algorithm"]["num_tasks"]) == ("ra", 10)
    assert small["run"]["total_steps"] == 1_000_000
    assert small["ppo"]["steps_per_task"] == 8192
    # without a preset, a 3-objective env still gets 15 tasks
    assert _dry_run(capsys, "--env", "mo-Hopper-v3")["algorithm"]["num_tasks"] == 15
    assert list(tmp_path.iterdir()) == []


def test_dry_run_humanoid_paper(capsys):
    config = _dry_run(capsys, "--env", "mo-Humanoid-v2", "--preset", "paper")
    assert config["ppo"]["steps_per_task"] == 16_384
    assert config["ppo"]["num_envs"] == 8
    assert config["ppo"]["gamma"] == 0.99
    assert config["run"]["eval_episodes"] == 6
    assert config["run"]["contact_forces"] is False


def test_the_dry_run_json_is_what_the_run_folder_records(capsys, tmp_path):
    argv = ["--env", "mo-ToyPointMass-v0", "--total-steps", "256", "--steps-per-task", "64"]
    argv += ["--num-envs", "2", "--num-tasks", "2", "--candidates", "4"]
    printed = _dry_run(capsys, *argv)
    assert main(["train", *argv, "--out", str(tmp_path / "run"), "--quiet"]) == 0
    stored = json.loads((tmp_path / "run" / "config.json").read_text())["config"]
    assert stored == printed


def test_contact_forces_off_is_refused_by_envs_without_them(capsys):
    assert main(["train", "--env", "mo-Ant-v2", "--no-contact-forces", "--dry-run"]) == 2
    assert "error: --no-contact-forces: mo-Ant-v2 has no contact forces" in capsys.readouterr().err


def test_the_root_readme_shows_the_current_table():
    from pathlib import Path

    readme = Path(__file__).resolve().parents[2] / "README.md"
    assert protocol_table() in readme.read_text(encoding="utf-8")
    assert paper_table() in readme.read_text(encoding="utf-8")


# The ranks printed in the paper's Table I (RA, MOEA/D, Meta-MORL, OURS), typed in apart from
# the values in pgmm.protocol.PAPER_TABLE_I: the values must reproduce them.
PAPER_PRINTED_RANKS = {
    "mo-HalfCheetah-v2": ([3, 2, 4, 1], [4, 3, 1, 2]),
    "mo-Hopper-v2": ([1, 2, 4, 3], [4, 2, 3, 1]),
    "mo-Swimmer-v2": ([1, 3, 4, 2], [4, 1, 3, 2]),
    "mo-Walker2d-v2": ([3, 1, 4, 2], [2, 3, 4, 1]),
    "mo-Ant-v2": ([3, 2, 4, 1], [4, 3, 2, 1]),
    "mo-Humanoid-v2": ([3, 2, 4, 1], [4, 3, 2, 1]),
    "mo-Hopper-v3": ([3, 2, 4, 1], [2, 1, 4, 3]),
}


def test_the_paper_table_values_give_the_ranks_the_paper_prints():
    assert paper_table_ranks() == PAPER_PRINTED_RANKS
    table = paper_table()
    assert "| mo-Humanoid-v2 | H (×10^7) | 3.29 (3) | 4.25 (2) | 2.11 (4) | **4.51 (1)** |" in table
    # The paper prints average H ranks 2.43, 2.14, 4, 1.57; its own per-environment ranks give
    # 2.00 for MOEA/D (2+2+3+1+2+2+2 = 14 over 7), which the README notes.
    assert "| Average rank | H | 2.43 | 2.00 | 4.00 | 1.57 |" in table
    assert "| Average rank | S | 3.43 | 2.29 | 2.71 | 1.57 |" in table
