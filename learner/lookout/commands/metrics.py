"""The metrics of evaluation records, as the environment named them: every command that
writes or reads an eval file, a comparison or a report takes its metric names, labels and
directions from here, and here from the record itself, never from a list of its own.

An eval file (``lookout eval``) records ``"metrics"``: the env's per-episode metrics as its
workers advertise them (``EnvSpec.metrics`` / ``EvaluateReply.metrics``: ``name``, ``label``,
``unit``, ``better``, ``headline``), then the two every evaluation adds, the field coverage
(when the env counts coverage) and the episode return (:data:`EPISODE_RETURN`). Each game
record holds every metric under its ``name``. A metric is *compared* (summarised over games,
paired between policies) unless its ``better`` is ``"Neither"``; its summary and comparison key
is its label with ``_`` for spaces (:attr:`Metric.key`), its words in tables the label.
"""

from __future__ import annotations

from dataclasses import dataclass


class MetricsMissing(ValueError):
    """A record that names no metrics (made before records named them)."""


@dataclass(frozen=True)
class Metric:
    """One metric of a record."""

    name: str
    """The field of each game record, e.g. ``upright_fraction``."""
    label: str
    """Its words in tables, e.g. ``upright fraction``."""
    unit: str
    better: str
    """``"Higher"``, ``"Lower"`` or ``"Neither"`` (a description, not compared)."""
    headline: bool

    @property
    def key(self) -> str:
        """Its key in summaries and comparisons: the label with ``_`` for spaces."""
        return self.label.replace(" ", "_")

    @property
    def compared(self) -> bool:
        return self.better != "Neither"

    def as_record(self) -> dict:
        return {"name": self.name, "label": self.label, "unit": self.unit, "better": self.better, "headline": self.headline}


#: The return of an episode, which every env has.
EPISODE_RETURN = Metric("episode_return", "episode return", "1", "Higher", False)
#: The mean fraction of the env's coverage grid in view per step, when the env counts coverage.
FIELD_COVERAGE = Metric("field_coverage", "field coverage", "1", "Higher", False)


def from_wire(specs) -> list[Metric]:
    """The metrics of an ``EnvSpec`` or ``EvaluateReply`` (``lookout.wire.MetricSpec`` objects)."""
    return [Metric(m.name, m.label, m.unit, m.better.name, m.headline) for m in specs]


def evaluation_metrics(env_metrics: list[Metric], coverage: bool) -> list[Metric]:
    """What an eval file records: the env's metrics, the field coverage when counted, the return."""
    return [*env_metrics, *([FIELD_COVERAGE] if coverage else []), EPISODE_RETURN]


def record_metrics(record: dict, where: str) -> list[Metric]:
    """The metrics ``record`` (an eval file, a comparison file or a report) names;
    :class:`MetricsMissing` naming ``where`` when it names none."""
    listed = record.get("metrics")
    if not isinstance(listed, list) or not all(isinstance(m, dict) for m in listed):
        raise MetricsMissing(
            f"{where} names no metrics (it predates records that do): evaluate again, or add them with "
            "learner/tools/name_record_metrics.py"
        )
    try:
        return [Metric(m["name"], m["label"], m["unit"], m["better"], bool(m["headline"])) for m in listed]
    except KeyError as err:
        raise MetricsMissing(f"{where}: a metric without its {err.args[0]!r}") from None


def compared(metrics: list[Metric]) -> list[Metric]:
    """The metrics summaries and comparisons cover, in the record's order."""
    return [m for m in metrics if m.compared]


def headline(metrics: list[Metric]) -> list[Metric]:
    """The metrics a comparison shows first."""
    return [m for m in metrics if m.compared and m.headline]


def common(lists: list[list[Metric]]) -> list[Metric]:
    """The metrics every list names (by key), in the first list's order."""
    if not lists:
        return []
    keys = set.intersection(*({m.key for m in ms} for ms in lists))
    return [m for m in lists[0] if m.key in keys]


def words(metrics: list[Metric]) -> dict[str, str]:
    """Key -> label."""
    return {m.key: m.label for m in metrics}
