"""``lookout report <inputs...> --out DIR``: a self-contained report folder of runs and evals.

Inputs are run folders, eval JSON files, or folders holding either (see
:mod:`lookout.commands.run_evals`). The folder gets ``report.md`` (relative links only), the
aggregated numbers in ``report.json``, and the figures:

- ``baseline_comparison.png``: the best configuration against the baselines (thesis figure 5.1);
- ``classwise_confidence.png``: the first two headline metrics per configuration, error bars
  over training seeds (figure 5.2);
- ``learning_curves.png``: ``rollout/ep_rew_mean`` per configuration, min-max band over seeds;
- ``coverage.png``: steps each field cell was in view, per configuration and baseline (figure 5.5);
- ``episode_strip.png`` and ``episode.gif``: one episode of a policy, top-down (figure 5.4);
  needs a worker (one is started in a fresh namespace); ``--no-episode`` leaves it out.

``report.md`` and ``report.json`` name where the report and each input were made (commit,
command, machine and torch's kernels: :mod:`lookout.commands.provenance`) and the weights of
each run. They also hold the paired comparisons "A vs B" of every two
policies (configurations, their runs as seeds, then baselines) evaluated on the same games
(:mod:`lookout.commands.paired`); pairs on different games are listed as not paired, with why.

One action mode of the models' evals is used (their mean unless ``--sampled``), or, with
``--actions mean,sampled``, both: each run's eval of each mode, the sampled ones named
``<label> (sampled)``; the paired comparisons then have a group of "configuration vs baseline"
tables per mode. The figures and the episode use the first mode given.
"""

from __future__ import annotations

import json
import sys
import time
import zipfile
from dataclasses import asdict, dataclass
from pathlib import Path

from lookout.commands.eval_file import MEAN_ACTIONS, SAMPLED_ACTIONS
from lookout.commands.options import Command, LearnerOptions, action_modes, option
from lookout.commands.paired import BOOTSTRAP_SEED, RESAMPLES
from lookout.commands.report.data import Report
from lookout.wire import keyexpr


FIGURE_FILES = {
    "baseline_comparison": "baseline_comparison.png",
    "classwise_confidence": "classwise_confidence.png",
    "learning_curves": "learning_curves.png",
    "coverage": "coverage.png",
    "episode_strip": "episode_strip.png",
    "episode_gif": "episode.gif",
}
REPORT_FORMAT = "lookout.report/1"


def progress(message: str) -> None:
    print(f">> [report] {message}", file=sys.stderr, flush=True)


@dataclass(kw_only=True)
class ReportArgs(LearnerOptions):
    """Arguments of ``lookout report``."""

    inputs: list[Path] = option(positional=True, nargs="+")
    """Run folders, eval JSON files, or folders holding either."""
    out: Path = option(Path("report"))
    """Report folder (created)."""
    seed: int | None = option(None)
    """Use the evals of this eval seed (default: each run's newest); also the episode's env seed (default: its
    run's eval seed)."""
    profile: str | None = option(None)
    """Use the evals of this profile (as the evals record it)."""
    sampled: bool = option(False)
    """Use the evals in which the models played actions sampled from their policy (`lookout eval --sampled`)
    instead of their mean; the episode samples too (the same as --actions sampled)."""
    actions: list[str] | None = option(None, type=action_modes, metavar="MODES")
    """The action modes whose evals to use, comma-separated: mean, sampled, or mean,sampled for both in one
    report (evaluations and paired comparisons for each mode, the sampled side as '<label> (sampled)'; the
    figures and the episode use the first; default: mean, sampled with --sampled)."""
    episode: bool = option(True)
    """Leave out the episode frames and GIF (needs no worker); else the episode runs on a local worker started
    in a fresh namespace, unless --namespace/--connect/--config name workers."""
    episode_run: Path | None = option(None)
    """Run whose policy plays the episode (default: the best configuration's first run)."""
    episode_s: float = option(21.0)
    """Game time of the episode, s."""
    strip_frames: int = option(6)
    """Frames in the episode strip."""
    gif_every: int = option(2)
    """Env steps between GIF frames."""
    resamples: int = option(RESAMPLES)
    """Bootstrap resamples of the paired comparisons."""
    bootstrap_seed: int = option(BOOTSTRAP_SEED)
    """Seed of the paired comparisons' bootstrap."""
    namespace: str | None = option(None)
    """Zenoh key namespace lookout/<ns>/ of the episode's worker (default, ``None``: a local worker
    in a fresh one, unless --connect or --config name workers; then the default namespace)."""


def run(args: ReportArgs) -> int:
    from lookout.commands.provenance import provenance
    from lookout.commands.metrics import MetricsMissing
    from lookout.commands.configurations import actions_labelled, configurations
    from lookout.commands.report.data import bar_metrics, report_metrics
    from lookout.commands.extras import ExtraMissing
    from lookout.commands.run_evals import collect
    from lookout.commands.report.markdown import markdown

    if args.sampled and args.actions is not None:
        progress("error: --sampled is --actions sampled: give one of the two")
        return 1
    progress(f"reading {len(args.inputs)} input(s)")
    inputs = collect(args.inputs, wanted_evals(args))
    other_actions = other_action_runs(args, inputs)
    for skipped in inputs.skipped:
        progress(f"skipped {skipped.input}: {skipped.reason}")
    if not inputs.runs and not inputs.baselines and not any(other.runs for other in other_actions):
        progress("error: no run with an eval and no baseline eval among the inputs; nothing to report")
        return 1
    configs = configurations(inputs.runs)
    if other_actions:
        configs = actions_labelled(configs, wanted_evals(args).actions)
    evals = [run.eval for run in inputs.runs] + [run.eval for other in other_actions for run in other.runs] + inputs.baselines
    try:
        metrics = report_metrics(evals)
    except MetricsMissing as err:
        progress(f"error: {err}")
        return 1
    best = max(configs, key=lambda c: c.score(bar_metrics(metrics))) if configs else None
    progress(f"{len(inputs.runs)} run(s) in {len(configs)} configuration(s), {len(inputs.baselines)} baseline eval(s)")
    if args.resamples < 1:
        progress(f"error: --resamples must be at least 1, got {args.resamples}")
        return 1
    args.out.mkdir(parents=True, exist_ok=True)
    report = Report(
        args.out, inputs, configs, best, actions=wanted_evals(args).actions, provenance=provenance(), other_actions=other_actions, metrics=metrics
    )
    pair_policies(report, args)
    try:
        draw_bar_charts(report)
        draw_learning_curves(report)
        draw_coverage(report)
        if args.episode:
            draw_episode(report, args)
    except ExtraMissing as err:
        progress(f"error: {err}")
        return 1
    remove_stale_figures(report)
    for note in report.notes:
        progress(f"note: {note}")
    (args.out / "report.json").write_text(json.dumps(report_json(report, args), indent=2, default=str))
    (args.out / "report.md").write_text(markdown(report))
    progress(f"wrote {args.out / 'report.md'}")
    print(args.out / "report.md")
    return 0


def report_actions(args: ReportArgs) -> list[str]:
    """The action modes of the evals used: ``--actions``, else sampled with ``--sampled``, else the mean."""
    if args.actions is not None:
        return list(args.actions)
    return [SAMPLED_ACTIONS if args.sampled else MEAN_ACTIONS]


def wanted_evals(args: ReportArgs, actions: str | None = None):
    """Which eval of each run the report uses (:class:`~lookout.commands.run_evals.Wanted`),
    in the first action mode or in ``actions``."""
    from lookout.commands.run_evals import Wanted

    modes = report_actions(args)
    actions = actions or modes[0]
    return Wanted(args.seed, args.profile, actions, also=tuple(mode for mode in modes if mode != actions))


def other_action_runs(args: ReportArgs, inputs) -> list:
    """The runs with their evals of each action mode after the first
    (:class:`~lookout.commands.report.data.ActionRuns`); what they skip joins ``inputs.skipped``
    (once: the baselines' reasons are the same in every mode)."""
    from lookout.commands.configurations import actions_labelled, configurations
    from lookout.commands.report.data import ActionRuns
    from lookout.commands.run_evals import collect

    found = []
    for actions in report_actions(args)[1:]:
        other = collect(args.inputs, wanted_evals(args, actions))
        inputs.skipped += [skipped for skipped in other.skipped if skipped not in inputs.skipped]
        found.append(ActionRuns(actions, other.runs, actions_labelled(configurations(other.runs), actions)))
    return found


def pair_policies(report: Report, args: ReportArgs) -> None:
    """The paired comparisons of every two policies on the same games."""
    from lookout.commands.paired import compare_all
    from lookout.commands.configurations import paired_sides

    sides = paired_sides([c for _, configs in report.configs_by_actions for c in configs], report.inputs.baselines)
    progress(f"pairing {len(sides)} policies ({args.resamples:,} bootstrap resamples, seed {args.bootstrap_seed})")
    report.paired, report.paired_refused = compare_all(sides, args.resamples, args.bootstrap_seed)


def remove_stale_figures(report: Report) -> None:
    """Deletes figures an earlier report left in the folder that this one did not draw."""
    for name, filename in FIGURE_FILES.items():
        if name not in report.figures:
            (report.out / filename).unlink(missing_ok=True)


def figure(report: Report, name: str) -> Path:
    progress(f"drawing {FIGURE_FILES[name]}")
    report.figures[name] = FIGURE_FILES[name]
    return report.out / FIGURE_FILES[name]


def draw_bar_charts(report: Report) -> None:
    """Figures 5.1 and 5.2."""
    from lookout.commands.report import figures
    from lookout.commands.report.data import baseline_comparison, classwise

    metrics = report.bar_metrics
    if not metrics:
        report.notes.append("no bar figures: the inputs name no headline metric")
        return
    labels = [m.label for m in metrics]
    bars = baseline_comparison(report.best, report.inputs.baselines, metrics)
    figures.class_bar_chart(bars, labels, figure(report, "baseline_comparison"), "Best learned configuration vs baselines", "std over evaluation games")
    if report.configs:
        path = figure(report, "classwise_confidence")
        figures.class_bar_chart(classwise(report.configs, metrics), labels, path, "Class-wise metrics per configuration", "std over training seeds")
    else:
        report.notes.append("no class-wise figure: no learned run with an eval among the inputs")


def draw_learning_curves(report: Report) -> None:
    from lookout.commands.report import figures
    from lookout.commands.report.data import combine_curves, read_learning_curve

    for config in report.configs:
        seeds = []
        for run in config.runs:
            curve = read_learning_curve(run.path) if run.record else None
            if curve is None:
                report.notes.append(f"no learning curve of {run.name}: no rollout/ep_rew_mean in {run.path / 'tb'}")
            else:
                seeds.append(curve)
        combined = combine_curves(config.label, seeds) if seeds else None
        if seeds and combined is None:
            report.notes.append(f"no learning curve of {config.label}: its seeds' timesteps do not overlap")
        if combined is not None:
            report.curves.append(combined)
    if report.curves:
        figures.learning_curves(report.curves, figure(report, "learning_curves"))


def draw_coverage(report: Report) -> None:
    """Figure 5.5: configurations (seeds summed), then baselines."""
    from lookout.commands.report import figures
    from lookout.commands.configurations import baseline_label
    from lookout.commands.report.data import summed_coverage

    groups = [(c.label, [run.eval for run in c.runs]) for c in report.configs]
    groups += [(baseline_label(e, report.inputs.baselines), [e]) for e in report.inputs.baselines]
    panels = [summed_coverage(label, evals, report.notes) for label, evals in groups]
    report.coverage = [panel for panel in panels if panel is not None]
    if report.coverage:
        figures.coverage_heatmaps(report.coverage, figure(report, "coverage"))


def draw_episode(report: Report, args: ReportArgs) -> None:
    """Figure 5.4 and the GIF; a failure leaves them out with a note, never the report."""
    from lookout.client.local_workers import WorkerBinaryNotFound
    from lookout.commands.report import figures
    from lookout.commands.report.episode_frames import EpisodeSettings, evenly_spaced, record_episode
    from lookout.commands.run_evals import read_run_record
    from lookout.wire.errors import LookoutError

    candidates = [args.episode_run] if args.episode_run else [run.path for run in (report.best.runs if report.best else []) if run.record]
    run_dir = next((path for path in candidates if (path / "model.zip").is_file()), None)
    if run_dir is None:
        report.notes.append("no episode: " + (f"{args.episode_run} has no model.zip" if args.episode_run else "no run of the best configuration has a model.zip"))
        return
    settings = EpisodeSettings(
        seed=episode_seed(report, run_dir, args.seed),
        duration_s=args.episode_s,
        frame_every_steps=max(1, args.gif_every),
        namespace=args.namespace or (keyexpr.DEFAULT_NAMESPACE if args.connect or args.zenoh_config else None),
        connect=args.connect,
        zenoh_config=args.zenoh_config,
        learner_id=args.learner_id,
        action_seed=episode_action_seed(report, run_dir),
    )
    try:
        record = read_run_record(run_dir)
        progress(f"playing {run_dir.name} for {settings.duration_s:.1f} s of game time (env seed {settings.seed})")
        episode = record_episode(run_dir, record["args"], settings)
    except (LookoutError, WorkerBinaryNotFound, OSError, ValueError, zipfile.BadZipFile) as err:
        report.notes.append(f"no episode of {run_dir}: {err}")
        progress(f"episode left out: {err}")
        return
    picked = evenly_spaced(args.strip_frames, len(episode.frames))
    title = f"{run_dir.name}: {record['args']['env']}, env seed {settings.seed}, {report.actions_phrase}"
    figures.episode_strip([episode.frames[i] for i in picked], [episode.times_s[i] for i in picked], figure(report, "episode_strip"), title)
    figures.episode_gif(episode.frames, settings.frame_every_steps * episode.dt_s, figure(report, "episode_gif"))
    report.episode = {
        "run": run_dir.name,
        "preset": record["args"]["env"],
        "env_seed": settings.seed,
        "dt_s": episode.dt_s,
        "steps": episode.steps,
        "duration_s": episode.steps * episode.dt_s,
        "gif_frames": len(episode.frames),
        "gif_every_steps": settings.frame_every_steps,
        "strip_times_s": [episode.times_s[i] for i in picked],
        "actions": report.actions,
        "action_seed": settings.action_seed,
    }


def episode_seed(report: Report, run_dir: Path, requested: int | None) -> int:
    """``requested``, else the seed of the run's eval (a held-out game), else 0."""
    if requested is not None:
        return requested
    evals = run_evals(report, run_dir)
    return evals[0].data.get("seed", 0) if evals else 0


def episode_action_seed(report: Report, run_dir: Path) -> int | None:
    """None when the report uses the models' mean, else the action seed of the run's own eval
    (0 when the run is not among the report's runs)."""
    if report.actions != SAMPLED_ACTIONS:
        return None
    evals = run_evals(report, run_dir)
    return (evals[0].policy.get("action_seed") or 0) if evals else 0


def run_evals(report: Report, run_dir: Path) -> list:
    return [run.eval for run in report.inputs.runs if run.path.resolve() == run_dir.resolve()]


def report_json(report: Report, args: ReportArgs) -> dict:
    """The aggregated numbers of every section."""
    from lookout.commands.configurations import actions_name, baseline_label
    from lookout.commands.report.data import baseline_comparison, eval_row, origins, run_row

    metrics = report.metrics

    return {
        "format": REPORT_FORMAT,
        "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "inputs": [str(path) for path in args.inputs],
        "eval_filter": {"seed": args.seed, "profile": args.profile, "actions": wanted_evals(args).actions, "other_actions": report_actions(args)[1:]},
        "metrics": [m.as_record() for m in metrics],
        "best_configuration": report.best.label if report.best else None,
        "configurations": [
            {
                "label": c.label,
                "preset": c.preset,
                "ppo_preset": c.ppo_preset,
                "profile": c.profile,
                "net_arch": c.net_arch,
                "runs": [run.name for run in c.runs],
                "seeds": [run.seed for run in c.runs],
                "over_seeds": {m.key: c.over_seeds(m.key) for m in metrics},
                "over_games": {m.key: c.over_games(m) for m in report.bar_metrics},
            }
            for c in report.configs
        ],
        "baseline_comparison": [asdict(bars) for bars in baseline_comparison(report.best, report.inputs.baselines, report.bar_metrics)],
        "runs": [run_row(run) | {"eval": eval_row(run.name, run.eval, metrics)} for run in report.inputs.runs],
        "baselines": [eval_row(baseline_label(e, report.inputs.baselines), e, metrics) for e in report.inputs.baselines],
        "learning_curves": [
            {"label": c.label, "seeds": c.seeds, "last_timesteps": float(c.timesteps[-1]), "last_mean": float(c.mean[-1]), "last_min": float(c.low[-1]), "last_max": float(c.high[-1])}
            for c in report.curves
        ],
        "coverage": [
            {"label": p.label, "cells_per_m": p.cells_per_m, "steps_observed_total": float(p.counts.sum()), "cells_seen_fraction": float((p.counts > 0).mean())}
            for p in report.coverage
        ],
        "other_actions": [
            {
                "actions": other.actions,
                "configurations": [c.label for c in other.configs],
                "runs": [eval_row(actions_name(run.name, other.actions), run.eval, metrics) for run in other.runs],
            }
            for other in report.other_actions
        ],
        "paired": [asdict(c) for c in report.paired],
        "paired_refused": report.paired_refused,
        "episode": report.episode,
        "figures": report.figures,
        "notes": report.notes,
        "skipped": [asdict(s) for s in report.inputs.skipped],
        "provenance": report.provenance,
        "input_provenance": [asdict(origin) for origin in origins(report.inputs)],
    }


COMMAND = Command("report", "write a report folder (markdown, PNGs, GIF) of runs and evals", ReportArgs, run)
