"""The settings of one run: the algorithm's name and its three configs (run, PPO, algorithm).

What a run folder's ``config.json`` records and what :func:`pgmm.trainer.train` takes. Built
from typed configs, from tables of values (:func:`settings_from_tables`: TOML, the command
line, a preset) or from a saved record (:meth:`Settings.from_dict`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from pgmm._options import config_from_mapping
from pgmm.algorithms import config_class
from pgmm.config import AlgorithmConfig, PPOConfig, RunConfig, config_to_dict


@dataclass(frozen=True)
class Settings:
    """Everything that defines a run."""

    algo: str
    """The algorithm's registered name (:func:`pgmm.algorithms.algorithm_names`)."""
    run: RunConfig
    ppo: PPOConfig
    algorithm: AlgorithmConfig
    """The config of ``algo`` (:func:`pgmm.algorithms.config_class`)."""

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready record of the settings (what ``config.json`` holds)."""
        return {
            "algo": self.algo,
            "run": config_to_dict(self.run),
            "ppo": config_to_dict(self.ppo),
            "algorithm": config_to_dict(self.algorithm),
        }

    def resolved(self) -> Settings:
        """These settings with every ``None`` that depends on the environment filled in.

        n (``num_tasks`` and its kin) becomes PGMORL's for the env's number of objectives and
        ``num_envs`` the env copies for its episode length, so a run folder's ``config.json``
        (and ``pgmm train --dry-run``) shows the values the run really uses.
        """
        from pgmm.envs import env_dims  # the physics: only when an env is looked at

        dims = env_dims(self.run.env_id)
        return dataclasses.replace(
            self,
            ppo=self.ppo.with_env_copies_for(dims.max_episode_steps),
            algorithm=self.algorithm.resolved(dims.reward_dim),
        )

    @classmethod
    def from_dict(cls, record: Mapping[str, Any]) -> Settings:
        """The settings a :meth:`to_dict` record (a run's ``config.json``) describes."""
        try:
            algo = record["algo"]
            return cls(
                algo=algo,
                run=config_from_mapping(RunConfig, record["run"], where="config [run]"),
                ppo=config_from_mapping(PPOConfig, record["ppo"], where="config [ppo]"),
                algorithm=config_from_mapping(
                    config_class(algo), record["algorithm"], where="config [algorithm]"
                ),
            )
        except KeyError as exc:
            from pgmm.runs import RunFolderError  # torch: only on this error path

            raise RunFolderError(f"config.json: missing section {exc}") from None


def settings_from_tables(algo: str, tables: Mapping[str, Mapping[str, Any]]) -> Settings:
    """Settings of ``algo`` from config values by section (``run``, ``ppo``, ``algorithm``).

    Values may be typed or text (TOML, the command line); unknown keys are refused.
    """
    return Settings(
        algo=algo,
        run=config_from_mapping(RunConfig, tables.get("run", {}), where="[run]"),
        ppo=config_from_mapping(PPOConfig, tables.get("ppo", {}), where="[ppo]"),
        algorithm=config_from_mapping(
            config_class(algo), tables.get("algorithm", {}), where="[algorithm]"
        ),
    )
