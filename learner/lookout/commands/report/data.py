"""The numbers of ``lookout report``: learning curves from tensorboard, summed coverage counts,
the bars of the figures, the rows of the run and eval tables, where the inputs were made
(:func:`origins`); and :class:`Report`, all of it for one report folder. The configurations and
the sides of the paired comparisons are :mod:`lookout.commands.configurations`'s, the
statistics of the comparisons :mod:`lookout.commands.paired`'s.

The metrics are the evals' own (:mod:`lookout.commands.metrics`): the tables show every compared
metric all inputs name, the bar figures (thesis figures 5.1 and 5.2) the first two headline
metrics (:func:`bar_metrics`), and "best" means the highest mean of those.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lookout.commands import metrics as record_metrics
from lookout.commands.eval_file import MEAN_ACTIONS, SAMPLED_ACTIONS
from lookout.commands.metrics import Metric
from lookout.commands.configurations import Configuration, baseline_label, games_mean_std
from lookout.commands.paired import Comparison
from lookout.commands.report.figures import Bars, CoveragePanel, Curve
from lookout.commands.run_evals import Eval, Inputs, Run

LEARNING_CURVE_TAG = "rollout/ep_rew_mean"


@dataclass
class ActionRuns:
    """The learned runs with their evals of one more action mode than the report's first
    (``lookout report --actions mean,sampled``), and their configurations, labelled by the mode
    (:func:`actions_labelled`): compared with the same baselines."""

    actions: str
    runs: list[Run]
    configs: list[Configuration]


@dataclass
class Report:
    """What ``report.md`` and ``report.json`` are written from: the inputs, their
    configurations and the best one, and what drawing the figures found."""

    out: Path
    inputs: Inputs
    configs: list[Configuration]
    best: Configuration | None
    figures: dict[str, str] = field(default_factory=dict)
    curves: list[Curve] = field(default_factory=list)
    coverage: list[CoveragePanel] = field(default_factory=list)
    episode: dict | None = None
    notes: list[str] = field(default_factory=list)
    paired: list[Comparison] = field(default_factory=list)
    paired_refused: list[str] = field(default_factory=list)
    #: How the runs' models chose their actions in the evals used (``mean`` or ``sampled``).
    actions: str = MEAN_ACTIONS
    #: Where the report itself is made (:func:`lookout.commands.provenance.provenance`).
    provenance: dict | None = None
    #: The runs' evals of the other action modes asked for (``--actions mean,sampled``), whose
    #: configurations are paired with the baselines too; empty for a one-mode report.
    other_actions: list[ActionRuns] = field(default_factory=list)
    #: The compared metrics every input names (:func:`report_metrics`).
    metrics: list[Metric] = field(default_factory=list)

    @property
    def bar_metrics(self) -> list[Metric]:
        return bar_metrics(self.metrics)

    @property
    def actions_phrase(self) -> str:
        return actions_phrase(self.actions)

    @property
    def configs_by_actions(self) -> list[tuple[str, list[Configuration]]]:
        """``(action mode, its configurations)``: the report's first mode, then the others."""
        return [(self.actions, self.configs)] + [(other.actions, other.configs) for other in self.other_actions]


def actions_phrase(actions: str | None) -> str:
    """``sampled actions`` or ``action mean``."""
    return "sampled actions" if actions == SAMPLED_ACTIONS else "action mean"


def report_metrics(evals: list[Eval]) -> list[Metric]:
    """The compared metrics every eval names, in the first one's order."""
    return record_metrics.compared(record_metrics.common([record_metrics.record_metrics(e.data, str(e.path)) for e in evals]))


def bar_metrics(metrics: list[Metric]) -> list[Metric]:
    """The metrics of the bar figures: the first two headline metrics."""
    return record_metrics.headline(metrics)[:2]


def baseline_comparison(best: Configuration | None, baselines: list[Eval], metrics: list[Metric]) -> list[Bars]:
    """Figure 5.1: the best configuration, then each baseline, std over evaluation games."""
    bars = []
    if best is not None:
        bars.append(group_bars(f"learned: {best.label}", [best.over_games(m) for m in metrics]))
    for e in baselines:
        bars.append(group_bars(baseline_label(e, baselines), [games_mean_std([e], m) for m in metrics]))
    return bars


def group_bars(label: str, numbers: list[dict]) -> Bars:
    return Bars(label, [n["mean"] for n in numbers], [n["std"] for n in numbers])


def classwise(configs: list[Configuration], metrics: list[Metric]) -> list[Bars]:
    """Figure 5.2: each configuration, mean and std over training seeds."""
    return [group_bars(c.label, [c.over_seeds(m.key) for m in metrics]) for c in configs]


def read_learning_curve(run_dir: Path) -> tuple[np.ndarray, np.ndarray] | None:
    """``rollout/ep_rew_mean`` over timesteps from the run's tensorboard events, or None."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    logging.getLogger("tensorboard").setLevel(logging.ERROR)
    points: dict[int, float] = {}
    for events in sorted((run_dir / "tb").glob("*/events.out.tfevents.*")):
        accumulator = EventAccumulator(str(events), size_guidance={"scalars": 0})
        accumulator.Reload()
        if LEARNING_CURVE_TAG in accumulator.Tags().get("scalars", []):
            points.update({event.step: event.value for event in accumulator.Scalars(LEARNING_CURVE_TAG)})
    if not points:
        return None
    timesteps = np.array(sorted(points), dtype=float)
    return timesteps, np.array([points[int(t)] for t in timesteps])


def combine_curves(label: str, curves: list[tuple[np.ndarray, np.ndarray]]) -> Curve | None:
    """Seeds interpolated onto their common timesteps: mean, min and max; None without overlap."""
    start = max(timesteps[0] for timesteps, _ in curves)
    end = min(timesteps[-1] for timesteps, _ in curves)
    grid = np.unique(np.concatenate([t[(t >= start) & (t <= end)] for t, _ in curves]))
    if grid.size == 0:
        return None
    values = np.stack([np.interp(grid, timesteps, rewards) for timesteps, rewards in curves])
    return Curve(label, grid, values.mean(axis=0), values.min(axis=0), values.max(axis=0), len(curves))


def summed_coverage(label: str, evals: list[Eval], notes: list[str]) -> CoveragePanel | None:
    """The evals' coverage counts summed; an eval on another grid is left out with a note."""
    total, cells_per_m = None, None
    for e in evals:
        coverage = e.data["coverage"]
        if coverage is None:
            continue
        counts = np.asarray(coverage["counts"], dtype=float)
        if counts.shape != (coverage["rows"], coverage["cols"]):
            notes.append(f"coverage of {e.path} left out: counts are {counts.shape}, rows x cols say {coverage['rows']} x {coverage['cols']}")
        elif total is None:
            total, cells_per_m = counts, float(coverage["cells_per_m"])
        elif counts.shape != total.shape or float(coverage["cells_per_m"]) != cells_per_m:
            notes.append(f"coverage of {e.path} left out of {label}: its grid differs from the other evals'")
        else:
            total = total + counts
    return None if total is None else CoveragePanel(label, total, cells_per_m)


def run_row(run: Run) -> dict:
    """The run table's numbers of one run (from ``run.json``)."""
    record = run.record
    timing = record.get("timing") or {}
    return {
        "run": run.name,
        "preset": run.preset,
        "ppo_preset": run.ppo_preset,
        "seed": run.seed,
        "status": record.get("status"),
        "steps": record.get("num_timesteps", record.get("args", {}).get("steps")),
        "wall_s": record.get("wall_s"),
        "rollout_s": timing.get("rollout_s"),
        "update_s": timing.get("update_s"),
        "rollout_fraction": timing.get("rollout_fraction"),
        "env_steps_per_s": record.get("env_steps_per_s"),
        "weights_sha256": record.get("weights_sha256"),
    }


def eval_row(label: str, e: Eval, metrics: list[Metric]) -> dict:
    """The eval table's numbers of one eval file."""
    summary = e.data["summary"]
    return {
        "policy": label,
        "kind": e.policy.get("kind"),
        "preset": e.data["preset"],
        "profile": e.data.get("profile"),
        "eval_seed": e.data.get("seed"),
        "episodes": e.data.get("episodes", len(e.data["games"])),
        "file": str(e.path),
        **{m.key: {"mean": summary[m.key]["mean"], "std": summary[m.key]["std"]} for m in metrics},
    }


@dataclass
class Origin:
    """Inputs made by one command at one commit with one set-up of torch (a line of the
    report's provenance block): the facts of their records' ``provenance``
    (:mod:`lookout.commands.provenance`), None for records that predate it."""

    provenance: dict | None
    #: What was made so: ``run <name>``, ``eval of <name>``, ``baseline <name>``.
    made: list[str]

    def fact(self, section: str, key: str):
        """``provenance[section][key]``, None when missing."""
        return ((self.provenance or {}).get(section) or {}).get(key)


def origin_key(provenance: dict | None) -> tuple:
    """What inputs must share to be listed as made alike (the command, code, CPU and torch set-up)."""
    if not provenance:
        return ()
    origin = Origin(provenance, [])
    return (
        provenance.get("command"), origin.fact("code", "commit"), origin.fact("code", "diff_sha256"), origin.fact("machine", "cpu_model"),
        origin.fact("versions", "torch"), origin.fact("machine", "torch_capability"),
        (origin.fact("machine", "env") or {}).get("ATEN_CPU_CAPABILITY"), origin.fact("machine", "torch_threads"),
    )


def origins(inputs: Inputs) -> list[Origin]:
    """The inputs (each run, its eval, each baseline eval) grouped by :func:`origin_key`, in
    order of first appearance."""
    made = [(f"run {run.name}", run.record.get("provenance")) for run in inputs.runs]
    made += [(f"eval of {run.name}", run.eval.data.get("provenance")) for run in inputs.runs]
    made += [(f"baseline {baseline_label(e, inputs.baselines)}", e.data.get("provenance")) for e in inputs.baselines]
    groups: dict[tuple, Origin] = {}
    for label, provenance in made:
        groups.setdefault(origin_key(provenance), Origin(provenance, [])).made.append(label)
    return list(groups.values())
