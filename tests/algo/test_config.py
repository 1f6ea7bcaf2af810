"""Config dataclasses: defaults, validation, text and TOML coercion, the options they make."""

from __future__ import annotations

import argparse
import dataclasses
import typing

import numpy as np
import pytest

import mo_metrics
from pgmm._options import add_config_options, coerce, config_from_mapping
from pgmm.config import (
    MetaMORLConfig,
    MOEADConfig,
    NSGA2Config,
    PGMetaMORLConfig,
    PGMORLConfig,
    PPOConfig,
    RAConfig,
    RunConfig,
    config_to_dict,
    default_num_tasks,
    field_choices,
    field_docs,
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
        (PGMetaMORLConfig, {"task_selection": "greedy"}, "task_selection"),
        (RAConfig, {"num_tasks": 2.5}, "num_tasks"),
    ],
)
def test_bad_values_name_the_field(cls, kwargs, message):
    with pytest.raises(ValueError, match=message):
        cls(**kwargs)


def test_a_resolved_n_is_validated_too():
    with pytest.raises(ValueError, match="neighbourhood: expected at most num_tasks=6"):
        MOEADConfig(neighbourhood=9).resolved(2)


def test_coerce_parses_command_line_text():
    assert coerce(RunConfig, "total_steps", "5e6") == 5_000_000
    assert coerce(RunConfig, "seed", "12345678901234567890") == 12345678901234567890  # exact
    assert coerce(PPOConfig, "hidden_sizes", "32, 16") == (32, 16)
    assert coerce(RunConfig, "ref_point", "none") is None
    assert coerce(RunConfig, "ref_point", "0,-1.5") == (0.0, -1.5)
    assert coerce(PPOConfig, "lr_decay", "false") is False
    assert coerce(PPOConfig, "num_envs", "none") is None
    with pytest.raises(ValueError, match=r"^total_steps: expected a whole number, got '1.5'"):
        coerce(RunConfig, "total_steps", "1.5")
    with pytest.raises(ValueError, match=r"^gamma: expected a number, got 'high'"):
        coerce(PPOConfig, "gamma", "high")


def test_coerce_checks_typed_values_as_toml_gives_them():
    assert coerce(RunConfig, "total_steps", 5e6) == 5_000_000  # TOML's 5e6 is a float
    assert coerce(PPOConfig, "hidden_sizes", [32, 16]) == (32, 16)
    assert coerce(PPOConfig, "gamma", 1) == 1.0
    assert coerce(PPOConfig, "lr_decay", False) is False
    with pytest.raises(ValueError, match=r"^total_steps: expected a whole number, got True"):
        coerce(RunConfig, "total_steps", True)
    with pytest.raises(ValueError, match=r"^hidden_sizes: expected a list, got 64"):
        coerce(PPOConfig, "hidden_sizes", 64)
    with pytest.raises(ValueError, match=r"^env_id: expected text, got 3"):
        coerce(RunConfig, "env_id", 3)
    with pytest.raises(ValueError, match=r"^total_steps: expected a value, got nothing"):
        coerce(RunConfig, "total_steps", None)


@pytest.mark.parametrize(
    ("cls", "kwargs"),
    [
        (RunConfig, {"total_steps": 0}),
        (RunConfig, {"total_steps": 2.0}),  # whole, but not an integer: the same check
        (RunConfig, {"eval_episodes": True}),
        (PPOConfig, {"steps_per_task": 1.5}),
        (PPOConfig, {"torch_threads": 0}),
        (PGMetaMORLConfig, {"candidates": 2.5}),
        (MOEADConfig, {"share_interval": 0}),
        (MetaMORLConfig, {"meta_updates": 0.5}),
    ],
)
def test_every_count_is_a_positive_integer(cls, kwargs):
    ((name, value),) = kwargs.items()
    with pytest.raises(ValueError, match=rf"^{name}: expected a positive integer, got {value!r}$"):
        cls(**kwargs)


def test_optional_counts_say_none_is_allowed():
    with pytest.raises(ValueError, match=r"^threads: expected a positive integer or None, got 0$"):
        RunConfig(threads=0)
    with pytest.raises(ValueError, match=r"^num_buffers: expected an integer >= 2 or None, got 1$"):
        PGMORLConfig(num_buffers=1)
    with pytest.raises(ValueError, match=r"^seed: expected a non-negative integer, got -1$"):
        RunConfig(seed=-1)


CHOICES = {
    RunConfig: {"objective_estimate": ("evaluate", "rollout")},
    PGMetaMORLConfig: {
        "augment_estimate": ("surrogate", "evaluate"),
        "prediction_data": ("all", "adaptation"),
        "task_selection": ("prediction", "random"),
    },
    PGMORLConfig: {"metric_units": ("raw", "normalised")},
    MOEADConfig: {"scalarisation": ("weighted-sum", "tchebycheff")},
}


@pytest.mark.parametrize("cls", [PPOConfig, RAConfig, MetaMORLConfig, NSGA2Config, *CHOICES])
def test_choice_fields_are_literals_checked_and_offered_as_choices(cls):
    assert field_choices(cls) == CHOICES.get(cls, {})
    parser = argparse.ArgumentParser()
    add_config_options(parser, cls, "x")
    for name, choices in CHOICES.get(cls, {}).items():
        assert typing.get_args(typing.get_type_hints(cls)[name]) == choices
        option = "--" + name.replace("_", "-")
        assert f"{option} {{{','.join(choices)}}}" in parser.format_help()
        assert getattr(parser.parse_args([option, choices[1]]), f"x.{name}") == choices[1]
        with pytest.raises(SystemExit):
            parser.parse_args([option, "other"])
        with pytest.raises(ValueError, match=rf"^{name}: expected '.*' or '.*', got 'other'$"):
            cls(**{name: "other"})


def test_config_from_mapping_rejects_unknown_keys_with_a_suggestion():
    with pytest.raises(ValueError, match=r"\[ppo\]: unknown setting 'gama'; did you mean 'gamma'"):
        config_from_mapping(PPOConfig, {"gama": 0.9}, where="[ppo]")


def test_config_round_trips_through_a_dict():
    ppo = PPOConfig(hidden_sizes=(32,), gamma=0.99)
    again = config_from_mapping(PPOConfig, config_to_dict(ppo), where="x")
    assert again == ppo
    with pytest.raises(ValueError, match=r"^total_steps: expected a whole number"):
        config_from_mapping(RunConfig, {"total_steps": 2.5}, where="x")
    with pytest.raises(ValueError, match=r"^lr_decay: expected true or false"):
        config_from_mapping(PPOConfig, {"lr_decay": 1}, where="x")
    with pytest.raises(ValueError, match=r"^total_steps: expected a whole number, got '1.5'"):
        config_from_mapping(RunConfig, {"total_steps": "1.5"}, where="x")  # text in TOML
