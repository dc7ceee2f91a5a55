"""``report.md`` of ``lookout report``: one section per figure, then the run and eval tables,
the paired comparisons, the provenance block, notes and skipped inputs. Figures are linked by relative paths, so the folder can be moved."""

from __future__ import annotations

import time

from lookout.commands.eval_file import SAMPLED_ACTIONS
from lookout.commands.paired import Comparison, markdown_comparisons, signed
from lookout.commands.configurations import actions_name, baseline_label
from lookout.commands.report.data import Origin, Report, actions_phrase, eval_row, origins, run_row


def markdown(report: Report) -> str:
    sections = [
        header(report),
        figure_section(report, "baseline_comparison", "Baseline comparison (thesis figure 5.1)", baseline_caption(report)),
        figure_section(
            report,
            "classwise_confidence",
            "Class-wise metrics per configuration (thesis figure 5.2)",
            f"Bars: mean over training seeds of each run's mean {bars_words(report)}; error bars: std over the seeds "
            "(0 with one seed).",
        ),
        figure_section(
            report,
            "learning_curves",
            "Learning curves",
            "`rollout/ep_rew_mean` (mean episode return of the last 100 training episodes) over env steps; "
            "line: mean over seeds, band: min to max over seeds.",
        ),
        figure_section(
            report,
            "coverage",
            "Field coverage (thesis figure 5.5)",
            "Steps in which each field cell was inside the camera's field of view, summed over evaluation "
            "games and seeds; field frame with the origin at a corner, x right, y up.",
        ),
        episode_section(report),
        runs_section(report),
        evals_section(report),
        paired_section(report),
        provenance_section(report),
        list_section("Notes", report.notes),
        list_section("Skipped inputs", [f"`{s.input}`: {s.reason}" for s in report.inputs.skipped]),
    ]
    return "\n\n".join(section for section in sections if section) + "\n"


def header(report: Report) -> str:
    lines = [
        "# lookout report",
        "",
        f"{len(report.inputs.runs)} run(s) in {len(report.configs)} configuration(s) and "
        f"{len(report.inputs.baselines)} baseline evaluation(s); written {time.strftime('%Y-%m-%d %H:%M', time.gmtime())} UTC "
        "by `lookout report` (numbers in `report.json`).",
        "",
        actions_sentence(report),
    ]
    if report.best is not None and report.bar_metrics:
        means = ", ".join(f"{m.label} {report.best.over_seeds(m.key)['mean']:.3f}" for m in report.bar_metrics)
        lines += ["", f"Best configuration (highest mean of {' and '.join(m.label for m in report.bar_metrics)}): **{report.best.label}** ({means})."]
    return "\n".join(lines)


def bars_words(report: Report) -> str:
    """``upright (orange) and offset (blue)``: the bar figures' metrics and colours."""
    from lookout.commands.report.figures import BAR_COLOURS

    return " and ".join(f"{m.label} ({colour.removeprefix('tab:')})" for m, colour in zip(report.bar_metrics, BAR_COLOURS, strict=False))


def actions_sentence(report: Report) -> str:
    """How the learned policies chose their actions in the evals used."""
    words = {SAMPLED_ACTIONS: "actions sampled from their policy (`lookout eval --sampled`)"}
    if not report.other_actions:
        return f"The learned policies play {words.get(report.actions, 'their action mean (deterministic)')} in the evaluations used."
    return (
        "The learned policies are evaluated both by their action mean (deterministic) and by actions sampled from their "
        "policy (`lookout eval --sampled`): the evaluations and the paired comparisons show both, the sampled ones as "
        f"`<name> (sampled)`; the figures and the episode use the {report.actions_phrase}."
    )


def baseline_caption(report: Report) -> str:
    learned = f"the best learned configuration ({report.best.label}, all its seeds' games pooled) and " if report.best else ""
    return (
        f"Mean {bars_words(report)} for {learned}each baseline; "
        "error bars: std over evaluation games of each game's value."
    )


def figure_section(report: Report, name: str, title: str, caption: str) -> str:
    if name not in report.figures:
        return f"## {title}\n\nNot drawn: no data for it among the inputs (see Notes)."
    return f"## {title}\n\n![{title}]({report.figures[name]})\n\n{caption}"


def episode_section(report: Report) -> str:
    title = "An episode, top-down (thesis figure 5.4)"
    episode = report.episode
    if episode is None:
        return f"## {title}\n\nNot recorded (`--no-episode`, or see Notes)."
    return (
        f"## {title}\n\n![Episode frames]({report.figures['episode_strip']})\n\n"
        f"![Animated episode]({report.figures['episode_gif']})\n\n"
        f"Run `{episode['run']}` ({episode['preset']}), {report.actions_phrase}, env seed {episode['env_seed']}: "
        f"{episode['duration_s']:.1f} s of game time ({episode['steps']} steps of {episode['dt_s']} s) from a reset. "
        f"The strip shows {len(episode['strip_times_s'])} evenly spaced frames; the GIF plays in game time, "
        f"one frame every {episode['gif_every_steps']} step(s)."
    )


def runs_section(report: Report) -> str:
    if not report.inputs.runs:
        return ""
    header_cells = ["run", "preset", "PPO preset", "seed", "steps", "wall time (s)", "rollout / update (s)", "rollout share", "env-steps/s"]
    rows = []
    for run in report.inputs.runs:
        r = run_row(run)
        split = f"{number(r['rollout_s'], 0)} / {number(r['update_s'], 0)}"
        share = "-" if r["rollout_fraction"] is None else f"{100 * r['rollout_fraction']:.0f} %"
        name = r["run"] if r["status"] in ("done", None) else f"{r['run']} ({r['status']})"
        rows.append([name, r["preset"], r["ppo_preset"], plain(r["seed"]), number(r["steps"]), number(r["wall_s"], 0), split, share, number(r["env_steps_per_s"], 0)])
    return "## Runs\n\n" + table(header_cells, rows)


def evals_section(report: Report) -> str:
    first = report.actions if report.other_actions else None
    shown = [m for m in report.metrics if m.name != "episode_return"]
    rows = [eval_row(actions_name(run.name, first), run.eval, shown) for run in report.inputs.runs]
    rows += [eval_row(actions_name(run.name, other.actions), run.eval, shown) for other in report.other_actions for run in other.runs]
    rows += [eval_row(baseline_label(e, report.inputs.baselines), e, shown) for e in report.inputs.baselines]
    header_cells = ["policy", "preset", "eval seed", "episodes", *(m.label for m in shown)]
    cells = [
        [r["policy"], r["preset"], plain(r["eval_seed"]), number(r["episodes"])]
        + [f"{r[m.key]['mean']:.3f} ± {r[m.key]['std']:.3f}" for m in shown]
        for r in rows
    ]
    return "## Evaluations\n\nMean ± std as `lookout eval` reports them.\n\n" + table(header_cells, cells)


def paired_section(report: Report) -> str:
    """Every "A vs B" table, then the pairs refused because their games differ."""
    if not report.paired and not report.paired_refused:
        return ""
    intro = (
        "## Paired comparisons (A vs B)\n\n"
        "Each table pairs two policies game by game on the same held-out games: the difference A - B of each "
        "game's metric, its mean over games and a 95 % percentile bootstrap interval (games resampled, shared by "
        "both sides; a configuration's training seeds resampled too). An interval containing 0 is "
        '"no difference shown"; otherwise the side named is higher.'
    )
    if not report.other_actions:
        return intro + "\n\n" + markdown_comparisons(report.paired, report.paired_refused)
    return "\n\n".join([intro, *paired_groups(report)])


def paired_groups(report: Report) -> list[str]:
    """With several action modes: for each mode its configurations vs each baseline (a summary
    table, then each comparison), then the other pairs (a configuration's two modes, baselines
    against each other) and the refused ones."""
    baselines = {baseline_label(e, report.inputs.baselines) for e in report.inputs.baselines}
    placed: set[int] = set()
    parts = []
    for actions, configs in report.configs_by_actions:
        labels = {c.label for c in configs}
        group = [c for c in report.paired if c.a in labels and c.b in baselines]
        placed.update(id(c) for c in group)
        title = f"### {actions_phrase(actions).capitalize()}: each configuration vs each baseline"
        body = summary_table(group, report) + "\n\n" + markdown_comparisons(group, [], "####") if group else (
            "Nothing to compare: no configuration with evals of this mode, or no baseline (see Skipped inputs)."
        )
        parts.append(f"{title}\n\n{body}")
    rest = [c for c in report.paired if id(c) not in placed]
    if rest or report.paired_refused:
        parts.append("### Other pairs\n\n" + markdown_comparisons(rest, report.paired_refused, "####"))
    return parts


def summary_table(comparisons: list[Comparison], report: Report) -> str:
    """One row per comparison: A - B and its interval for each headline metric, and on how many
    of them A is shown higher (its interval above 0)."""
    headline = [m for m in report.metrics if m.headline]
    header_cells = ["A vs B", *(f"{m.label}: A - B [interval]" for m in headline), "A higher on"]
    rows = []
    for c in comparisons:
        found = {r.metric: r for r in c.metrics if r.metric in {m.key for m in headline}}
        cells = [f"{signed(r.mean_difference)} [{signed(r.low)}, {signed(r.high)}]" if r else "-" for r in (found.get(m.key) for m in headline)]
        higher = sum(r.low > 0 for r in found.values())
        rows.append([f"{c.a} vs {c.b}", *cells, f"{higher} of {len(found)}"])
    return table(header_cells, rows)


def provenance_section(report: Report) -> str:
    """Who made this report and each input: command, commit, CPU, torch's kernels and threads;
    then the weights of each run."""
    lines = [
        "## Provenance",
        "",
        "Where this report and each input were made (the `provenance` of `report.json`, of each `run.json` and "
        "eval file): rerun a command at its commit with its torch kernels and threads to get its weights and "
        "numbers again.",
        "",
        f"- This report: {origin_text(Origin(report.provenance, []))}.",
    ]
    for origin in origins(report.inputs):
        lines.append(f"- {origin_text(origin)}: {', '.join(origin.made)}.")
    weights = [f"{r['run']} `{r['weights_sha256'][:16]}`" for r in map(run_row, report.inputs.runs) if r["weights_sha256"]]
    if weights:
        lines += ["", "Weights (SHA-256 of each run's policy tensors, first 16 hex digits): " + ", ".join(weights) + "."]
    return "\n".join(lines)


def origin_text(origin: Origin) -> str:
    """One origin in words: its command, commit (clean or dirty), CPU, torch and its kernels, threads."""
    if not origin.provenance:
        return "no provenance recorded (made before lookout recorded it)"
    commit, dirty, diff = (origin.fact("code", key) for key in ("commit", "dirty", "diff_sha256"))
    state = {True: f"dirty, differences `{(diff or '?')[:8]}`", False: "clean"}.get(dirty, "unknown state")
    capability = origin.fact("machine", "torch_capability")
    pinned = " (pinned)" if (origin.fact("machine", "env") or {}).get("ATEN_CPU_CAPABILITY") else ""
    threads = origin.fact("machine", "torch_threads")
    return (
        f"`{origin.provenance.get('command')}` at commit `{str(commit)[:12]}` ({state}); {origin.fact('machine', 'cpu_model')}, torch "
        f"{origin.fact('versions', 'torch')} with {capability} kernels{pinned}, {threads} thread{'s' if threads != 1 else ''}"
    )


def list_section(title: str, items: list[str]) -> str:
    return f"## {title}\n\n" + "\n".join(f"- {item}" for item in items) if items else ""


def table(header_cells: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header_cells) + " |", "|" + "---|" * len(header_cells)]
    lines += ["| " + " | ".join(str(cell) for cell in row) + " |" for row in rows]
    return "\n".join(lines)


def plain(value) -> str:
    """``-`` for missing, else the value as it is (seeds, which no separator should split)."""
    return "-" if value is None else str(value)


def number(value, decimals: int | None = None) -> str:
    """``-`` for missing, thousands separated, ``decimals`` places for floats."""
    if value is None:
        return "-"
    if decimals is None and isinstance(value, int):
        return f"{value:,}"
    return f"{float(value):,.{decimals or 0}f}"
