"""``lookout eval``: the evaluation of trained policies and of an env's scripted policies (its
baselines) on seeded games.

Every policy meets the same fixed set of seeded games: game ``j`` is episode 0 of env index
``j`` in a run seeded ``seed`` (the default seed, :data:`DEFAULT_EVAL_SEED`, is far from the
small training seeds, so the games are held out from training). A trained policy plays them
deterministically (the action mean) through one ``ZenohVecEnv`` of ``episodes`` envs; a
baseline plays them in Rust on the workers (``ControlRequest::Evaluate``), its games split
over the workers. With ``--sampled`` a model plays actions sampled from its policy's
distribution instead (``predict(..., deterministic=False)``: for PPO the Gaussian's sample,
clipped to the action box), the torch generator seeded with ``--action-seed`` before the first
step, so a sampled evaluation is reproducible too; the result records which (``policy.actions``:
:data:`MEAN_ACTIONS` or :data:`SAMPLED_ACTIONS`, and ``policy.action_seed``). ``--actions
mean,sampled`` plays each model both ways in one call: two eval files, two table rows (``name``
and ``name (sampled)``), and both sides in the paired comparisons.

Each game reports the env's metrics, which its workers name (``EnvSpec.metrics``; recorded in the
result as ``metrics``, see :mod:`lookout.commands.metrics`), its return, and, for an env that
counts coverage under the overrides its workers advertise for evaluations
(``WorkerInfo.evaluation_overrides``), the coverage: the steps every cell of its grid spent in
view, and ``field_coverage``, the mean fraction of the cells in view per step.

The result is one JSON document per policy (format :data:`EVAL_FORMAT`; see
:func:`result_path` for where it goes) and a markdown table. The document names where it was
made (``provenance``: commit, command, machine, versions; :mod:`lookout.commands.provenance`)
and, for a model, the SHA-256 of the weights that played (``policy.weights_sha256``). The
document keeps every game's
record (``games``: the game index, its length, return, metrics and field coverage) and the env
overrides the games were played with (``env_overrides``), so two policies' games can be paired:
``--paired`` adds the paired comparison of every two policies evaluated
(:mod:`lookout.commands.paired`; ``--paired-out`` writes it as JSON, format
:data:`PAIRED_FORMAT`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import math
import time
import tomllib
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lookout.commands import metrics as record_metrics
from lookout.commands.eval_file import EVAL_FORMAT, MEAN_ACTIONS, SAMPLED_ACTIONS, policy_actions
from lookout.commands.metrics import Metric
from lookout.commands.options import Command, LearnerOptions, action_modes, option
from lookout.commands.paired import BOOTSTRAP_SEED, RESAMPLES
from lookout.commands.progress import ProgressLog

log = logging.getLogger(__name__)

#: Format of the ``--paired-out`` file: the comparisons of :mod:`lookout.commands.paired`.
PAIRED_FORMAT = "lookout.paired/1"
#: Seed of the evaluation games unless one is given: training runs use small seeds (0, 1, 2).
DEFAULT_EVAL_SEED = 1_000_000
#: Most games one evaluate request asks a worker for (the worker's own limit is 64).
GAMES_PER_REQUEST = 16
#: How long one worker may take for one evaluate request, s.
EVALUATE_TIMEOUT_S = 300.0


class EvaluationError(RuntimeError):
    """An evaluation that cannot give trustworthy numbers; the message says why."""


@dataclass
class GamesOptions(LearnerOptions):
    """What ``lookout eval`` and one policy's evaluation (:class:`EvalArgs`) both take: which
    games, in which env, on which workers, each declared once."""

    env: str | None = option(None)
    """Preset (default: the run's; for baselines the one the env plays its scripted policies with)."""
    episodes: int = option(10)
    """Number of games."""
    seed: int = option(DEFAULT_EVAL_SEED)
    """Seed of the games (held out from training)."""
    profile: str | None = option(None)
    """The env's profile (default: the run's; for baselines the workers' advertised default)."""
    local_workers: int = option(1)
    """Local workers to start when none answer (0: never); always private with game logs."""
    device: str = option("cpu", choices=["auto", "cpu", "cuda"])
    """Torch device of the models."""


@dataclass
class EvalArgs(GamesOptions):
    """Arguments of one policy's evaluation: ``model`` (a run folder or a ``.zip``) or
    ``baseline`` (a scripted policy the workers advertise, e.g. ``track-search``)."""

    model: Path | None = None
    baseline: str | None = None
    game_logs: list[Path] = field(default_factory=list)
    """Recorded games (base paths of ``<name>.x3d`` + ``<name>.json``) instead of generators."""
    out: Path | None = None
    """Where the JSON goes (default: ``<run>/eval/<name>.json`` or ``out/eval/<name>.json``)."""
    discover_timeout_s: float = 3.0
    extra_overrides: str | None = None
    """Simulation overrides (TOML) on top of the run's own, or of the baseline's preset: other
    games (a harder detection model, say), recorded in the result (``eval_overrides``)."""
    sampled: bool = False
    """A model plays actions sampled from its distribution, not its mean (baselines: no effect)."""
    action_seed: int = 0
    """Seed of the torch generator the sampled actions come from."""


@dataclass
class EvalCommandArgs(GamesOptions):
    """Arguments of ``lookout eval``: any number of models and baselines, each evaluated with
    its :class:`EvalArgs`, one table at the end."""

    model: list[Path] = option(factory=list)
    """Run folder or model .zip (repeatable)."""
    baseline: list[str] = option(factory=list)
    """A scripted policy the workers offer, e.g. track-search (repeatable)."""
    game_log: list[Path] = option(factory=list)
    """Recorded game (base path of .x3d + .json; repeatable)."""
    extra_overrides: Path | None = option(None)
    """TOML file of simulation overrides played on top of each model's own and of the baselines' preset: other
    games (e.g. [detection] exposure_s = 0.05); recorded in the eval files, which experiment and report never
    take for a run's own."""
    out: Path | None = option(None)
    """Results folder (default out/eval; a run's model always writes into <run>/eval/) or, for one policy, a
    .json file."""
    json: bool = option(False)
    """Print the results as JSON instead of a table."""
    paired: bool = option(False)
    """After the table, the paired comparison (A vs B: per-game differences, mean, 95 % bootstrap interval)
    of every two policies evaluated, A the one given first, models before baselines, runs of one configuration
    as its seeds."""
    paired_out: Path | None = option(None)
    """Also write the paired comparisons as JSON to this file (implies --paired)."""
    resamples: int = option(RESAMPLES)
    """Bootstrap resamples of the paired comparisons."""
    bootstrap_seed: int = option(BOOTSTRAP_SEED)
    """Seed of the paired comparisons' bootstrap."""
    sampled: bool = option(False)
    """Models play actions sampled from their policy's distribution (seeded by --action-seed) instead of its
    mean (the same as --actions sampled); baselines are unaffected."""
    actions: list[str] | None = option(None, type=action_modes, metavar="MODES")
    """How models choose their actions, comma-separated: mean, sampled, or mean,sampled to evaluate each model
    both ways (an eval file and a table row per mode, the sampled one as '<name> (sampled)'; default: mean,
    sampled with --sampled); baselines play once."""
    action_seed: int | None = option(None)
    """With sampled actions: seed of the sampled actions, 0 to 2**64 - 1 (torch's generator, set before the
    first step; default 0)."""


# ----------------------------------------------------------------------------- results
def summarise(games: list[dict], metrics: list[Metric]) -> dict:
    """Mean and (population) std over games of each compared metric, by its key."""

    def mean_std(name: str) -> dict:
        values = np.array([g[name] for g in games], dtype=np.float64)
        return {"mean": float(values.mean()), "std": float(values.std())}

    return {m.key: mean_std(m.name) for m in record_metrics.compared(metrics)}


def game_record(game: int, episode_return: float, length: int, values: dict[str, float], field_coverage: float | None) -> dict:
    """One game's entry of the result: its metric values by name, and its field coverage as
    the env computes it (None: the env counts none)."""
    record = {"game": game, "episode_return": float(episode_return), "length": int(length)}
    record.update({name: float(value) for name, value in values.items()})
    if field_coverage is not None:
        record["field_coverage"] = float(field_coverage)
    return record


@dataclass(frozen=True)
class Coverage:
    """The summed coverage counts of an evaluation's games (``rows x cols``) and their scale."""

    counts: np.ndarray
    cells_per_m: float

    def record(self) -> dict:
        return {"cells_per_m": self.cells_per_m, "rows": int(self.counts.shape[0]), "cols": int(self.counts.shape[1]), "counts": self.counts.astype(int).tolist()}


def result_document(
    args: EvalArgs, policy: dict, preset: str, overrides: dict, played: "PlayedGames", wall_s: float
) -> dict:
    """The JSON document of one evaluated policy (format :data:`EVAL_FORMAT`); ``overrides``
    is the env override table the games were played with (:func:`env_overrides`)."""
    from lookout.commands.provenance import provenance
    from lookout.version import __version__

    games = sorted(played.games, key=lambda g: g["game"])
    metrics = record_metrics.evaluation_metrics(played.env_metrics, played.coverage is not None)
    return {
        "format": EVAL_FORMAT,
        "policy": policy,
        "preset": preset,
        "profile": args.profile,
        "seed": args.seed,
        "episodes": len(games),
        "game_logs": [str(p) for p in args.game_logs],
        "env_overrides": overrides,
        "eval_overrides": args.extra_overrides,
        "metrics": [m.as_record() for m in metrics],
        "summary": summarise(games, metrics),
        "games": games,
        "coverage": None if played.coverage is None else played.coverage.record(),
        "wall_s": wall_s,
        "lookout_version": __version__,
        "provenance": provenance(),
    }


def markdown_table(results: list[dict]) -> str:
    """One row per result: every compared metric the results share but the return, the
    headline ones as mean ± std over games, the others as the mean."""
    shown = [
        m for m in record_metrics.compared(record_metrics.common([record_metrics.record_metrics(r, "a result") for r in results]))
        if m != record_metrics.EPISODE_RETURN
    ]
    lines = [
        "| policy | preset | profile | games | " + " | ".join(m.label for m in shown) + " |",
        "|---|---|---|---|" + "---|" * len(shown),
    ]
    for r in results:
        s = r["summary"]
        cells = [f"{s[m.key]['mean']:.3f} ± {s[m.key]['std']:.3f}" if m.headline else f"{s[m.key]['mean']:.3f}" for m in shown]
        lines.append(f"| {policy_label(r['policy'])} | {r['preset']} | {r['profile']} | {r['episodes']} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def result_name(result: dict) -> str:
    """``<policy>__<preset>__<profile>__seed<S>[__logs][__ov<H>][__sampled<A>].json``: one file
    per evaluation (``H`` the start of the SHA-256 of its ``--extra-overrides`` text, ``A`` the
    action seed of a sampled one)."""
    logs = "__logs" if result["game_logs"] else ""
    extra = result.get("eval_overrides")
    overridden = f"__ov{hashlib.sha256(extra.encode()).hexdigest()[:8]}" if extra else ""
    policy = result["policy"]
    sampled = f"__sampled{policy['action_seed']}" if policy_actions(policy) == SAMPLED_ACTIONS else ""
    return f"{policy['name']}__{result['preset']}__{result['profile']}__seed{result['seed']}{logs}{overridden}{sampled}.json"


def policy_label(policy: dict) -> str:
    """The policy's name in tables, ``(sampled)`` after a model that played sampled actions."""
    return policy["name"] + (" (sampled)" if policy_actions(policy) == SAMPLED_ACTIONS else "")


def result_path(result: dict, out: Path | None) -> Path:
    """Where a result goes: a model of a run folder into ``<run>/eval/``; anything else into
    ``out`` (a folder, default ``out/eval``); ``out`` ending in ``.json`` is the file itself."""
    if out is not None and out.suffix == ".json":
        return out
    run = result["policy"].get("run")
    folder = Path(run) / "eval" if run else (out or Path("out") / "eval")
    return folder / result_name(result)


@dataclass(frozen=True)
class PlayedGames:
    """What one policy's games gave: their records, the env's metrics (as its workers name
    them) and the summed coverage (None for an env that counts none)."""

    games: list[dict]
    env_metrics: list[Metric]
    coverage: Coverage | None


# ----------------------------------------------------------------------------- configuration
def env_overrides(base: str | None, game_logs: list[Path], extra: str | None = None, evaluation: str = "") -> dict:
    """The run's own overrides (TOML or YAML text), then ``extra`` (TOML) over them, then the
    ``evaluation`` overrides the workers advertise (TOML), plus the game logs."""
    table: dict[str, Any] = {}
    if base:
        try:
            table = tomllib.loads(base)
        except tomllib.TOMLDecodeError:
            import yaml

            table = yaml.safe_load(base) or {}
    if extra:
        merge_tables(table, tomllib.loads(extra))
    if evaluation:
        merge_tables(table, tomllib.loads(evaluation))
    if game_logs:
        table.setdefault("motion", {})["game_logs"] = [str(p.resolve()) for p in game_logs]
    return table


def merge_tables(into: dict, over: dict) -> None:
    """Sets every key of ``over`` in ``into``, descending into tables both hold."""
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(into.get(key), dict):
            merge_tables(into[key], value)
        else:
            into[key] = value


#: Tables an ``--extra-overrides`` file may not set: the policy's spaces (a model could not play
#: them) and what the evaluation itself sets (the workers' evaluation overrides, ``--game-log``).
FIXED_OVERRIDE_KEYS = {"observation": "the observation a model was trained on", "action": "the action space a model was trained on", "metrics": "the evaluation's own coverage counting"}


def read_overrides_file(path: Path | None) -> str | None:
    """The TOML text of an ``--extra-overrides`` file (None for none, or for a file that sets
    nothing); :class:`EvaluationError` naming the file and the key when it cannot be read, is
    not TOML, or sets what an evaluation must not change (:data:`FIXED_OVERRIDE_KEYS`, the game
    logs, a ``motion`` that is not a table). The worker validates the rest."""
    if path is None:
        return None
    where = f"--extra-overrides {path}"
    try:
        text = path.read_text()
        table = tomllib.loads(text)
    except OSError as err:
        raise EvaluationError(f"{where}: cannot read it ({err.strerror or err})") from None
    except UnicodeDecodeError:
        raise EvaluationError(f"{where} is not UTF-8 text") from None
    except tomllib.TOMLDecodeError as err:
        raise EvaluationError(f"{where} is not valid TOML: {err}") from None
    for key in table:
        if key in FIXED_OVERRIDE_KEYS:
            raise EvaluationError(f"{where} sets [{key}], {FIXED_OVERRIDE_KEYS[key]}: an evaluation cannot change it")
    if not isinstance(table.get("motion", {}), dict):
        raise EvaluationError(f"{where}: motion must be a table ([motion]), got {table['motion']!r}")
    if "game_logs" in table.get("motion", {}):
        raise EvaluationError(f"{where} sets motion.game_logs: give recorded games with --game-log")
    return text if table else None


def game_log_dirs(game_logs: list[Path]) -> list[str]:
    """Worker flags allowing the directories of the given game logs."""
    dirs = sorted({str(p.resolve().parent) for p in game_logs})
    return [flag for d in dirs for flag in ("--game-log-dir", d)]


def game_log_files(path: Path) -> list[Path]:
    """The ``.x3d`` and ``.json`` of the game log at ``path`` (a base path or either file)."""
    base = path.with_suffix("") if path.suffix in (".x3d", ".json") else path
    return [Path(f"{base}{suffix}") for suffix in (".x3d", ".json")]


def check_game_logs(game_logs: list[Path]) -> None:
    """Every game log has its ``.x3d`` and ``.json`` next to each other."""
    for path in game_logs:
        missing = [str(f) for f in game_log_files(path) if not f.is_file()]
        if missing:
            raise EvaluationError(f"game log {path}: missing {', '.join(missing)} (give the base path of <name>.x3d + <name>.json)")


def load_run(model: Path) -> tuple[Path, Path | None, dict]:
    """``(model zip, run folder or None, run.json args)`` for a run folder or a model file."""
    if model.is_dir():
        zip_path, run_dir = model / "model.zip", model
    else:
        zip_path, run_dir = model, model.parent if (model.parent / "run.json").is_file() else None
    if not zip_path.is_file():
        raise EvaluationError(f"no trained model at {zip_path} (train one with `lookout train`, or give a model .zip)")
    record = json.loads((run_dir / "run.json").read_text()) if run_dir else {}
    return zip_path, run_dir, record.get("args", {})


# ----------------------------------------------------------------------------- workers
def offering_workers(transport, preset: str, timeout_s: float) -> list:
    """Workers of our protocol version offering ``preset`` (any, for an empty one), polled for
    up to ``timeout_s``."""
    from lookout import wire

    deadline = time.monotonic() + timeout_s
    while True:
        infos = [a for a in transport.worker_infos(1.0) if isinstance(a, wire.WorkerInfo)]
        usable = [w for w in infos if w.protocol_version == wire.PROTOCOL_VERSION and (not preset or preset in w.presets)]
        if usable or time.monotonic() >= deadline:
            return usable
        time.sleep(0.1)


def one_advertised(workers: list, what: str, value) -> Any:
    """The one value of ``value(worker)`` the workers advertise, or an error naming them all."""
    values = sorted({value(w) for w in workers})
    if len(values) != 1:
        raise EvaluationError(f"the workers advertise different {what} ({'; '.join(map(repr, values))}): run one kind of worker")
    return values[0]


def evaluation_overrides(args: EvalArgs, namespace: str, connect: list[str], preset: str) -> str:
    """The overrides the workers offering ``preset`` advertise for evaluations."""
    from lookout.client.transport import Transport, make_config
    from lookout.client.vec_env import default_learner_id
    from lookout.wire.errors import NoWorkersFound

    transport = Transport(namespace, args.learner_id or default_learner_id(), make_config(args.zenoh_config, connect or None))
    try:
        workers = offering_workers(transport, preset, args.discover_timeout_s)
    finally:
        transport.close()
    if not workers:
        raise NoWorkersFound(namespace, args.discover_timeout_s)
    return one_advertised(workers, "evaluation overrides", lambda w: w.evaluation_overrides)


def evaluation_workers(args: EvalArgs):
    """The workers one evaluation plays on: ``(local workers to stop or None, namespace,
    endpoints)``. With game logs (and no ``--connect``) a private local worker allowed to read
    their directories; else the namespace's workers, or local ones when none answers."""
    from lookout.client.local_workers import LocalWorkers, workers_or_local

    if args.game_logs and not args.connect:
        workers = LocalWorkers(count=1, namespace=f"eval-{uuid.uuid4().hex[:8]}", extra_args=game_log_dirs(args.game_logs)).start()
        return workers, workers.namespace, workers.endpoints
    workers, connect = workers_or_local(args.namespace, args.connect, args.zenoh_config, args.local_workers, args.discover_timeout_s)
    return workers, args.namespace, connect


# ----------------------------------------------------------------------------- models
def evaluate_model(args: EvalArgs) -> dict:
    """Plays the games with the run's policy (of the run's ``--algo``; its mean, or sampled
    actions with ``args.sampled``) and returns the result."""
    from lookout.client.vec_env import ZenohVecEnv
    from lookout.commands.algos import algo
    from lookout.commands.provenance import policy_sha256

    zip_path, run_dir, run_args = load_run(args.model)
    preset = args.env or run_args.get("env")
    if not preset:
        raise EvaluationError(f"{zip_path} has no run.json next to it naming its preset: pass --env")
    log.info(">> [eval] %s: %d games of %s (%s profile, seed %d)", zip_path, args.episodes, preset, args.profile or "default", args.seed)
    started = time.perf_counter()
    workers, namespace, connect = evaluation_workers(args)
    try:
        evaluation = evaluation_overrides(args, namespace, connect, preset)
        overrides = env_overrides(run_args.get("env_overrides"), args.game_logs, args.extra_overrides, evaluation)
        # No rebalancing: a moved env would report the coverage of its new session, not its game's.
        kwargs = dict(
            env=preset, seed=args.seed, env_overrides=overrides, profile=args.profile or "", rebalance=False,
            namespace=namespace, connect=connect or None, multicast=False if workers else None,
        )
        venv = ZenohVecEnv(
            args.episodes, zenoh_config=args.zenoh_config, discover_timeout_s=args.discover_timeout_s,
            learner_id=args.learner_id, **kwargs,
        )
        try:
            algorithm = algo(run_args.get("algo") or "ppo")
            model = algorithm.load_class().load(zip_path, device=args.device)
            if args.sampled:
                check_samples_a_gaussian(model, algorithm, zip_path)
            played = play_first_episodes(venv, model, args.action_seed if args.sampled else None)
            args = dataclasses.replace(args, profile=venv.env_spec.profile)
        finally:
            venv.close()
    finally:
        if workers is not None:
            workers.stop()
    policy = {
        "kind": "model", "name": run_dir.name if run_dir else zip_path.stem, "path": str(zip_path), "run": str(run_dir) if run_dir else None,
        "actions": SAMPLED_ACTIONS if args.sampled else MEAN_ACTIONS, "action_seed": args.action_seed if args.sampled else None,
        "weights_sha256": policy_sha256(model.policy),
    }
    return result_document(args, policy, preset, overrides, played, time.perf_counter() - started)


def check_samples_a_gaussian(model, algorithm, zip_path: Path) -> None:
    """Refuses ``--sampled`` for a policy whose noise is not a state-independent Gaussian (gSDE,
    SAC, TD3, TQC): the rule ``lookout export`` records as ``lookout.action_std``, so what Python
    samples is what ``lookout-deploy`` can sample."""
    from lookout.commands.algos import action_std

    if action_std(model, algorithm) is None:
        raise EvaluationError(
            f"{zip_path}: cannot play sampled actions of a {algorithm.name} policy: it has no state-independent Gaussian "
            "(gSDE or an off-policy algorithm), so lookout-deploy could not sample it either; evaluate its mean"
        )


def play_first_episodes(venv, model, action_seed: int | None = None) -> PlayedGames:
    """Steps every env until its first episode has ended; the games and summed coverage.
    The policy plays its mean, or, with an ``action_seed``, actions sampled from its
    distribution after seeding torch's generator with it. A recurrent policy's state is
    carried between steps and reset at episode starts."""
    import torch

    from lookout.client.infos import EPISODE, METRICS, WORKER_LOST

    if action_seed is not None:
        torch.manual_seed(action_seed)

    n = venv.num_envs
    games: dict[int, dict] = {}
    coverage: Coverage | None = None
    counts_coverage = True
    obs = venv.reset()
    state, starts = None, np.ones(n, bool)
    steps = 0
    progress = ProgressLog("eval", n * venv.env_spec.episode_steps, "env steps", lambda: f"{len(games)} of {n} games ended")
    while len(games) < n:
        steps += 1
        progress.update(steps * n)
        actions, state = model.predict(obs, state=state, episode_start=starts, deterministic=action_seed is None)
        obs, _, dones, infos = venv.step(actions)
        starts = dones
        ended = [i for i in np.flatnonzero(dones).tolist() if i not in games]
        lost = [i for i in ended if infos[i].get(WORKER_LOST)]
        if lost:
            raise EvaluationError(f"a worker was lost during the evaluation: games {lost} were cut short; evaluate again")
        finished = finished_coverage(venv, ended) if counts_coverage and ended else None
        counts_coverage = counts_coverage and (finished is not None or not ended)
        for k, i in enumerate(ended):
            episode = infos[i][EPISODE]
            if finished is None:
                games[i] = game_record(i, episode["r"], episode["l"], infos[i][METRICS], None)
                continue
            counts, field_coverage = finished[k]
            games[i] = game_record(i, episode["r"], episode["l"], infos[i][METRICS], field_coverage)
            coverage = counts if coverage is None else Coverage(coverage.counts + counts.counts, coverage.cells_per_m)
    progress.finish()
    return PlayedGames(list(games.values()), record_metrics.from_wire(venv.env_spec.metrics), coverage if counts_coverage else None)


def finished_coverage(venv, indices: list[int]) -> list[tuple[Coverage, float]] | None:
    """The coverage of the episode 0 each env just finished, ``(its counts, field coverage)``;
    None for an env without a ``coverage`` attribute (it counts none)."""
    try:
        values = venv.get_attr("coverage", indices=indices)
    except AttributeError:
        return None
    out = []
    for i, value in zip(indices, values, strict=True):
        if not value or value["episode_index"] != 0:
            raise EvaluationError(f"env {i} reports no coverage counts for its first episode: {value!r}")
        counts = np.asarray(value["counts"], dtype=np.int64).reshape(value["rows"], value["cols"])
        out.append((Coverage(counts, float(value["cells_per_m"])), value["field_coverage"]))
    return out


# ----------------------------------------------------------------------------- baselines
def evaluate_baseline(args: EvalArgs) -> dict:
    """Plays the games with a baseline on the workers of the namespace (or local ones)."""
    started = time.perf_counter()
    workers, namespace, connect = evaluation_workers(args)
    try:
        games = BaselineGames(args, args.env or "", namespace, connect)
        played = games.play()
    finally:
        if workers is not None:
            workers.stop()
    args = dataclasses.replace(args, profile=games.profile)
    return result_document(args, {"kind": "baseline", "name": args.baseline}, games.preset, games.overrides, played, time.perf_counter() - started)


class BaselineGames:
    """The games of one baseline evaluation, spread over the workers by their cores, in
    requests of at most :data:`GAMES_PER_REQUEST` games; a request whose worker fails is
    retried on another."""

    def __init__(self, args: EvalArgs, preset: str, namespace: str, connect: list[str]) -> None:
        self.args, self.preset = args, preset
        self.namespace, self.connect = namespace, connect
        self.profile = ""
        self.overrides: dict = {}
        self._played: tuple[str, str] | None = None

    def play(self) -> PlayedGames:
        """The games, played with ``--env`` (or the env's default preset for its scripted
        policies) in ``--profile`` (or the workers' default) with the workers' evaluation
        overrides; ``preset``, ``profile`` and ``overrides`` then name what was played, as the
        workers' replies say."""
        from lookout.client.overrides import to_toml
        from lookout.client.transport import Transport, make_config
        from lookout.client.vec_env import default_learner_id
        from lookout.wire.errors import NoWorkersFound

        lid = self.args.learner_id or default_learner_id()
        transport = Transport(self.namespace, lid, make_config(self.args.zenoh_config, self.connect or None))
        try:
            workers = offering_workers(transport, self.preset, self.args.discover_timeout_s)
            if not workers:
                raise NoWorkersFound(self.namespace, self.args.discover_timeout_s)
            workers = self._offering_the_policy(workers)
            self.profile = self._profile(workers)
            evaluation = one_advertised(workers, "evaluation overrides", lambda w: w.evaluation_overrides)
            self.overrides = env_overrides(None, self.args.game_logs, self.args.extra_overrides, evaluation)
            self.overrides_toml = to_toml(self.overrides)
            a = self.args
            log.info(">> [eval] baseline %s: %d games of %s (%s profile, seed %d)", a.baseline, a.episodes, self.preset or "the default preset", self.profile, a.seed)
            return self._play_on(transport, workers)
        finally:
            transport.close()

    def _offering_the_policy(self, workers: list) -> list:
        """The workers that advertise the scripted policy, or an error naming the ones they do."""
        offering = [w for w in workers if self.args.baseline in w.scripted_policies]
        if not offering:
            offered = sorted({p for w in workers for p in w.scripted_policies})
            raise EvaluationError(
                f"no worker offers the scripted policy {self.args.baseline!r}{f' for {self.preset}' if self.preset else ''}; "
                f"they offer: {', '.join(offered) or 'none'}"
            )
        return offering

    def _profile(self, workers: list) -> str:
        """``--profile``, one of the profiles the workers list, else their default profile."""
        if self.args.profile:
            offered = one_advertised(workers, "profiles", lambda w: tuple(w.profiles))
            if self.args.profile not in offered:
                raise EvaluationError(f"the workers offer no profile {self.args.profile!r}; they offer: {', '.join(offered) or 'none'}")
            return self.args.profile
        return one_advertised(workers, "default profiles", lambda w: w.default_profile)

    def _play_on(self, transport, workers: list) -> PlayedGames:
        from lookout import wire

        games = list(range(self.args.episodes))
        chunks = [games[k : k + GAMES_PER_REQUEST] for k in range(0, len(games), GAMES_PER_REQUEST)]
        weights = [max(1, w.cores) for w in workers]
        results: list[tuple] = []
        alive = [w.worker_id for w in workers]
        progress = ProgressLog("eval", len(games), "games", lambda: f"{len(alive)} worker(s)")

        def played(reply) -> None:
            if isinstance(reply, wire.EvaluateReply):
                progress.update(progress.done + len(reply.games))

        attempt = 0
        while chunks:
            if not alive:
                raise EvaluationError(f"every worker failed the evaluation requests; {sum(map(len, chunks))} games unplayed")
            plan = [(assign_worker(k, alive, weights), chunk) for k, chunk in enumerate(chunks)]
            requests = [(wid, self._request(chunk, attempt * 1000 + k)) for k, (wid, chunk) in enumerate(plan)]
            replies = transport.control_many(requests, EVALUATE_TIMEOUT_S, played)
            failed = []
            for (wid, chunk), reply in zip(plan, replies, strict=True):
                if isinstance(reply, wire.EvaluateReply):
                    results.extend(self._checked(reply, chunk, wid))
                    self._played_as(reply, wid)
                elif isinstance(reply, wire.ErrorReply):
                    raise EvaluationError(f"worker {wid} refused the evaluation ({reply.code.name}): {reply.message}")
                else:
                    log.warning(">> [eval] worker %s failed %d games (%s); retrying them elsewhere", wid, len(chunk), reply)
                    alive = [a for a in alive if a != wid]
                    failed.append(chunk)
            chunks, attempt = failed, attempt + 1
        progress.finish()
        return self._records(results)

    def _played_as(self, reply, wid: str) -> None:
        """Takes the preset and profile the first reply played; a later one that differs is an error."""
        played = (reply.preset, reply.profile)
        if self._played is None:
            self._played = played
            self.preset, self.profile = played
        elif played != self._played:
            raise EvaluationError(f"worker {wid} played {played[0]} ({played[1]}), another {self._played[0]} ({self._played[1]}): run one kind of worker")

    def _request(self, games: list[int], request_id: int):
        from lookout import wire

        lid = "eval-" + uuid.uuid4().hex[:8]
        return wire.EvaluateRequest(lid, request_id, self.preset, self.overrides_toml, self.profile, self.args.seed, games, self.args.baseline)

    @staticmethod
    def _checked(reply, chunk: list[int], wid: str) -> list[tuple]:
        """The reply's games, each with the metric names of the reply and its coverage counts
        (a ``rows x cols`` array, None when the env counts none)."""
        games = reply.games
        if [g.game for g in games] != chunk:
            raise EvaluationError(f"worker {wid} answered games {[g.game for g in games]} for {chunk}")
        metrics = record_metrics.from_wire(reply.metrics)
        if not reply.coverage_cells_per_m:
            return [(g, metrics, None) for g in games]
        shape = (reply.coverage_rows, reply.coverage_cols)
        counts = [np.asarray(g.coverage_counts, np.int64) for g in games]
        if any(c.size != shape[0] * shape[1] for c in counts):
            raise EvaluationError(f"worker {wid} sent coverage counts that are not {shape[0]} x {shape[1]}")
        return [(g, metrics, Coverage(c.reshape(shape), float(reply.coverage_cells_per_m))) for g, c in zip(games, counts, strict=True)]

    @staticmethod
    def _records(results: list[tuple]) -> PlayedGames:
        metrics = results[0][1]
        if any(m != metrics for _, m, _ in results):
            raise EvaluationError("the workers name different metrics for the same games: run one kind of worker")
        names = [m.name for m in metrics]
        counted = all(c is not None for _, _, c in results)
        records = [
            game_record(g.game, g.episode_return, g.length, dict(zip(names, g.metrics.tolist(), strict=True)), g.field_coverage if counted else None)
            for g, _, _ in results
        ]
        coverages = [c for _, _, c in results]
        coverage = Coverage(np.sum([c.counts for c in coverages], axis=0), coverages[0].cells_per_m) if counted else None
        return PlayedGames(records, metrics, coverage)


def assign_worker(chunk_index: int, workers: list[str], weights: list[int]) -> str:
    """The worker of the ``chunk_index``-th request: round robin over a list in which each
    worker appears once per core (so a 16-core worker gets 8 times the requests of a 2-core
    one)."""
    slots = [wid for wid, w in zip(workers, weights, strict=False) for _ in range(w)]
    return slots[chunk_index % len(slots)]


# ----------------------------------------------------------------------------- entry points
def evaluate(args: EvalArgs) -> dict:
    """Evaluates one policy (``args.model`` or ``args.baseline``) and returns its result."""
    if (args.model is None) == (args.baseline is None):
        raise EvaluationError("give exactly one of a model (run folder or .zip) and a baseline")
    if args.episodes < 1:
        raise EvaluationError(f"--episodes must be at least 1, got {args.episodes}")
    check_game_logs(args.game_logs)
    if args.model is not None:
        args = dataclasses.replace(args, profile=args.profile or run_profile(args.model))
        result = evaluate_model(args)
    else:
        result = evaluate_baseline(args)
    names = [m["name"] for m in result["metrics"]]
    bad = next(((g["game"], n) for g in result["games"] for n in names if not math.isfinite(g[n])), None)
    if bad is not None:
        raise EvaluationError(f"the evaluation produced a non-finite {bad[1]} in game {bad[0]}")
    return result


def run_profile(model: Path) -> str:
    """The profile a model plays unless told: its run's (empty, the workers' default, for a
    run that recorded none)."""
    return load_run(model)[2].get("profile") or ""


def write_result(result: dict, path: Path) -> Path:
    """Writes one result document; returns its path."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(result, indent=1))
    return path


def run(args: EvalCommandArgs) -> int:
    """Runs ``lookout eval``: every model and baseline given, one table at the end."""
    policies = [("model", m) for m in args.model] + [("baseline", b) for b in args.baseline]
    if not policies:
        raise SystemExit("lookout eval: give --model RUN and/or --baseline NAME")
    from lookout.client.local_workers import workers_or_local

    local = 0 if args.game_log else args.local_workers
    workers, connect = workers_or_local(args.namespace, args.connect, args.zenoh_config, local)
    try:
        return evaluate_all(args, policies, args.namespace, connect)
    finally:
        if workers is not None:
            workers.stop()


def evaluate_all(args: EvalCommandArgs, policies: list[tuple[str, Any]], namespace: str, connect: list[str]) -> int:
    """Evaluates each policy, writes its JSON, prints one table (or the JSON list), then, with
    ``--paired``, the paired comparisons."""
    if args.resamples < 1:
        log.error(">> [eval] --resamples must be at least 1, got %d", args.resamples)
        return 2
    if args.sampled and args.actions is not None:
        log.error(">> [eval] --sampled is --actions sampled: give one of the two")
        return 2
    modes = model_action_modes(args)
    planned = evaluations(policies, modes)
    if args.out is not None and args.out.suffix == ".json" and len(planned) > 1:
        log.error(">> [eval] --out %s names one file, but %d evaluations were asked for: give a folder", args.out, len(planned))
        return 2
    if args.action_seed is not None and SAMPLED_ACTIONS not in modes:
        log.error(">> [eval] --action-seed %d needs --sampled (or sampled in --actions): the action mean draws no noise", args.action_seed)
        return 2
    if args.action_seed is not None and not 0 <= args.action_seed < 2**64:
        log.error(">> [eval] --action-seed must be from 0 to 2**64 - 1, got %d", args.action_seed)
        return 2
    try:
        extra_overrides = read_overrides_file(args.extra_overrides)
    except EvaluationError as err:
        log.error(">> [eval] %s", err)
        return 2
    written: list[tuple[dict, Path]] = []
    for kind, value, sampled in planned:
        eval_args = EvalArgs(
            model=value if kind == "model" else None, baseline=value if kind == "baseline" else None,
            env=args.env, episodes=args.episodes, seed=args.seed, profile=args.profile, game_logs=args.game_log,
            namespace=namespace, connect=connect, zenoh_config=args.zenoh_config, learner_id=args.learner_id,
            local_workers=args.local_workers, device=args.device, sampled=sampled, action_seed=args.action_seed or 0,
            extra_overrides=extra_overrides,
        )
        try:
            result = evaluate(eval_args)
        except EvaluationError as err:
            log.error(">> [eval] %s", err)
            return 2
        out = write_result(result, result_path(result, args.out))
        log.info(">> [eval] %s -> %s (%.1f s)", policy_label(result["policy"]), out, result["wall_s"])
        written.append((result, out))
    results = [result for result, _ in written]
    if not (args.paired or args.paired_out):
        print(json.dumps(results, indent=1) if args.json else markdown_table(results), end="" if not args.json else "\n")
        return 0
    return print_paired(args, written)


def model_action_modes(args: EvalCommandArgs) -> list[str]:
    """The action modes the models play: ``--actions``, else sampled with ``--sampled``, else the mean."""
    if args.actions is not None:
        return list(args.actions)
    return [SAMPLED_ACTIONS if args.sampled else MEAN_ACTIONS]


def evaluations(policies: list[tuple[str, Any]], modes: list[str]) -> list[tuple[str, Any, bool]]:
    """``(kind, model or baseline, sampled)`` of every evaluation to play, in order: each model
    once per action mode, each baseline once (it has no modes)."""
    return [
        (kind, value, mode == SAMPLED_ACTIONS)
        for kind, value in policies
        for mode in (modes if kind == "model" else [MEAN_ACTIONS])
    ]


def print_paired(args: EvalCommandArgs, written: list[tuple[dict, Path]]) -> int:
    """The table and the paired comparisons of the evaluated policies (``--json``: one object
    with both); writes ``--paired-out``; 2 when a pair was refused."""
    from dataclasses import asdict

    from lookout.commands.paired import compare_all, markdown_comparisons

    sides = paired_sides(written)
    comparisons, refused = compare_all(sides, args.resamples, args.bootstrap_seed)
    results = [result for result, _ in written]
    metrics = record_metrics.compared(record_metrics.common([record_metrics.record_metrics(r, "a result") for r in results]))
    baselines = [side.label for side in sides if all(doc["policy"].get("kind") == "baseline" for doc in side.evals)]
    document = {
        "format": PAIRED_FORMAT, "metrics": [m.as_record() for m in metrics], "baselines": baselines,
        "comparisons": [asdict(c) for c in comparisons], "refused": refused,
    }
    if args.paired_out is not None:
        write_result(document, args.paired_out)
        log.info(">> [eval] paired comparisons -> %s", args.paired_out)
    if args.json:
        print(json.dumps({"results": results, "paired": document}, indent=1))
    else:
        print(markdown_table(results) + "\n## Paired comparisons\n\n" + (markdown_comparisons(comparisons, refused) or "Fewer than two policies: nothing to pair."))
    for reason in refused:
        log.error(">> [eval] %s", reason)
    return 2 if refused else 0


def paired_sides(written: list[tuple[dict, Path]]) -> list:
    """The sides to pair, as ``lookout report`` makes them: learned runs grouped into
    configurations (each run one seed) per action mode, those of sampled actions labelled
    ``<label> (sampled)``, then each baseline."""
    from lookout.commands.configurations import actions_labelled, configurations, paired_sides as report_sides
    from lookout.commands.run_evals import Eval, Run

    runs: dict[str | None, list] = {}
    baselines = []
    for result, path in written:
        e = Eval(path, result, path.stat().st_mtime)
        if e.is_baseline:
            baselines.append(e)
        else:
            run = result["policy"].get("run")
            record = load_run_record(Path(run)) if run else {}
            runs.setdefault(e.actions, []).append(Run(Path(run) if run else Path(result["policy"]["name"]), record, e))
    configs = [c for actions, mode_runs in runs.items() for c in actions_labelled(configurations(mode_runs), actions)]
    return report_sides(configs, baselines)


def load_run_record(run_dir: Path) -> dict:
    """A run folder's ``run.json`` (empty when there is none)."""
    path = run_dir / "run.json"
    return json.loads(path.read_text()) if path.is_file() else {}


COMMAND = Command("eval", "evaluate trained policies and baselines on seeded games (the thesis metric)", EvalCommandArgs, run)
