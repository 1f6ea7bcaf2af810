"""Config dataclasses: defaults, validation, text and TOML coercion."""

from __future__ import annotations

import dataclasses

import pytest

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
    field_docs,
    parse_field_text,
)


def test_defaults_follow_the_pgmorl_reference_setup():
    ppo = PPOConfig()
    assert ppo.hidden_sizes == (64, 64)
    assert (ppo.learning_rate, ppo.adam_eps, ppo.gamma, ppo.gae_lambda) == (3e-4, 1e-5, 0.995, 0.95)
    assert (ppo.steps_per_task, ppo.update_epochs, ppo.num_minibatches) == (2048, 10, 32)
    assert (ppo.clip_coef, ppo.max_grad_norm, ppo.entropy_coef) == (0.2, 0.5, 0.0)
    assert (ppo.obs_clip, ppo.reward_clip) == (10.0, 10.0)
    assert ppo.num_envs is None  # resolved per environment:
    assert ppo.with_env_copies_for(500).num_envs == 4  # 4 copies of 512 steps
    assert ppo.with_env_copies_for(1000).num_envs == 2  # Humanoid: 2 copies of 1024 steps
    assert ppo.with_env_copies_for(5000).num_envs == 1
    assert ppo.with_env_copies_for(500).rollout_length == 512
    assert PPOConfig(steps_per_task=1024).with_env_copies_for(500).num_envs == 2
    assert PPOConfig(num_envs=8).with_env_copies_for(500).num_envs == 8  # explicit wins


@pytest.mark.parametrize(
    "cls",
    [PPOConfig, RunConfig, PGMetaMORLConfig, RAConfig, MOEADConfig, MetaMORLConfig, PGMORLConfig,
     NSGA2Config],
)  # fmt: skip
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
        (MOEADConfig, {"neighbourhood": 9}, "neighbourhood"),
    ],
)
def test_bad_values_name_the_field(cls, kwargs, message):
    with pytest.raises(ValueError, match=message):
        cls(**kwargs)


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
