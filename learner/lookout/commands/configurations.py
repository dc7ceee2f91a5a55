"""Learned runs grouped into configurations, and the sides of paired comparisons, as ``lookout
report`` shows them and ``lookout eval --paired`` pairs them.

A configuration is the runs that share simulation preset, PPO preset and profile; its label is
the preset, plus the PPO preset and profile where the runs in the report differ in them.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from lookout.commands.eval_file import SAMPLED_ACTIONS
from lookout.commands.metrics import Metric
from lookout.commands.paired import Side
from lookout.commands.run_evals import Eval, Run


def mean_std(values: list[float]) -> dict:
    """``{"mean", "std", "n"}``; std is the population std, as ``lookout eval`` reports it."""
    array = np.asarray(values, dtype=float)
    return {"mean": float(array.mean()), "std": float(array.std()), "n": int(array.size)}


@dataclass
class Configuration:
    """The runs of one configuration, one eval each."""

    label: str
    preset: str
    ppo_preset: str
    profile: str
    net_arch: str
    runs: list[Run]
    #: The simulation overrides its runs trained with (``Run.env_overrides``).
    env_overrides: str = ""

    def over_seeds(self, metric: str) -> dict:
        """Mean and std over the runs of each run's eval mean (figure 5.2)."""
        return mean_std([run.eval.data["summary"][metric]["mean"] for run in self.runs])

    def over_games(self, metric: Metric) -> dict:
        """Mean and std over every evaluation game of every run (figure 5.1)."""
        return games_mean_std([run.eval for run in self.runs], metric)

    def score(self, bars: list[Metric]) -> float:
        """Mean over the ``bars`` metrics of their means over seeds: what "best" means here."""
        return float(np.mean([self.over_seeds(m.key)["mean"] for m in bars])) if bars else 0.0


def games_mean_std(evals: list[Eval], metric: Metric) -> dict:
    """Mean and std over the games of ``evals`` of one metric."""
    return mean_std([game[metric.name] for e in evals for game in e.data["games"]])


def configurations(runs: list[Run]) -> list[Configuration]:
    """Runs grouped by (preset, PPO preset, profile, network, simulation overrides), in order of
    first appearance; labelled by the preset and whichever of the others differ between the
    groups (when the overrides differ, by the config name of the group's first run instead of
    the preset: a grid's cells are ``<config>__seed<n>``)."""
    keys = [(run.preset, run.ppo_preset, run.profile, run.net_arch, run.env_overrides) for run in runs]
    varying = [i for i in (1, 2, 3) if len({key[i] for key in keys}) > 1]
    overrides_vary = len({key[4] for key in keys}) > 1
    groups: dict[tuple, list[Run]] = {}
    for key, run in zip(keys, runs):
        groups.setdefault(key, []).append(run)
    result = []
    for key, members in groups.items():
        members = sorted(members, key=lambda r: (r.seed is None, r.seed, r.name))
        parts = [f"net {key[i]}" if i == 3 else key[i] for i in varying]
        name = members[0].config_name if overrides_vary else key[0]
        label = name + (f" ({', '.join(parts)})" if parts else "")
        result.append(Configuration(label, *key[:4], members, env_overrides=key[4]))
    return result


def actions_name(name: str, actions: str | None) -> str:
    """``<name> (sampled)`` for a policy that played sampled actions (as ``lookout eval`` names
    it), ``name`` itself for the mean or a baseline."""
    return f"{name} (sampled)" if actions == SAMPLED_ACTIONS else name


def actions_labelled(configs: list[Configuration], actions: str | None) -> list[Configuration]:
    """``configs`` labelled by how their models chose their actions (:func:`actions_name`)."""
    if actions != SAMPLED_ACTIONS:
        return configs
    return [replace(c, label=actions_name(c.label, actions)) for c in configs]


def baseline_label(e: Eval, baselines: list[Eval]) -> str:
    """The baseline's name, with its preset when the report holds it on several presets."""
    name = e.policy["name"]
    presets = {b.data["preset"] for b in baselines if b.policy["name"] == name}
    return f"{name} ({e.data['preset']})" if len(presets) > 1 else name


def paired_sides(configs: list[Configuration], baselines: list[Eval]) -> list[Side]:
    """The sides of the paired comparisons: each configuration (its runs' evals, one per
    training seed), then each baseline."""
    sides = [Side(c.label, [run.eval.data for run in c.runs]) for c in configs]
    return sides + [Side(baseline_label(e, baselines), [e.data]) for e in baselines]
