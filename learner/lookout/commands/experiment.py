"""``lookout experiment GRID.toml``: a grid of configurations x seeds, trained and evaluated
cell by cell on the workers of the namespace, resumable.

A grid file (six ship in ``lookout/commands/grids/`` and run by name, ``lookout experiment thesis``:
the thesis grid at the thesis' PPO and budget and at the fast preset's (``thesis_fast``), the CNN
study, the network-size study, the earlier runs of ``docs/results.md``, and issue 14's recipe)::

    name = "thesis"            # the grid's folder under --out (default runs/grids)
    ppo = "thesis"             # PPO preset of every cell (a config may override it)
    steps = 5_000_000          # env steps per cell
    seeds = [0, 1, 2]
    profile = "thesis"
    eval_episodes = 10         # games of the evaluation after training (0: none)
    eval_seed = 1000000
    eval_actions = ["mean"]    # how the models choose actions in the evaluation: their mean,
                               # "sampled" from their policy (`lookout eval --sampled`, action
                               # seed 0), or ["mean", "sampled"]: both, one eval file each
    torch_threads = 1          # optional: torch's CPU threads (--torch-threads)
    torch_capability = "avx2"  # optional: torch's kernel width (--torch-capability)

    [[config]]
    name = "position_demo"     # the cell's folder is <name>__seed<seed>
    env = "position_demo"      # simulation preset
    net_arch = [255, 255]      # optional: hidden layers of both MLPs
    env_overrides = "episode_steps = 100"   # optional TOML over the preset
    ppo = "fast"               # optional

Each cell is a run folder ``<out>/<grid>/<config>__seed<seed>/`` as ``lookout train`` writes
it, plus its evaluation in ``eval/``. Resuming: a cell whose ``run.json`` says ``done`` is not
trained again; a cell cut short continues from its newest checkpoint to the cell's step
budget; a trained cell without its evaluation is evaluated, in each of ``eval_actions`` it has
no eval of (so a cell evaluated by its mean gets its sampled eval when the grid asks for both).
So a killed grid run loses at most the steps since the last checkpoint.

Pinned: with ``torch_threads`` and ``torch_capability`` (every shipped grid has 1 and
``avx2``) every cell trains on that many torch threads and that width of torch's kernels
(:mod:`lookout.commands.torch_pin`), not the widest the host has; ``--torch-threads`` /
``--torch-capability`` on the command line win over the grid's.
"""

from __future__ import annotations

import json
import logging
import re
import time
import tomllib
import unicodedata
from dataclasses import dataclass, replace
from pathlib import Path

from lookout.commands.eval_file import MEAN_ACTIONS, SAMPLED_ACTIONS, action_modes_problem
from lookout.commands.options import Command, LearnerOptions, option
from lookout.commands.torch_pin import TorchPinError, apply_pins

log = logging.getLogger(__name__)

GRID_KEYS = {
    "name", "ppo", "steps", "seeds", "profile", "eval_episodes", "eval_seed", "eval_actions", "config", "envs", "checkpoint_every",
    "torch_threads", "torch_capability",
}
CONFIG_KEYS = {"name", "env", "net_arch", "env_overrides", "ppo", "steps"}
CHECKPOINT_STEPS = re.compile(r"ppo_(\d+)_steps\.zip$")


class GridError(ValueError):
    """A grid file that cannot be run; the message names the file and the key."""


def segment_problem(name: object) -> str | None:
    """Why ``name`` cannot be one folder name under ``--out`` (None when it can): it must be a
    non-empty string without ``/``, ``\\``, ``..`` or control characters, not starting with
    ``.``. Grid and config names are folder names, and a grid file may come from anyone."""
    if not isinstance(name, str):
        return f"must be a string, got {type(name).__name__}"
    if not name:
        return "must not be empty"
    if "/" in name or "\\" in name:
        return "must not contain '/' or '\\'"
    if ".." in name:
        return "must not contain '..'"
    if name.startswith("."):
        return "must not start with '.'"
    if any(unicodedata.category(ch) in ("Cc", "Cf", "Zl", "Zp") for ch in name):
        return "must not contain control characters"
    return None


@dataclass(frozen=True)
class Cell:
    """One configuration with one seed."""

    config: str
    env: str
    seed: int
    ppo: str
    steps: int
    net_arch: list[int] | None = None
    env_overrides: str | None = None

    @property
    def name(self) -> str:
        return f"{self.config}__seed{self.seed}"


@dataclass
class Grid:
    """A parsed grid file."""

    name: str
    cells: list[Cell]
    profile: str = ""
    eval_episodes: int = 10
    eval_seed: int = 1_000_000
    #: The action modes each cell's model is evaluated in (``mean``, ``sampled``).
    eval_actions: tuple[str, ...] = (MEAN_ACTIONS,)
    envs: int | None = None
    checkpoint_every: int = 250_000
    #: torch's CPU threads in every cell (None: torch's default).
    torch_threads: int | None = None
    #: The width of torch's kernels in every cell (None: the host's widest).
    torch_capability: str | None = None


#: The grid files that ship with the package (``lookout experiment thesis``).
SHIPPED_GRIDS = Path(__file__).with_name("grids")


def grid_file(name_or_path: Path) -> Path:
    """A grid file by path, or by the name of a shipped grid (``thesis``, ``cnn``, ...)."""
    if name_or_path.exists() or name_or_path.suffix or segment_problem(str(name_or_path)) is not None:
        return name_or_path
    shipped = SHIPPED_GRIDS / f"{name_or_path}.toml"
    if shipped.is_file():
        return shipped
    names = ", ".join(sorted(p.stem for p in SHIPPED_GRIDS.glob("*.toml")))
    raise GridError(f"no grid file {name_or_path} and no shipped grid of that name (shipped: {names})")


def load_grid(path: Path) -> Grid:
    """Parses and checks a grid file; errors name the file and the offending key."""
    from lookout.commands.evaluate import DEFAULT_EVAL_SEED
    from lookout.commands.ppo_presets import PRESETS

    try:
        table = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise GridError(f"no grid file {path}") from None
    except tomllib.TOMLDecodeError as err:
        raise GridError(f"{path} is not valid TOML: {err}") from None
    if "eval_sampled" in table:
        raise GridError(
            f"{path}: eval_sampled is replaced by eval_actions: write eval_actions = [\"sampled\"] for sampled actions, "
            '["mean"] for the mean, or ["mean", "sampled"] for both'
        )
    unknown = set(table) - GRID_KEYS
    if unknown:
        raise GridError(f"{path}: unknown key(s) {', '.join(sorted(unknown))}; grid keys are {', '.join(sorted(GRID_KEYS))}")
    configs = table.get("config") or []
    if not configs:
        raise GridError(f"{path}: no [[config]] tables")
    seeds = table.get("seeds", [0])
    if not seeds or not all(isinstance(s, int) and s >= 0 for s in seeds):
        raise GridError(f"{path}: seeds must be a list of non-negative integers, got {seeds!r}")
    cells = []
    for k, cfg in enumerate(configs):
        where = f"{path}: config #{k + 1}"
        unknown = set(cfg) - CONFIG_KEYS
        if unknown:
            raise GridError(f"{where}: unknown key(s) {', '.join(sorted(unknown))}; config keys are {', '.join(sorted(CONFIG_KEYS))}")
        if "env" not in cfg:
            raise GridError(f"{where}: needs env = \"<preset>\"")
        ppo = cfg.get("ppo", table.get("ppo", "thesis"))
        if ppo not in PRESETS:
            raise GridError(f"{where}: unknown ppo preset {ppo!r}; available: {', '.join(PRESETS)}")
        name = cfg.get("name", cfg["env"])
        problem = segment_problem(name)
        if problem is not None:
            raise GridError(f"{where}: config name {name!r} {problem} (it names the cells' folders)")
        if not re.fullmatch(r"[A-Za-z0-9_.-]+", name):
            raise GridError(f"{where}: config name {name!r} must be letters, digits, '_', '-' or '.'")
        steps = int(cfg.get("steps", table.get("steps", 5_000_000)))
        for seed in seeds:
            cells.append(Cell(name, cfg["env"], seed, ppo, steps, cfg.get("net_arch"), cfg.get("env_overrides")))
    names = [c.name for c in cells]
    if len(set(names)) != len(names):
        raise GridError(f"{path}: two configs share a name; give each a distinct name")
    eval_actions = table.get("eval_actions", [MEAN_ACTIONS])
    problem = action_modes_problem(eval_actions)
    if problem is not None:
        raise GridError(f"{path}: eval_actions {problem}")
    torch_threads, torch_capability = grid_pin(path, table)
    grid_name = table.get("name", path.stem)
    problem = segment_problem(grid_name)
    if problem is not None:
        raise GridError(f"{path}: grid name {grid_name!r} {problem} (it names the grid's folder under --out)")
    return Grid(
        name=grid_name, cells=cells, profile=table.get("profile", ""),
        eval_episodes=int(table.get("eval_episodes", 10)), eval_seed=int(table.get("eval_seed", DEFAULT_EVAL_SEED)), eval_actions=tuple(eval_actions),
        envs=table.get("envs"), checkpoint_every=int(table.get("checkpoint_every", 250_000)),
        torch_threads=torch_threads, torch_capability=torch_capability,
    )


def grid_pin(path: Path, table: dict) -> tuple[int | None, str | None]:
    """The grid's ``torch_threads`` and ``torch_capability``, checked."""
    from lookout.commands.torch_pin import CAPABILITIES

    threads, capability = table.get("torch_threads"), table.get("torch_capability")
    if threads is not None and (not isinstance(threads, int) or isinstance(threads, bool) or threads < 1):
        raise GridError(f"{path}: torch_threads must be a whole number of at least 1, got {threads!r}")
    if capability is not None and capability not in CAPABILITIES:
        raise GridError(f"{path}: torch_capability must be one of {', '.join(CAPABILITIES)}, got {capability!r}")
    return threads, capability


# ----------------------------------------------------------------------------- cell state
def run_status(run_dir: Path) -> str | None:
    """``done``, ``running`` (or cut short) or None (never started)."""
    record = run_dir / "run.json"
    if not record.is_file():
        return None
    try:
        return json.loads(record.read_text()).get("status")
    except json.JSONDecodeError:
        return "running"


def newest_checkpoint(run_dir: Path) -> tuple[Path, int] | None:
    """The checkpoint with the most steps and its step count."""
    found = []
    for path in (run_dir / "checkpoints").glob("ppo_*_steps.zip"):
        match = CHECKPOINT_STEPS.search(path.name)
        if match:
            found.append((int(match.group(1)), path))
    if not found:
        return None
    steps, path = max(found)
    return path, steps


def evaluated(run_dir: Path, grid: Grid, actions: str) -> bool:
    """Whether the run has an evaluation of the grid's profile and eval seed in this action mode."""
    from lookout.commands.eval_file import policy_actions

    for path in (run_dir / "eval").glob("*.json"):
        try:
            result = json.loads(path.read_text())
        except json.JSONDecodeError:
            continue
        same_games = (result.get("profile"), result.get("seed"), result.get("game_logs"), result.get("eval_overrides")) == (
            grid.profile, grid.eval_seed, [], None,
        )
        if same_games and policy_actions(result.get("policy", {})) == actions:
            return True
    return False


# ----------------------------------------------------------------------------- running
@dataclass
class ExperimentArgs(LearnerOptions):
    """Arguments of ``lookout experiment``."""

    grid: Path = option(positional=True)
    """Grid file (TOML) or a shipped grid: thesis, thesis_fast, cnn, network, results, recipe."""
    out: Path = option(Path("runs/grids"))
    """Folder of the grids' run folders."""
    only: list[str] = option(factory=list)
    """Run only cells whose name contains this (repeatable)."""
    local_workers: int = option(1)
    """Local workers to start when none answer (0: never)."""
    device: str = option("auto", choices=["auto", "cpu", "cuda"])
    """Torch device of the training runs."""
    progress: bool = option(True)
    """Show progress bars on a terminal (a log gets a progress line every 10 s either way)."""
    profile: str | None = option(None)
    """The env's profile for every cell (default: the grid's `profile`, the workers' default when it names
    none)."""


def train_cell(cell: Cell, grid: Grid, run_dir: Path, args: ExperimentArgs) -> None:
    """Trains a cell to its step budget, continuing from its newest checkpoint if any."""
    from lookout.commands.train import TrainArgs, train

    resume, steps = None, cell.steps
    checkpoint = newest_checkpoint(run_dir)
    if checkpoint is not None:
        resume, done = checkpoint
        steps = max(0, cell.steps - done)
        log.info(">> [experiment] %s: continuing from %s (%d of %d steps)", cell.name, resume.name, done, cell.steps)
    train(TrainArgs(
        env=cell.env, steps=steps, envs=grid.envs, seed=cell.seed, preset=cell.ppo, net_arch=cell.net_arch,
        profile=grid.profile, env_overrides=cell.env_overrides, namespace=args.namespace, connect=args.connect,
        zenoh_config=args.zenoh_config, learner_id=args.learner_id, local_workers=args.local_workers, device=args.device,
        runs_dir=run_dir.parent, run_name=run_dir.name, resume=resume, checkpoint_every=grid.checkpoint_every,
        progress=args.progress, torch_threads=args.torch_threads, torch_capability=args.torch_capability,
    ))


def evaluate_cell(grid: Grid, run_dir: Path, args: ExperimentArgs, actions: list[str]) -> None:
    """Evaluates the cell's model in each of ``actions``, an eval file each."""
    from lookout.commands.evaluate import EvalArgs, evaluate, result_path, write_result

    for mode in actions:
        result = evaluate(EvalArgs(
            model=run_dir, episodes=grid.eval_episodes, seed=grid.eval_seed, profile=grid.profile, sampled=mode == SAMPLED_ACTIONS,
            namespace=args.namespace, connect=args.connect, zenoh_config=args.zenoh_config, learner_id=args.learner_id,
            local_workers=args.local_workers,
        ))
        write_result(result, result_path(result, None))


def run_grid(args: ExperimentArgs) -> Path:
    """Runs every unfinished cell of the grid; returns the grid's folder."""
    path = grid_file(args.grid)
    grid = load_grid(path)
    if args.profile is not None:
        # Its own folder: the grid's runs under another profile are other runs.
        grid = replace(grid, name=f"{grid.name}__{args.profile}", profile=args.profile)
    grid_dir = args.out / grid.name
    grid_dir.mkdir(parents=True, exist_ok=True)
    (grid_dir / "grid.toml").write_text(path.read_text())
    cells = [c for c in grid.cells if not args.only or any(s in c.name for s in args.only)]
    started = time.perf_counter()
    for k, cell in enumerate(cells, 1):
        run_dir = grid_dir / cell.name
        status = run_status(run_dir)
        prefix = f">> [experiment] {grid.name} cell {k}/{len(cells)} {cell.name}"
        if status == "done":
            log.info("%s: trained", prefix)
        else:
            log.info("%s: training %s (%s preset, %d steps)%s", prefix, cell.env, cell.ppo, cell.steps, " again" if status else "")
            train_cell(cell, grid, run_dir, args)
        missing = [mode for mode in grid.eval_actions if not evaluated(run_dir, grid, mode)] if grid.eval_episodes > 0 else []
        if missing:
            log.info("%s: evaluating on %d games (%s actions)", prefix, grid.eval_episodes, " and ".join(missing))
            evaluate_cell(grid, run_dir, args, missing)
    log.info(">> [experiment] %s: %d cells done in %.0f s -> %s", grid.name, len(cells), time.perf_counter() - started, grid_dir)
    return grid_dir


def pinned(args: ExperimentArgs, grid: Grid) -> ExperimentArgs:
    """``args`` with the grid's torch pins where the command line set none, applied to this
    process (:func:`lookout.commands.torch_pin.apply_pins`; :class:`TorchPinError` naming the grid
    when the CPU cannot run its kernels)."""
    threads = args.torch_threads if args.torch_threads is not None else grid.torch_threads
    capability = args.torch_capability if args.torch_capability is not None else grid.torch_capability
    try:
        apply_pins(threads, capability)
    except TorchPinError as err:
        source = "the command line's" if args.torch_capability is not None else f"grid {grid.name!r} pins torch_capability = {capability!r};"
        raise TorchPinError(f"{source} {err}") from None
    return replace(args, torch_threads=threads, torch_capability=capability)


def run(args: ExperimentArgs) -> int:
    """Runs ``lookout experiment`` on the namespace's workers, or on local ones started once
    for the whole grid when none answers, pinned as the grid or the command line says."""
    from lookout.client.local_workers import workers_or_local

    try:
        args = pinned(args, load_grid(grid_file(args.grid)))
    except (GridError, TorchPinError) as err:
        log.error(">> [experiment] %s", err)
        return 2
    workers, connect = workers_or_local(args.namespace, args.connect, args.zenoh_config, args.local_workers)
    try:
        grid_dir = run_grid(replace(args, connect=connect))
    finally:
        if workers is not None:
            workers.stop()
    print(grid_dir)
    return 0


COMMAND = Command("experiment", "train and evaluate a grid of configurations x seeds (resumable)", ExperimentArgs, run)
