"""The kinds of generated block, each a function ``(records, options) -> markdown``:

- :func:`headline`: one report's policy (its best configuration, or ``configuration=NAME``),
  all its seeds x games, minus every baseline: per action mode, one row per baseline, the
  record's headline metrics as ``mean [95 % paired interval]``, bold when the interval
  lies above zero (the report's ``paired`` entries).
- :func:`levels`: each policy's and baseline's mean ± std per metric (the report's
  ``configurations``, ``other_actions`` and ``baselines``); ``metrics=`` picks the metrics.
- :func:`sensitivity`: one row per record, the policy minus ``baseline=`` (which the marker
  names) with intervals, for each action mode any record has.
- :func:`provenance`: where the records were made: each distinct command with its commit
  (short hash, clean or dirty), CPU model, torch's kernels and threads and the library
  versions; "provenance not recorded" for a record without it (a report or eval made before
  lookout recorded it, a ``--paired-out`` file).

``records`` is a list of ``(row label, Record)``; options are the marker's ``with`` pairs.
Differences are printed to 3 decimals as ``lookout report`` prints them
(:func:`lookout.commands.paired.signed`); levels to 3 decimals, 2 for a metric counted in a
unit other than ``1``. Metric keys and words come from the record
(:mod:`lookout.commands.metrics`).
"""

from __future__ import annotations

import json

from lookout.commands.eval_file import MEAN_ACTIONS, SAMPLED_ACTIONS
from lookout.commands.paired import signed
from lookout.commands.results.records import Record, RecordError, base_name

#: Each action mode as the tables name it (``lookout report``'s group titles).
MODE_WORDS = {MEAN_ACTIONS: "action mean", SAMPLED_ACTIONS: "sampled actions"}


class BlockError(ValueError):
    """A block that cannot be made from its marker (an option or record it cannot use)."""


def table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return "\n".join(lines + ["| " + " | ".join(row) + " |" for row in rows])


def interval_cell(metric: dict | None) -> str:
    """``**+0.042** [+0.025, +0.059]`` (bold: the interval lies above zero); ``-`` for none."""
    if metric is None:
        return "-"
    mean = signed(metric["mean_difference"])
    return f"{f'**{mean}**' if metric['low'] > 0 else mean} [{signed(metric['low'])}, {signed(metric['high'])}]"


def metric_row(comparison: dict, metrics: list[str]) -> list[str]:
    found = {m["metric"]: m for m in comparison["metrics"]}
    return [interval_cell(found.get(metric)) for metric in metrics]


def one_record(kind: str, records: list[tuple[str, Record]]) -> Record:
    if len(records) != 1:
        raise BlockError(f"a {kind} block reads one record, the marker names {len(records)}")
    return records[0][1]


def words_list(options: dict, key: str, default: list[str]) -> list[str]:
    """A space-separated option, e.g. ``baselines=track-search random``."""
    return options[key].split() if key in options else default


def intervals_caption(comparison: dict) -> str:
    return (
        f"mean per-game difference [{100 * comparison.get('confidence', 0.95):.0f} % paired interval, "
        f"{comparison.get('resamples', 0):,} bootstrap resamples, seed {comparison.get('bootstrap_seed')}]; **bold**: the interval lies above zero"
    )


# --------------------------------------------------------------------------- headline
def headline(records: list[tuple[str, Record]], options: dict) -> str:
    """The policy minus each baseline, per action mode (see the module docs)."""
    record = one_record("headline", records)
    policy = record.policy(options.get("configuration"))
    baselines = words_list(options, "baselines", record.baselines)
    unknown = [b for b in baselines if b not in record.baselines]
    if unknown:
        raise RecordError(f"{record.name}: no baseline {', '.join(map(repr, unknown))} (it has {', '.join(record.baselines)})")
    rows, first = [], None
    for mode in record.modes:
        for baseline in baselines:
            comparison = record.comparison(record.label(policy, mode), baseline)
            first = first or comparison
            rows.append([MODE_WORDS[mode], baseline, *metric_row(comparison, record.headline)])
    if first is None:
        raise RecordError(f"{record.name}: no baseline to compare {policy!r} with")
    caption = (
        f"`{policy}` ({first['seeds_a']} seed{'s' if first['seeds_a'] != 1 else ''} x {first['games']} games) minus each baseline: "
        f"{intervals_caption(first)}."
    )
    return caption + "\n\n" + table(["actions", "baseline", *(record.metric(m).label for m in record.headline)], rows)


# --------------------------------------------------------------------------- levels
def levels(records: list[tuple[str, Record]], options: dict) -> str:
    """Each configuration's (per action mode) and baseline's mean ± std per metric."""
    record = one_record("levels", records)
    if record.kind not in ("report", "evals"):
        raise BlockError(f"a levels block reads a report.json or eval files, {record.name} is a {record.kind} record")
    metrics = words_list(options, "metrics", record.headline)
    for m in metrics:
        record.metric(m)
    if record.kind == "evals":
        return eval_file_levels(record, metrics, options)
    data = record.data
    wanted = options.get("configuration")
    rows = []
    for mode, label, runs, over_seeds in configuration_levels(record):
        if wanted is None or base_name(label) == base_name(wanted):
            cells = [level(over_seeds, m, record, label, spread=runs > 1) for m in metrics]
            rows.append([label, MODE_WORDS[mode], *cells, f"{runs} training seeds" if runs > 1 else "(one training seed: no std)"])
    for baseline in data["baselines"]:
        if baseline["policy"] in words_list(options, "baselines", record.baselines):
            rows.append([baseline["policy"], "-", *(level(baseline, m, record, baseline["policy"]) for m in metrics), f"{baseline.get('episodes', '?')} games"])
    header = ["policy", "actions", *(record.metric(m).label for m in metrics), "± std over"]
    return "Mean ± std (over training seeds of each seed's mean for a policy, over games for a baseline).\n\n" + table(header, rows)


def eval_file_levels(record: Record, metrics: list[str], options: dict) -> str:
    """The levels of eval files: each model mode's and baseline's mean ± std."""
    wanted = words_list(options, "baselines", record.baselines)
    rows = [
        [label, MODE_WORDS[mode] if mode else "-", *(level(numbers, m, record, label) for m in metrics), over]
        for label, mode, numbers, over in record.data["levels"]
        if mode is not None or label in wanted
    ]
    header = ["policy", "actions", *(record.metric(m).label for m in metrics), "± std over"]
    return "Mean ± std (over training seeds of each seed's mean for a policy of several seeds, else over games).\n\n" + table(header, rows)


def level(numbers: dict, metric: str, record: Record, label: str, spread: bool = True) -> str:
    """``mean ± std`` of one metric (the mean alone without ``spread``)."""
    if metric not in numbers:
        raise RecordError(f"{record.name}: no {metric} for {label!r}")
    value, decimals = numbers[metric], 3 if record.metric(metric).unit == "1" else 2
    return f"{value['mean']:.{decimals}f} ± {value['std']:.{decimals}f}" if spread else f"{value['mean']:.{decimals}f}"


def configuration_levels(record: Record) -> list[tuple[str, str, int, dict]]:
    """``(mode, label, seeds, {metric: {mean, std}})`` of each configuration in each mode: the
    first mode's from ``configurations``; another's from its runs' evals in ``other_actions``,
    grouped by the first mode's configuration of each run (std over seeds, as there)."""
    import numpy as np

    data, first = record.data, (record.data.get("eval_filter") or {}).get("actions") or MEAN_ACTIONS
    found = [(first, c["label"], len(c["runs"]), c["over_seeds"]) for c in data["configurations"]]
    for other in data.get("other_actions") or []:
        rows = {row["policy"]: row for row in other["runs"]}
        for c in data["configurations"]:
            members = [rows[record.label(run, other["actions"])] for run in c["runs"] if record.label(run, other["actions"]) in rows]
            if members:
                metrics = {m for row in members for m in row} - {"policy", "kind", "preset", "profile", "eval_seed", "episodes", "file"}
                over_seeds = {
                    m: {"mean": float(np.mean([r[m]["mean"] for r in members])), "std": float(np.std([r[m]["mean"] for r in members]))}
                    for m in sorted(metrics) if all(m in r for r in members)
                }
                found.append((other["actions"], record.label(base_name(c["label"]), other["actions"]), len(members), over_seeds))
    return found


# --------------------------------------------------------------------------- sensitivity
def sensitivity(records: list[tuple[str, Record]], options: dict) -> str:
    """One row per record: its policy minus the baseline, per action mode."""
    baseline = options.get("baseline")
    if baseline is None:
        raise BlockError("a sensitivity block compares with one baseline: name it, with baseline=NAME")
    modes = [mode for mode in MODE_WORDS if any(mode in record.modes for _, record in records)]
    rows, first = [], None
    for label, record in records:
        if baseline not in record.baselines:
            raise RecordError(f"{record.name}: no baseline {baseline!r} (it has {', '.join(record.baselines) or 'none'})")
        policy = record.policy(options.get("configuration"))
        cells = []
        for mode in modes:
            if mode in record.modes:
                comparison = record.comparison(record.label(policy, mode), baseline)
                first = first or comparison
                cells += metric_row(comparison, records[0][1].headline)
            else:
                cells += ["-"] * len(records[0][1].headline)
        rows.append([label, *cells])
    first_record = records[0][1]
    header = ["record", *(f"{MODE_WORDS[mode]}: {first_record.metric(m).label}" for mode in modes for m in first_record.headline)]
    caption = f"The policy minus {baseline}: {intervals_caption(first)}; -: not evaluated in that mode." if first else ""
    return caption + "\n\n" + table(header, rows)


# --------------------------------------------------------------------------- provenance
NOT_RECORDED = "not recorded"


def provenance(records: list[tuple[str, Record]], options: dict) -> str:
    """One bullet per distinct origin (command, code, machine, versions) of the records, with what it made."""
    groups: dict[str, tuple[str, list[str]]] = {}
    for _, record in records:
        for origin, made in record.origins:
            key = json.dumps(origin_key(origin), sort_keys=True, default=str)
            groups.setdefault(key, (origin_text(origin), []))[1].extend(made)
    return "\n".join(f"- {text}: made {made_text(made)}." for text, made in groups.values())


def origin_key(origin: dict | None):
    if not origin:
        return None
    machine = origin.get("machine") or {}
    return [origin.get("command"), origin.get("code"), machine.get("cpu_model"), machine.get("torch_capability"),
            machine.get("torch_threads"), (machine.get("env") or {}).get("ATEN_CPU_CAPABILITY"), origin.get("versions")]


def origin_text(origin: dict | None) -> str:
    """Command, commit, CPU, torch kernels and threads, versions; :data:`NOT_RECORDED` for none."""
    if not origin:
        return f"provenance {NOT_RECORDED}"
    code, machine = origin.get("code") or {}, origin.get("machine") or {}
    commit = code.get("commit") or NOT_RECORDED
    state = {True: f"dirty, differences `{str(code.get('diff_sha256'))[:8]}`", False: "clean"}.get(code.get("dirty"), "clean or dirty unknown")
    pinned = " (pinned)" if (machine.get("env") or {}).get("ATEN_CPU_CAPABILITY") else ""
    threads = machine.get("torch_threads")
    versions = origin.get("versions")
    version_text = ", ".join(f"{name} {value}" for name, value in versions.items() if value is not None) if versions else f"versions {NOT_RECORDED}"
    return (
        f"`{origin.get('command') or NOT_RECORDED}` at commit `{commit[:10]}` ({state}); "
        f"{machine.get('cpu_model') or f'CPU {NOT_RECORDED}'}, torch {machine.get('torch_capability') or NOT_RECORDED} kernels{pinned}, "
        f"{threads if threads is not None else NOT_RECORDED} torch thread{'s' if threads != 1 else ''}; {version_text}"
    )


#: How the reports name what an origin made, and the plural this block lists them under.
MADE_KINDS = (("run ", "runs"), ("eval of ", "evals of"), ("baseline ", "baselines"))


def made_text(made: list[str]) -> str:
    """``runs a, b; evals of a, b; baselines x`` (anything else as it is)."""
    parts, rest = [], list(made)
    for prefix, plural in MADE_KINDS:
        names = [item.removeprefix(prefix) for item in made if item.startswith(prefix)]
        rest = [item for item in rest if not item.startswith(prefix)]
        if names:
            parts.append(f"{plural if len(names) > 1 else prefix.strip()} {', '.join(names)}")
    return "; ".join(parts + rest)


#: Each block kind's function, by the name a marker gives it.
KINDS = {"headline": headline, "levels": levels, "sensitivity": sensitivity, "provenance": provenance}
#: The ``with`` options each kind takes.
KIND_OPTIONS = {
    "headline": {"configuration", "baselines"},
    "levels": {"configuration", "baselines", "metrics"},
    "sensitivity": {"configuration", "baseline"},
    "provenance": set(),
}
