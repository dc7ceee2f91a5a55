"""Run folders and eval JSON files, sorted out by content: the inputs of ``lookout report``,
and the runs whose configurations ``lookout eval --paired`` pairs.

A positional input is a run folder (it holds ``run.json``, made by ``lookout train``), an eval
file (JSON with ``"format": "lookout.eval/2"``, made by ``lookout eval``), or a folder holding
either at any depth (``runs/``, ``out/eval/``). Each learned run gets one eval: among its
``<run>/eval/*.json`` and the given eval files that name it, the one matching the requested
eval seed, profile and action mode (:class:`Wanted`: a model's mean unless ``--sampled``), the
newest (by modification time) when several match. Model evals whose
run is not among the inputs are looked up through their ``policy.run`` path; baseline evals
stand on their own.

Nothing here raises on one bad input: each is recorded as :class:`Skipped` with the reason.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path

from lookout.commands import metrics as record_metrics
from lookout.commands.eval_file import EVAL_FORMAT, MEAN_ACTIONS, SAMPLED_ACTIONS, policy_actions

RUN_RECORD = "run.json"


@dataclass
class Eval:
    """One ``lookout eval`` result file."""

    path: Path
    data: dict
    mtime_s: float

    @property
    def policy(self) -> dict:
        return self.data["policy"]

    @property
    def is_baseline(self) -> bool:
        return self.policy.get("kind") == "baseline"

    @property
    def actions(self) -> str | None:
        """How the model chose its actions (``mean`` or ``sampled``; None for a baseline)."""
        return policy_actions(self.policy)


@dataclass(frozen=True)
class Wanted:
    """Which eval of a run the report uses: of this eval seed and profile (None: any), and
    of this action mode (a model's mean, or its sampled actions)."""

    seed: int | None = None
    profile: str | None = None
    actions: str | None = MEAN_ACTIONS
    """A model's action mode; None for baselines, which have none."""
    also: tuple[str, ...] = ()
    """The other action modes the report uses (``--actions mean,sampled``): a run's evals of
    those need no hint that another flag would use them."""

    def matches(self, e: Eval) -> bool:
        """Whether the report uses ``e`` for its run (never one played with ``--extra-overrides``:
        those are other games)."""
        if e.data.get("eval_overrides"):
            return False
        same_profile = self.profile is None or e.data.get("profile", "") == self.profile
        return (self.seed is None or e.data.get("seed") == self.seed) and same_profile and e.actions == self.actions

    def describe(self) -> str:
        parts = ([f"seed {self.seed}"] if self.seed is not None else []) + ([f"profile {self.profile}"] if self.profile is not None else [])
        return " and ".join(parts + ([f"{self.actions} actions"] if self.actions else [])) or "any seed and profile"

    def eval_flags(self) -> str:
        """The ``lookout eval`` flags that make such an eval."""
        return (
            (f" --seed {self.seed}" if self.seed is not None else "")
            + (f" --profile {self.profile}" if self.profile is not None else "")
            + (" --sampled" if self.actions == SAMPLED_ACTIONS else "")
        )


@dataclass
class Run:
    """One learned policy: its ``lookout train`` run folder, the folder's ``run.json`` (empty
    when only the policy's eval file is at hand), and the eval chosen for it."""

    path: Path
    record: dict
    eval: Eval

    @property
    def name(self) -> str:
        return self.path.name

    @property
    def preset(self) -> str:
        return self.record.get("args", {}).get("env") or self.eval.data["preset"]

    @property
    def ppo_preset(self) -> str:
        return self.record.get("args", {}).get("preset") or self.record.get("ppo", {}).get("name") or "?"

    @property
    def seed(self) -> int | None:
        return self.record.get("args", {}).get("seed")

    @property
    def profile(self) -> str:
        return self.record.get("args", {}).get("profile") or self.eval.data.get("profile", "")

    @property
    def net_arch(self) -> str:
        """Hidden layer sizes of the policy, e.g. ``64-64`` (``?`` without a run record)."""
        sizes = self.record.get("ppo", {}).get("net_arch")
        return "-".join(str(size) for size in sizes) if sizes else "?"

    @property
    def env_overrides(self) -> str:
        """The simulation overrides the run trained with (its record's TOML text, else the eval's
        override table as JSON; ``""`` for none): another reward is another configuration."""
        recorded = self.record.get("args", {}).get("env_overrides")
        if recorded:
            return recorded.strip()
        played = self.eval.data.get("env_overrides")
        return json.dumps(played, sort_keys=True) if played and not self.record else ""

    @property
    def config_name(self) -> str:
        """The run folder's name without a ``__seed<n>`` suffix: the grid config's name for the
        cells of ``lookout experiment``."""
        return re.sub(r"__seed\d+$", "", self.name)


@dataclass
class Skipped:
    """An input left out of the report, and why."""

    input: str
    reason: str


@dataclass
class Inputs:
    """Everything the report is made of."""

    runs: list[Run] = field(default_factory=list)
    baselines: list[Eval] = field(default_factory=list)
    skipped: list[Skipped] = field(default_factory=list)


def read_eval(path: Path) -> Eval:
    """Reads an eval file; ``ValueError`` naming the problem if it is not one."""
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ValueError(f"not readable as JSON ({err})") from err
    found = data.get("format") if isinstance(data, dict) else None
    if found != EVAL_FORMAT:
        raise ValueError(f"not a lookout eval file: its format is {found!r}, expected {EVAL_FORMAT!r} (made by `lookout eval`)")
    problems = shape_problems(data)
    if problems:
        raise ValueError(f"eval file of the wrong shape: {'; '.join(problems)}")
    return Eval(path, data, path.stat().st_mtime)


def shape_problems(data: dict) -> list[str]:
    """What the report needs of an eval file and ``data`` lacks."""
    missing = [key for key in ("policy", "preset", "summary", "games", "coverage") if key not in data]
    if missing:
        return [f"no {key}" for key in missing]
    try:
        compared = record_metrics.compared(record_metrics.record_metrics(data, "it"))
    except record_metrics.MetricsMissing as err:
        return [str(err)]
    problems = [] if {"kind", "name"} <= set(data["policy"]) else ["policy without kind and name"]
    problems += [f"summary.{m.key} is not {{mean, std}}" for m in compared if not {"mean", "std"} <= set(data["summary"].get(m.key) or {})]
    problems += [f"a game without {m.name}" for m in compared if not all(m.name in game for game in data["games"])]
    problems += [] if data["games"] else ["no games"]
    coverage = data["coverage"]
    if coverage is not None:
        problems += [f"coverage without {key}" for key in ("cells_per_m", "rows", "cols", "counts") if key not in coverage]
    policy = data["policy"]
    if policy.get("actions", MEAN_ACTIONS) not in (MEAN_ACTIONS, SAMPLED_ACTIONS):
        problems.append(f"policy.actions is {policy.get('actions')!r}, not {MEAN_ACTIONS!r} or {SAMPLED_ACTIONS!r}")
    seed = policy.get("action_seed")
    if seed is not None and not (isinstance(seed, int) and not isinstance(seed, bool) and 0 <= seed < 2**64):
        problems.append(f"policy.action_seed is {seed!r}, not an integer from 0 to 2**64 - 1")
    return problems


def read_run_record(run_dir: Path) -> dict:
    """A run folder's ``run.json``; ``ValueError`` naming the problem if unreadable."""
    try:
        record = json.loads((run_dir / RUN_RECORD).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ValueError(f"{RUN_RECORD} is not readable ({err})") from err
    if not isinstance(record, dict) or "args" not in record:
        raise ValueError(f"{RUN_RECORD} has no 'args': not written by `lookout train`")
    return record


def collect(paths: list[Path], wanted: Wanted = Wanted()) -> Inputs:
    """Sorts ``paths`` into runs (each with its chosen eval) and baseline evals."""
    inputs = Inputs()
    run_dirs: dict[Path, None] = {}
    eval_files: dict[Path, bool] = {}  # path -> given explicitly (not found by a folder scan)
    for path in paths:
        if not path.exists():
            inputs.skipped.append(Skipped(str(path), "does not exist"))
        elif path.is_file():
            eval_files[path.resolve()] = True
        elif (path / RUN_RECORD).is_file():
            run_dirs[path.resolve()] = None
        else:
            found_runs, found_evals = scan_folder(path)
            if not found_runs and not found_evals:
                inputs.skipped.append(Skipped(str(path), f"holds no run folder ({RUN_RECORD}) and no JSON file"))
            run_dirs.update(dict.fromkeys(found_runs))
            for found in found_evals:
                eval_files.setdefault(found, False)
    evals = read_evals(eval_files, inputs.skipped)
    inputs.baselines = sorted(wanted_baselines([e for e in evals if e.is_baseline], wanted, inputs.skipped), key=baseline_sort_key)
    inputs.runs = attach_evals(list(run_dirs), [e for e in evals if not e.is_baseline], wanted, inputs.skipped)
    return inputs


def wanted_baselines(baselines: list[Eval], wanted: Wanted, skipped: list[Skipped]) -> list[Eval]:
    """The baseline evals of ``wanted``'s seed and profile played on the plain games; the
    others are recorded as skipped (one played with ``--extra-overrides`` is of other games)."""
    kept = []
    of_baselines = Wanted(wanted.seed, wanted.profile, actions=None)
    for e in baselines:
        if e.data.get("eval_overrides"):
            skipped.append(Skipped(str(e.path), "played with `lookout eval --extra-overrides` (other games): not a baseline of these runs"))
        elif not of_baselines.matches(e):
            skipped.append(Skipped(str(e.path), f"a baseline eval without {of_baselines.describe()}"))
        else:
            kept.append(e)
    return kept


def baseline_sort_key(e: Eval) -> tuple:
    return (e.policy.get("name", ""), e.data["preset"])


def scan_folder(folder: Path) -> tuple[list[Path], list[Path]]:
    """Run folders and JSON files under ``folder``; a run folder is not descended into."""
    runs, jsons = [], []
    for child in sorted(folder.iterdir()):
        if child.is_dir() and (child / RUN_RECORD).is_file():
            runs.append(child.resolve())
        elif child.is_dir():
            sub_runs, sub_jsons = scan_folder(child)
            runs += sub_runs
            jsons += sub_jsons
        elif child.suffix == ".json":
            jsons.append(child.resolve())
    return runs, jsons


def read_evals(files: dict[Path, bool], skipped: list[Skipped]) -> list[Eval]:
    """The eval files among ``files``; the others are recorded as skipped."""
    evals = []
    for path, explicit in files.items():
        try:
            evals.append(read_eval(path))
        except ValueError as err:
            skipped.append(Skipped(str(path), str(err) if explicit else f"found in a folder, {err}"))
    return evals


def attach_evals(run_dirs: list[Path], model_evals: list[Eval], wanted: Wanted, skipped: list[Skipped]) -> list[Run]:
    """One :class:`Run` per run folder with an eval: the given ones, those the model evals
    point at, and one per policy whose run folder is not found."""
    given_names = {run_dir.name for run_dir in run_dirs}
    located_dirs: list[Path] = []
    orphans: dict[str, list[Eval]] = {}
    for e in model_evals:
        if run_name_of(e) in given_names:
            continue
        located = locate_run(e)
        if located is None:
            orphans.setdefault(run_name_of(e), []).append(e)
        elif located not in located_dirs:
            located_dirs.append(located)
    runs = [make_run(run_dir, model_evals, wanted, skipped) for run_dir in run_dirs + located_dirs]
    return [run for run in runs if run is not None] + orphan_runs(orphans, wanted, skipped)


def run_name_of(e: Eval) -> str:
    """The run folder name a model eval belongs to."""
    run = e.policy.get("run")
    return Path(run).name if run else e.policy.get("name", e.path.stem)


def locate_run(e: Eval) -> Path | None:
    """The run folder of a model eval: its ``policy.run`` as given (relative to the working
    directory) or relative to a folder above the eval file."""
    run = e.policy.get("run")
    if not run:
        return None
    for base in [Path.cwd(), *e.path.parents]:
        candidate = base / run
        if (candidate / RUN_RECORD).is_file():
            return candidate.resolve()
    return None


def make_run(run_dir: Path, model_evals: list[Eval], wanted: Wanted, skipped: list[Skipped]) -> Run | None:
    """The run with its chosen eval, or None (recorded as skipped)."""
    try:
        record = read_run_record(run_dir)
    except ValueError as err:
        skipped.append(Skipped(str(run_dir), str(err)))
        return None
    own = []
    for path in sorted((run_dir / "eval").glob("*.json")):
        try:
            own.append(read_eval(path))
        except ValueError as err:
            skipped.append(Skipped(str(path), str(err)))
    candidates = [e for e in own if not e.is_baseline] + [e for e in model_evals if run_name_of(e) == run_dir.name]
    if not candidates:
        skipped.append(Skipped(str(run_dir), f"run without an eval: make one with `lookout eval --model {run_dir}`"))
        return None
    chosen = choose_eval(candidates, wanted)
    if chosen is None:
        skipped.append(Skipped(str(run_dir), f"no eval with {wanted.describe()}{what_it_has(candidates, wanted)}: make one with `lookout eval --model {run_dir}{wanted.eval_flags()}`"))
        return None
    return Run(run_dir, record, chosen)


def orphan_runs(by_name: dict[str, list[Eval]], wanted: Wanted, skipped: list[Skipped]) -> list[Run]:
    """Model evals whose run folder is not at hand: one run per policy, without a run record."""
    runs = []
    for name, candidates in by_name.items():
        chosen = choose_eval(candidates, wanted)
        if chosen is None:
            skipped.append(Skipped(str(candidates[0].path), f"no eval of {name} with {wanted.describe()}"))
        else:
            runs.append(Run(Path(chosen.policy.get("run") or name), {}, chosen))
    return runs


def what_it_has(candidates: list[Eval], wanted: Wanted) -> str:
    """Why the run's evals do not match, when one would with another action mode or without
    ``--extra-overrides``: ``" (it has sampled evals: pass --sampled)"`` and the like."""
    plain = [e for e in candidates if not e.data.get("eval_overrides")]
    other_modes = {e.actions for e in plain if Wanted(wanted.seed, wanted.profile, e.actions).matches(e)} - {wanted.actions, *wanted.also}
    if SAMPLED_ACTIONS in other_modes:
        return " (it has sampled evals: pass --sampled)"
    if MEAN_ACTIONS in other_modes:
        return " (it has mean evals: leave out --sampled)"
    if len(plain) < len(candidates):
        return " (its other evals were played with --extra-overrides: other games)"
    return ""


def choose_eval(candidates: list[Eval], wanted: Wanted) -> Eval | None:
    """The newest candidate that ``wanted`` matches."""
    matching = [e for e in candidates if wanted.matches(e)]
    return max(matching, key=lambda e: e.mtime_s) if matching else None
