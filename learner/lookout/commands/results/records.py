"""The records a results page's numbers are read from, each loaded into one :class:`Record`:

- a **report** (``report.json`` of ``lookout report``, format ``lookout.report/1``): its
  configurations, baselines, paired comparisons (``paired``) and provenance (``provenance``, the
  report's own, and ``input_provenance``, its runs' and evals');
- a **paired file** (``lookout eval --paired-out``, format ``lookout.paired/1``): comparisons
  only, no provenance;
- an **eval group** (eval files of ``lookout eval``, format ``lookout.eval/2``: a folder of them,
  or files joined by ``+`` in a marker): every model eval of one action mode is one policy, a
  seed per file, and each baseline eval a baseline; the comparisons are computed here with
  :mod:`lookout.commands.paired` (its seeded bootstrap, :data:`~lookout.commands.paired.RESAMPLES`
  resamples), so they are the numbers ``lookout eval --paired`` prints for those files.

A policy is named by its **base name** (a report's configuration label without ``(sampled)``);
:meth:`Record.label` is its label in one action mode. Anything missing or malformed raises
:class:`RecordError` naming the file.
"""

from __future__ import annotations

import json
import re
from dataclasses import asdict, dataclass, field
from pathlib import Path

from lookout.commands import metrics as record_metrics
from lookout.commands.eval_file import ACTION_MODES, EVAL_FORMAT, MEAN_ACTIONS, SAMPLED_ACTIONS, policy_actions
from lookout.commands.metrics import Metric

REPORT_FORMAT = "lookout.report/1"
PAIRED_FORMAT = "lookout.paired/1"
#: What ``lookout eval`` and ``lookout report`` append to the label of a policy played sampled.
SAMPLED_SUFFIX = " (sampled)"


class RecordError(ValueError):
    """A record that is missing, unreadable or lacks what a block needs; the message names the file."""


@dataclass
class Record:
    """One record of a marker: what the blocks read from it."""

    #: The path as the marker names it (what messages say).
    name: str
    kind: str
    #: The action modes its policies were evaluated in, in :data:`ACTION_MODES` order.
    modes: list[str]
    #: Base name of the report's best configuration (None for other records).
    best: str | None
    #: Baseline labels, in the record's order.
    baselines: list[str]
    #: Comparisons as ``dataclasses.asdict`` of :class:`lookout.commands.paired.Comparison`.
    comparisons: list[dict]
    #: ``(provenance or None, what it made)`` of each input and of the record itself.
    origins: list[tuple[dict | None, list[str]]]
    #: The metrics its numbers are of (:mod:`lookout.commands.metrics`), in the record's order.
    metrics: list[Metric]
    #: The report's JSON (empty for other records).
    data: dict = field(default_factory=dict)
    #: Whether labels carry ``(sampled)`` in every mode (False: a one-mode report, whose labels
    #: are plain whatever the mode).
    suffixed: bool = True

    @property
    def headline(self) -> list[str]:
        """Keys of the metrics its headline and sensitivity tables show."""
        return [m.key for m in record_metrics.headline(self.metrics)]

    def metric(self, key: str) -> Metric:
        """The compared metric of ``key``, else :class:`RecordError` naming the ones it has."""
        for m in record_metrics.compared(self.metrics):
            if m.key == key:
                return m
        keys = ", ".join(m.key for m in record_metrics.compared(self.metrics))
        raise RecordError(f"{self.name}: no metric {key!r} (it has {keys or 'none'})")

    def label(self, base: str, mode: str) -> str:
        """The label of policy ``base`` played in ``mode``."""
        return base + SAMPLED_SUFFIX if self.suffixed and mode == SAMPLED_ACTIONS else base

    def policies(self) -> list[str]:
        """Base names of the learned policies compared (in order of first appearance)."""
        found: list[str] = []
        for c in self.comparisons:
            for label in (c["a"], c["b"]):
                base = base_name(label)
                if label not in self.baselines and base not in found:
                    found.append(base)
        return found

    def policy(self, wanted: str | None) -> str:
        """``wanted`` if the record compares it, else the best, else its only policy."""
        policies = self.policies()
        if wanted is not None:
            if base_name(wanted) not in policies:
                raise RecordError(f"{self.name}: no policy {wanted!r} (it compares {', '.join(policies) or 'none'})")
            return base_name(wanted)
        if self.best is not None:
            return self.best
        if len(policies) != 1:
            raise RecordError(f"{self.name}: {len(policies)} policies ({', '.join(policies)}); name one with 'with configuration=NAME'")
        return policies[0]

    def comparison(self, a: str, b: str) -> dict:
        """The comparison ``a`` vs ``b`` (or ``b`` vs ``a``, negated), else :class:`RecordError`."""
        for c in self.comparisons:
            if (c["a"], c["b"]) == (a, b):
                return c
            if (c["a"], c["b"]) == (b, a):
                return negated(c)
        raise RecordError(f"{self.name}: no paired comparison {a!r} vs {b!r}")


def base_name(label: str) -> str:
    return label.removesuffix(SAMPLED_SUFFIX)


def negated(c: dict) -> dict:
    """``B vs A`` of a comparison ``A vs B``."""
    metrics = [
        m | {"mean_a": m["mean_b"], "mean_b": m["mean_a"], "mean_difference": -m["mean_difference"], "low": -m["high"], "high": -m["low"]}
        for m in c["metrics"]
    ]
    return c | {"a": c["b"], "b": c["a"], "seeds_a": c.get("seeds_b"), "seeds_b": c.get("seeds_a"), "metrics": metrics}


# --------------------------------------------------------------------------- loading
def load(name: str, paths: list[Path]) -> Record:
    """The record ``name`` of a marker: one report or paired file, or eval files (one folder of
    them, or several files)."""
    if len(paths) == 1 and paths[0].is_dir():
        files = sorted(p for p in paths[0].rglob("*.json") if read_json(p, name).get("format") == EVAL_FORMAT)
        if not files:
            raise RecordError(f"{name}: the folder holds no eval file ({EVAL_FORMAT})")
        return eval_group(name, [(p, read_json(p, name)) for p in files])
    docs = [(p, read_json(p, name)) for p in paths]
    formats = {doc.get("format") for _, doc in docs}
    if formats == {EVAL_FORMAT}:
        return eval_group(name, docs)
    if len(docs) == 1 and formats == {REPORT_FORMAT}:
        return report(name, docs[0][1])
    if len(docs) == 1 and formats == {PAIRED_FORMAT}:
        return paired_file(name, docs[0][1])
    raise RecordError(
        f"{name}: not a record ({', '.join(sorted(map(str, formats)))}): give one {REPORT_FORMAT} or {PAIRED_FORMAT} file, "
        f"or {EVAL_FORMAT} files"
    )


def read_json(path: Path, name: str) -> dict:
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise RecordError(f"{path}: no such file (named by {name})") from None
    except (OSError, ValueError) as err:
        raise RecordError(f"{path}: cannot be read as JSON ({err})") from None
    if not isinstance(data, dict):
        raise RecordError(f"{path}: not a JSON object")
    return data


def ordered_modes(modes) -> list[str]:
    return [mode for mode in ACTION_MODES if mode in set(modes)]


def named_metrics(name: str, data: dict) -> list[Metric]:
    try:
        return record_metrics.record_metrics(data, name)
    except record_metrics.MetricsMissing as err:
        raise RecordError(str(err)) from None


def report(name: str, data: dict) -> Record:
    """A ``report.json``: its first action mode (``eval_filter.actions``) and the others."""
    metrics = named_metrics(name, data)
    try:
        first = (data.get("eval_filter") or {}).get("actions") or MEAN_ACTIONS
        others = (data.get("eval_filter") or {}).get("other_actions") or []
        baselines = [b["policy"] for b in data["baselines"]]
        comparisons = data["paired"]
    except (KeyError, TypeError) as err:
        raise RecordError(f"{name}: not a report.json of {REPORT_FORMAT} (no {err})") from None
    origins = [(o.get("provenance"), o.get("made", [])) for o in data.get("input_provenance") or []]
    if not origins:  # a report made before provenance was recorded
        origins = [(None, [f"the inputs of {name}"])]
    origins.append((data.get("provenance"), [f"the report {name}"]))
    best = data.get("best_configuration")
    return Record(
        name, "report", ordered_modes([first, *others]), base_name(best) if best else None, baselines, comparisons,
        origins, metrics, data, suffixed=bool(others),
    )


def paired_file(name: str, data: dict) -> Record:
    """A ``lookout eval --paired-out`` file; its baselines are the labels it lists as such."""
    comparisons, baselines = data.get("comparisons"), data.get("baselines")
    if not isinstance(comparisons, list) or not isinstance(baselines, list):
        raise RecordError(f"{name}: not a paired file of {PAIRED_FORMAT} (no comparisons or no baselines)")
    labels = {label for c in comparisons for label in (c["a"], c["b"])}
    modes = [SAMPLED_ACTIONS if label.endswith(SAMPLED_SUFFIX) else MEAN_ACTIONS for label in labels if label not in baselines]
    origins = [(None, [f"the comparisons {name}"])]
    return Record(name, "paired", ordered_modes(modes), None, baselines, comparisons, origins, named_metrics(name, data))


def eval_group(name: str, docs: list[tuple[Path, dict]]) -> Record:
    """Eval files: the model evals of each action mode one policy (its files its seeds), each
    baseline eval a baseline; every policy compared with every baseline."""
    from lookout.commands.paired import PairingError, Side, compare

    models: dict[str, list[dict]] = {}
    baselines: dict[str, dict] = {}
    for path, doc in docs:
        policy = doc.get("policy") or {}
        actions = policy_actions(policy)
        if actions is None:
            if policy.get("name") in baselines:
                raise RecordError(f"{name}: two evals of baseline {policy.get('name')!r} ({path} and another)")
            baselines[policy.get("name", str(path))] = doc
        else:
            models.setdefault(actions, []).append(doc)
    runs = {re.sub(r"__seed\d+$", "", Path(doc["policy"].get("run") or doc["policy"]["name"]).name) for evals in models.values() for doc in evals}
    base = runs.pop() if len(runs) == 1 else "policy"
    metrics = record_metrics.common([named_metrics(f"{name}: {path}", doc) for path, doc in docs])
    origins = [(doc.get("provenance"), [eval_made(doc)]) for _, doc in docs]
    record = Record(name, "evals", ordered_modes(models), None, list(baselines), [], origins, metrics)
    record.data = {"levels": eval_levels(record, base, models, baselines)}
    for mode in record.modes:
        side = Side(record.label(base, mode), models[mode])
        for label, doc in baselines.items():
            try:
                record.comparisons.append(asdict(compare(side, Side(label, [doc]))))
            except PairingError as err:
                raise RecordError(f"{name}: {err}") from None
    return record


def eval_levels(record: Record, base: str, models: dict[str, list[dict]], baselines: dict[str, dict]) -> list[tuple[str, str, dict, str]]:
    """``(label, mode, {metric: {mean, std}}, what the std is over)`` of each policy of eval
    files: a model of one seed and a baseline over their games, a model of several seeds over
    its seeds' means."""
    import numpy as np

    rows = []
    for mode in record.modes:
        seeds = [doc["summary"] for doc in models[mode]]
        if len(seeds) == 1:
            rows.append((record.label(base, mode), mode, seeds[0], f"{models[mode][0].get('episodes', '?')} games"))
            continue
        metrics = [m for m in seeds[0] if all(m in seed for seed in seeds)]
        over = {m: {"mean": float(np.mean([s[m]["mean"] for s in seeds])), "std": float(np.std([s[m]["mean"] for s in seeds]))} for m in metrics}
        rows.append((record.label(base, mode), mode, over, f"{len(seeds)} training seeds"))
    for label, doc in baselines.items():
        rows.append((label, None, doc["summary"], f"{doc.get('episodes', '?')} games"))
    return rows


def eval_made(doc: dict) -> str:
    policy = doc.get("policy") or {}
    kind = "baseline" if policy.get("kind") == "baseline" else "eval of"
    actions = " (sampled)" if policy_actions(policy) == SAMPLED_ACTIONS else ""
    return f"{kind} {policy.get('name', '?')}{actions}"
