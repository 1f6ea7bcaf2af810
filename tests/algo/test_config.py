"""Config dataclasses: defaults, validation, text and TOML coercion."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import mo_metrics
from pgmm.config import (
    MetaMORLConfig,
    MOEADConfig,
    NSGA2Config,
    PGMetaMORLConfig,
    PGMORLConfig,
    PPOConfig,
    RAConfig,
    RunConfig,
    config_from_mapping,
    config_to_dict,
    default_num_tasks,
    field_docs,
    parse_field_text,
)


def test_num_envs_resolves_to_copies_that_hold_a_whole_episode():
    ppo = PPOConfig()
    assert ppo.num_envs is None  # resolved per environment:
    assert ppo.with_env_copies_for(500).num_envs == 4  # 4 copies of 512 steps
    assert ppo.with_env_copies_for(1000).num_envs == 2  # Humanoid: 2 copies of 1024 steps
    assert ppo.with_env_copies_for(5000).num_envs == 1
    assert ppo.with_env_copies_for(500).rollout_length == 512
    assert PPOConfig(steps_per_task=1024).with_env_copies_for(500).num_envs == 2
    assert PPOConfig(num_envs=8).with_env_copies_for(500).num_envs == 8  # explicit wins


def test_default_num_tasks_is_pgmorls_and_gives_three_objectives_interior_preferences():
    assert [default_num_tasks(m) for m in (1, 2, 3, 4)] == [1, 6, 15, 35]
    for m in (2, 3, 4):
        weights = mo_metrics.uniform_weights(m, default_num_tasks(m))
        interior = np.all(weights > 0, axis=1)
        assert interior.any() or m == 2
    assert not np.all(mo_metrics.uniform_weights(3, 6) > 0, axis=1).any()  # why 6 is wrong


@pytest.mark.parametrize(
    ("cls", "fields"),
    [
        (RAConfig, ("num_tasks",)),
        (MOEADConfig, ("num_tasks",)),
        (MetaMORLConfig, ("num_tasks", "finetune_tasks")),
        (PGMetaMORLConfig, ("num_tasks",)),
        (PGMORLConfig, ("num_tasks",)),
        (NSGA2Config, ("population_size",)),
    ],
)
def test_every_algorithm_trains_15_tasks_on_three_objectives_unless_told(cls, fields):
    for m, n in ((2, 6), (3, 15)):
        resolved = cls().resolved(m)
        assert all(getattr(resolved, name) == n for name in fields)
    explicit = cls(**{fields[0]: 4}).resolved(3)
    assert getattr(explicit, fields[0]) == 4


@pytest.mark.parametrize(
    "cls",
    [
        PPOConfig,
        RunConfig,
        PGMetaMORLConfig,
        RAConfig,
        MOEADConfig,
        MetaMORLConfig,
        PGMORLConfig,
        NSGA2Config,
    ],
)
def test_every_field_has_a_one_line_doc(cls):
    docs = field_docs(cls)
    assert set(docs) == {f.name for f in dataclasses.fields(cls)}
    assert all(doc and "\n" not in doc for doc in docs.values())


@pytest.mark.parametrize(
    ("cls", "kwargs", "message"),
    [
        (PPOConfig, {"gamma": 1.5}, "gamma"),
        (PPOConfig, {"num_envs": 0}, "num_envs"),
        (PPOConfig, {"steps_per_task": 1000, "num_envs": 3}, "steps_per_task"),
        (PPOConfig, {"hidden_sizes": ()}, "hidden_sizes"),
        (PPOConfig, {"reward_clip": -1.0}, "reward_clip"),
        (PPOConfig, {"entropy_coef": -0.1}, "entropy_coef"),
        (PPOConfig, {"steps_per_task": 64, "num_minibatches": 64}, "num_minibatches"),
        (PGMetaMORLConfig, {"num_tasks": 5, "candidates": 2}, "num_tasks"),
        (RunConfig, {"total_steps": 0}, "total_steps"),
        (RunConfig, {"total_steps": -5}, "total_steps"),
        (RunConfig, {"objective_estimate": "guess"}, "objective_estimate"),
        (PGMetaMORLConfig, {"eta": 2.0}, "eta"),
        (PGMetaMORLConfig, {"num_tasks": 0}, "num_tasks"),
        (PGMetaMORLConfig, {"augment_estimate": "x"}, "augment_estimate"),
        (MOEADConfig, {"num_tasks": 6, "neighbourhood": 9}, "neighbourhood"),
        (PGMetaMORLConfig, {"prediction_data": "some"}, "prediction_data"),
        (RAConfig, {"num_tasks": 2.5}, "num_tasks"),
    ],
)
def test_bad_values_name_the_field(cls, kwargs, message):
    with pytest.raises(ValueError, match=message):
        cls(**kwargs)


def test_a_resolved_n_is_validated_too():
    with pytest.raises(ValueError, match="neighbourhood: expected at most num_tasks=6"):
        MOEADConfig(neighbourhood=9).resolved(2)


def test_parse_field_text():
    assert parse_field_text(RunConfig, "total_steps", "5e6") == 5_000_000
    assert parse_field_text(PPOConfig, "hidden_sizes", "32, 16") == (32, 16)
    assert parse_field_text(RunConfig, "ref_point", "none") is None
    assert parse_field_text(RunConfig, "ref_point", "0,-1.5") == (0.0, -1.5)
    assert parse_field_text(PPOConfig, "lr_decay", "false") is False
    with pytest.raises(ValueError, match="--total-steps: expected a whole number"):
        parse_field_text(RunConfig, "total_steps", "1.5")
    with pytest.raises(ValueError, match="--gamma: expected a number"):
        parse_field_text(PPOConfig, "gamma", "high")


def test_config_from_mapping_rejects_unknown_keys_with_a_suggestion():
    with pytest.raises(ValueError, match=r"\[ppo\]: unknown setting 'gama'; did you mean 'gamma'"):
        config_from_mapping(PPOConfig, {"gama": 0.9}, where="[ppo]")


def test_config_round_trips_through_a_dict():
    ppo = PPOConfig(hidden_sizes=(32,), gamma=0.99)
    again = config_from_mapping(PPOConfig, config_to_dict(ppo), where="x")
    assert again == ppo
    with pytest.raises(ValueError, match="total_steps: expected a whole number"):
        config_from_mapping(RunConfig, {"total_steps": 2.5}, where="x")
    with pytest.raises(ValueError, match="lr_decay: expected true or false"):
        config_from_mapping(PPOConfig, {"lr_decay": 1}, where="x")
