"""Paired statistics of ``lookout eval`` results: ``A vs B`` for two policies on the same games.

Every policy ``lookout eval`` evaluates plays the same held-out games (game ``j`` is episode 0
of env ``j`` of a run seeded ``seed``), and its eval file keeps each game's metrics (``games``,
one record per game index). So two policies can be compared game by game: the per-game
difference ``A - B`` of each compared metric the evals record (:mod:`lookout.commands.metrics`),
its mean over games and a :data:`CONFIDENCE` interval of that mean.

**A side** (:class:`Side`) is one policy: a baseline (one eval file), or one configuration of
learned runs, one eval file per training seed. Its value at game ``g`` is the mean over its
seeds of the seed's value at ``g``; the point estimate is the mean over games of
``A(g) - B(g)``.

**The interval** is a percentile bootstrap, seeded (:data:`BOOTSTRAP_SEED`,
:data:`RESAMPLES` resamples). Seeds and games are crossed, not nested: every seed of every
side played the very same games. One resample therefore draws, with replacement, the games
once (shared by both sides: that is the pairing) and, independently per side, its training
seeds (a baseline has one; the seed numbers of two configurations mean nothing to each other,
so seeds are not paired); the statistic is the mean over the drawn games of (mean over A's
drawn seeds - mean over B's drawn seeds). The interval is the 2.5 and 97.5 % quantiles
(``numpy.quantile``, linear) of that statistic over the resamples. With one seed on each side
this is the plain paired bootstrap over games; with several, seed-to-seed spread widens the
interval as it should (a configuration is judged by its training seeds, not one lucky run).
The same resampled games and seeds serve every metric of a comparison, and a resample is
drawn as multinomial counts, so a comparison costs two small matrix products per metric.

**The verdict** of a metric: an interval that contains 0 is :data:`NO_DIFFERENCE`; one wholly
above 0 is "A higher" and one wholly below "B higher", with the sides' labels for A and B.

**Same games.** Two evals pair only when their games are the same (:func:`same_games_problems`):
profile, game seed, episode count, game indices, game logs and the env overrides that shape the
games (or, for files that do not record those, each game's length in steps) (every table but :data:`POLICY_OVERRIDE_TABLES`, when
both files record ``env_overrides``). Anything else is refused with :class:`PairingError`
naming what differs. The simulation preset may differ: it sets the policy's action and
observation spaces, not the game (the world is drawn from the seed stream alone), and the
headline comparison is a learned ``pattern_*`` policy against the baselines, which act through
``position_*``.

The metric definitions live in the env; this module only reads the per-game fields the eval
files name.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from itertools import combinations

import numpy as np

from lookout.commands import metrics as record_metrics
from lookout.commands.metrics import Metric

RESAMPLES = 10_000
BOOTSTRAP_SEED = 0
CONFIDENCE = 0.95
NO_DIFFERENCE = "no difference shown"
#: Env override tables that do not change the games: the policy's interface, its reward and
#: what is measured. Any other table (motion, noise, detection, camera, ...) must be the same.
POLICY_OVERRIDE_TABLES = ("action", "observation", "reward", "metrics")


class PairingError(ValueError):
    """Two evaluations that cannot be paired; the message names what differs."""


@dataclass(frozen=True)
class Side:
    """One side of a comparison: its label and its eval documents, one per training seed."""

    label: str
    evals: list[dict]


@dataclass(frozen=True)
class MetricDifference:
    """``A - B`` of one metric: the sides' means over games, the mean per-game difference, its
    interval and the verdict in words."""

    metric: str
    """The metric's key (:attr:`lookout.commands.metrics.Metric.key`)."""
    label: str
    mean_a: float
    mean_b: float
    mean_difference: float
    low: float
    high: float
    verdict: str


@dataclass(frozen=True)
class Comparison:
    """``A vs B`` on the same games: one :class:`MetricDifference` per metric both record."""

    a: str
    b: str
    seeds_a: int
    seeds_b: int
    games: int
    resamples: int
    bootstrap_seed: int
    confidence: float
    metrics: list[MetricDifference]
    not_compared: list[str] = field(default_factory=list)
    """Labels of the metrics left out because some eval does not name them or some game lacks their field."""
    headline: list[str] = field(default_factory=list)
    """Keys of the compared metrics a comparison shows first."""


# ----------------------------------------------------------------------------- same games
def world_overrides(doc: dict) -> dict | None:
    """The env overrides that shape an eval's games (None when the file does not record them)."""
    overrides = doc.get("env_overrides")
    if overrides is None:
        return None
    world = {key: value for key, value in overrides.items() if key not in POLICY_OVERRIDE_TABLES}
    if isinstance(world.get("motion"), dict):
        world["motion"] = {k: v for k, v in world["motion"].items() if k != "game_logs"}  # compared as game logs
        if not world["motion"]:
            del world["motion"]
    return world


def sorted_games(doc: dict) -> list[dict]:
    return sorted(doc["games"], key=lambda game: game["game"])


def game_identity(doc: dict) -> dict[str, object]:
    """What makes an eval's games what they are, each under the name an error uses."""
    games = sorted_games(doc)
    return {
        "profile": doc.get("profile") or "",
        "game seed": doc.get("seed"),
        "episode count": doc.get("episodes", len(games)),
        "game indices": [game["game"] for game in games],
        "game logs": list(doc.get("game_logs") or []),
        "game lengths (steps)": [game.get("length") for game in games],
        "game-shaping env overrides": world_overrides(doc),
        # Exact for files older than `--extra-overrides`: they had none.
        "extra overrides (--extra-overrides)": doc.get("eval_overrides"),
    }


def describe_difference(first: object, second: object) -> str:
    """``first vs second``, or where two equally long lists first differ."""
    if isinstance(first, list) and isinstance(second, list) and len(first) == len(second):
        at = next(i for i, (x, y) in enumerate(zip(first, second, strict=True)) if x != y)
        return f"{first[at]!r} vs {second[at]!r} at position {at}"
    return f"{clipped(first)} vs {clipped(second)}"


def clipped(value: object, limit_chars: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit_chars else text[: limit_chars - 3] + "..."


def same_games_problems(first: dict, second: dict) -> list[str]:
    """What differs between the games of two eval documents (empty: the same games)."""
    a, b = game_identity(first), game_identity(second)
    problems = []
    for name, value in a.items():
        other = b[name]
        if name == "game-shaping env overrides" and (value is None or other is None):
            continue  # an older eval file without env_overrides: its lengths still say episode_steps
        if name == "game lengths (steps)" and a["game-shaping env overrides"] is not None and b["game-shaping env overrides"] is not None:
            continue  # the overrides say the time limit; a policy may end a game before it
        if value != other:
            problems.append(f"{name} {describe_difference(value, other)}")
    return problems


def eval_name(doc: dict) -> str:
    return doc.get("policy", {}).get("name", "?")


def check_same_games(a: Side, b: Side) -> None:
    """Raises :class:`PairingError` unless every eval of both sides played the same games."""
    reference = a.evals[0]
    for side in (a, b):
        for doc in side.evals:
            problems = same_games_problems(reference, doc)
            if problems:
                raise PairingError(
                    f"cannot pair {a.label} with {b.label}: {eval_name(reference)} and {eval_name(doc)} "
                    f"were not evaluated on the same games ({'; '.join(problems)})"
                )


# ----------------------------------------------------------------------------- the bootstrap
def seed_game_values(side: Side, game_field: str) -> np.ndarray:
    """``(seeds, games)`` array of one per-game field, games in index order."""
    return np.array([[game[game_field] for game in sorted_games(doc)] for doc in side.evals], dtype=np.float64)


def has_field(side: Side, game_field: str) -> bool:
    return all(game_field in game for doc in side.evals for game in doc["games"])


def resample_counts(rng: np.random.Generator, n: int, resamples: int) -> np.ndarray:
    """``(resamples, n)``: how often each of ``n`` items is drawn in each resample of ``n``
    draws with replacement."""
    return rng.multinomial(n, np.full(n, 1.0 / n), size=resamples)


@dataclass(frozen=True)
class Draws:
    """The resampled games (shared) and each side's resampled seeds, as counts."""

    game_counts: np.ndarray
    seed_counts_a: np.ndarray
    seed_counts_b: np.ndarray


def draw(rng: np.random.Generator, games: int, seeds_a: int, seeds_b: int, resamples: int) -> Draws:
    """Games first, then A's seeds, then B's: the order the seed reproduces."""
    return Draws(resample_counts(rng, games, resamples), resample_counts(rng, seeds_a, resamples), resample_counts(rng, seeds_b, resamples))


def resampled_means(values: np.ndarray, seed_counts: np.ndarray, game_counts: np.ndarray) -> np.ndarray:
    """Per resample, the mean over the drawn games of the mean over the drawn seeds."""
    seeds, games = values.shape
    per_game = seed_counts @ values / seeds
    return (per_game * game_counts).sum(axis=1) / games


def bootstrap_differences(values_a: np.ndarray, values_b: np.ndarray, draws: Draws) -> np.ndarray:
    """The resampled mean per-game differences ``A - B``, one per resample."""
    return resampled_means(values_a, draws.seed_counts_a, draws.game_counts) - resampled_means(values_b, draws.seed_counts_b, draws.game_counts)


def percentile_interval(statistics: np.ndarray, confidence: float) -> tuple[float, float]:
    tail = (1.0 - confidence) / 2.0
    low, high = np.quantile(statistics, [tail, 1.0 - tail])
    return float(low), float(high)


def verdict(low: float, high: float, a_label: str, b_label: str) -> str:
    if low > 0.0:
        return f"{a_label} higher"
    if high < 0.0:
        return f"{b_label} higher"
    return NO_DIFFERENCE


def metric_difference(metric: Metric, a: Side, b: Side, draws: Draws, confidence: float) -> MetricDifference:
    values_a, values_b = seed_game_values(a, metric.name), seed_game_values(b, metric.name)
    low, high = percentile_interval(bootstrap_differences(values_a, values_b, draws), confidence)
    mean_a, mean_b = float(values_a.mean()), float(values_b.mean())
    difference = float((values_a.mean(axis=0) - values_b.mean(axis=0)).mean())
    return MetricDifference(metric.key, metric.label, mean_a, mean_b, difference, low, high, verdict(low, high, a.label, b.label))


def side_metrics(side: Side) -> list[list[Metric]]:
    """The compared metrics each eval of ``side`` names."""
    return [record_metrics.compared(record_metrics.record_metrics(doc, f"the eval of {eval_name(doc)}")) for doc in side.evals]


def compare(a: Side, b: Side, resamples: int = RESAMPLES, bootstrap_seed: int = BOOTSTRAP_SEED, confidence: float = CONFIDENCE) -> Comparison:
    """``A vs B`` on every metric both sides record; :class:`PairingError` if not the same games."""
    if not a.evals or not b.evals:
        raise PairingError(f"cannot pair {a.label} with {b.label}: a side without an eval")
    if resamples < 1:
        raise PairingError(f"the bootstrap needs at least 1 resample, got {resamples}")
    check_same_games(a, b)
    games = len(a.evals[0]["games"])
    draws = draw(np.random.default_rng(bootstrap_seed), games, len(a.evals), len(b.evals), resamples)
    try:
        listed = side_metrics(a) + side_metrics(b)
    except record_metrics.MetricsMissing as err:
        raise PairingError(f"cannot pair {a.label} with {b.label}: {err}") from None
    shared = record_metrics.common(listed)
    present = [m for m in shared if has_field(a, m.name) and has_field(b, m.name)]
    named = {m.key: m for ms in listed for m in ms}
    return Comparison(
        a.label, b.label, len(a.evals), len(b.evals), games, resamples, bootstrap_seed, confidence,
        [metric_difference(metric, a, b, draws, confidence) for metric in present],
        [m.label for key, m in named.items() if key not in {p.key for p in present}],
        [m.key for m in present if m.headline],
    )


def compare_all(sides: list[Side], resamples: int = RESAMPLES, bootstrap_seed: int = BOOTSTRAP_SEED) -> tuple[list[Comparison], list[str]]:
    """Every two sides, A the earlier: the comparisons, and why the refused pairs were refused."""
    comparisons, refused = [], []
    for a, b in combinations(sides, 2):
        try:
            comparisons.append(compare(a, b, resamples, bootstrap_seed))
        except PairingError as err:
            refused.append(str(err))
    return comparisons, refused


# ----------------------------------------------------------------------------- text
def seeds_words(count: int) -> str:
    return f"{count} seed{'s' if count != 1 else ''}"


def comparison_header(c: Comparison) -> str:
    return (
        f"{c.games} games; {c.a}: {seeds_words(c.seeds_a)}, {c.b}: {seeds_words(c.seeds_b)}; A - B per game, its mean and "
        f"{100 * c.confidence:.0f} % percentile interval of {c.resamples:,} bootstrap resamples (seed {c.bootstrap_seed})."
    )


def comparison_summary(c: Comparison) -> str:
    """One sentence per verdict: which metrics each side is higher on, and where no difference is shown."""
    by_verdict: dict[str, list[str]] = {}
    for row in c.metrics:
        by_verdict.setdefault(row.verdict, []).append(row.label)
    order = [f"{c.a} higher", f"{c.b} higher", NO_DIFFERENCE]
    parts = [f"{v}: {', '.join(by_verdict[v])}" for v in order if v in by_verdict]
    return "; ".join(parts) + "." if parts else "no metric in common."


def signed(value: float) -> str:
    """``+0.123``; a value that three decimals would show as 0 in scientific notation, so an
    interval just clear of 0 does not read ``+0.000``."""
    return f"{value:+.1e}" if 0 < abs(value) < 5e-4 else f"{value:+.3f}"


def markdown_comparison(c: Comparison, heading: str = "###") -> str:
    """``A vs B``: a header line, one row per metric, the summary in words."""
    rows = [
        f"| {r.label} | {r.mean_a:.3f} | {r.mean_b:.3f} | {signed(r.mean_difference)} | [{signed(r.low)}, {signed(r.high)}] | {r.verdict} |"
        for r in c.metrics
    ]
    lines = [
        f"{heading} {c.a} vs {c.b}",
        "",
        comparison_header(c),
        "",
        f"| metric | A = {c.a} | B = {c.b} | A - B | {100 * c.confidence:.0f} % interval | result |",
        "|---|---|---|---|---|---|",
        *rows,
        "",
        comparison_summary(c),
    ]
    if c.not_compared:
        lines += ["", f"Not compared (not named by every eval, or a game without the field): {', '.join(c.not_compared)}."]
    return "\n".join(lines)


def markdown_comparisons(comparisons: list[Comparison], refused: list[str], heading: str = "###") -> str:
    """Every comparison, then the refused pairs."""
    parts = [markdown_comparison(c, heading) for c in comparisons]
    if refused:
        parts.append("Not paired:\n\n" + "\n".join(f"- {reason}" for reason in refused))
    return "\n\n".join(parts)
