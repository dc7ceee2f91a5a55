"""``lookout train``: PPO (or another SB3 / sb3-contrib algorithm, ``--algo``) on the Rust
workers through one ``ZenohVecEnv``.

Reads top to bottom: resolve the hyperparameters (the PPO preset, or an rl-zoo3-format file:
:mod:`lookout.commands.algos`), find workers (or start local ones), build the model (or resume
one), learn with checkpoints and a timing split, save the model and a run record. A run folder
``runs/<env>__<preset or algo>__<seed>__<timestamp>/`` holds ``run.json`` (the full
configuration, where it ran: :mod:`lookout.commands.provenance`, and the SHA-256 of the trained
weights, ``weights_sha256``), ``tb/`` (tensorboard), ``checkpoints/`` (``<algo>_<steps>_steps.zip``,
and for off-policy algorithms the replay buffer beside each) and ``model.zip``.
"""

from __future__ import annotations

import json
import logging
import sys
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

from stable_baselines3.common.callbacks import BaseCallback, CallbackList, CheckpointCallback

from lookout import wire
from lookout.client.infos import EPISODE, METRICS
from lookout.client.local_workers import open_vec_env
from lookout.client.sim_presets import gym_id
from lookout.commands.algos import ALGOS, AlgoError, Hyperparams, algo, algo_of_record, hyperparams
from lookout.commands.runs import RunError, resolve_checkpoint
from lookout.commands.timing import TimingCallback
from lookout.commands.options import Command, LearnerOptions, count, file_text, option
from lookout.commands.ppo_presets import PRESETS, PpoPreset
from lookout.commands.ppo_presets import preset as ppo_preset
from lookout.commands.progress import ProgressLog, episodes_summary, on_terminal
from lookout.commands.provenance import policy_sha256, provenance

log = logging.getLogger(__name__)


@dataclass
class TrainArgs(LearnerOptions):
    """Arguments of ``lookout train``."""

    env: str = option("pattern_base")
    """Simulation preset, e.g. pattern_base, position_demo."""
    steps: int = option(5_000_000, type=count)
    """Total env steps (5e6 works)."""
    envs: int | None = option(None)
    """Number of envs (default: the PPO preset's, or the hyperparameter file's n_envs)."""
    seed: int = option(0)
    """Run seed: PPO's and the simulation's."""
    preset: str = option("thesis", choices=list(PRESETS))
    """PPO hyperparameters: thesis (table 5.3) or fast (wall time on a small CPU)."""
    algo: str = option("ppo", choices=list(ALGOS))
    """Learning algorithm (rl-zoo3's names; ppo_lstm is RecurrentPPO)."""
    hyperparams: Path | None = option(None)
    """rl-zoo3-format YAML of hyperparameters (default: lookout/zoo/<algo>.yml; ppo: --preset)."""
    net_arch: list[int] | None = None
    """Hidden layer sizes of the policy and of the value MLP (default: the preset's 64-64; PPO presets only)."""
    profile: str | None = option(None)
    """The env's profile, one the workers list (default, ``None``: the one they advertise); the
    run records the one used."""
    env_overrides: str | None = option(None, type=file_text)
    """TOML/YAML file of simulation overrides."""
    local_workers: int = option(1)
    """Local workers to start when none answer (0: never)."""
    device: str = option("auto", choices=["auto", "cpu", "cuda"])
    """Torch device: ``auto``, ``cpu`` or ``cuda``."""
    runs_dir: Path = option(Path("runs"))
    """Where run folders go."""
    run_name: str | None = option(None)
    """Run folder name (default ``<env>__<preset or algo>__<seed>__<timestamp>``)."""
    resume: Path | None = option(None)
    """Checkpoint .zip (or run folder) to continue from, of the same --algo."""
    checkpoint_every: int = option(250_000, type=count)
    """Env steps between checkpoints."""
    progress: bool = option(True)
    """Show a progress bar with steps/s on a terminal (a log, file or pipe gets a progress line
    every 10 s either way)."""
    step_timeout_s: float = option(5.0)
    """A worker that does not answer a step within this is dropped."""
    discover_timeout_s: float = 3.0
    """How long to look for workers in the namespace before starting local ones, s."""


class ProgressLogCallback(BaseCallback):
    """A progress line every few seconds (:mod:`lookout.commands.progress`) where no bar
    redraws: env steps, rate, ETA, the workers in use, the latest episodes' return and metrics."""

    def __init__(self, venv, total_steps: int) -> None:
        super().__init__()
        self.venv, self.total_steps = venv, total_steps
        self.returns: list[float] = []
        self.metrics: list[dict] = []

    def _on_training_start(self) -> None:
        self.log = ProgressLog("train", self.total_steps, "env steps", self._extras)

    def _on_step(self) -> bool:
        for info in self.locals.get("infos", ()):
            if EPISODE in info:
                self.returns.append(info[EPISODE]["r"])
                self.metrics.append(info.get(METRICS, {}))
        self.log.update(self.num_timesteps)
        return True

    def _on_training_end(self) -> None:
        self.log.finish()

    def _extras(self) -> str:
        workers = len({worker for worker, _ in self.venv.placement()})
        text = f"{workers} worker(s), {self.venv.num_envs} envs; " + episodes_summary(self.returns, self.metrics)
        self.returns, self.metrics = [], []
        return text



def uses_ppo_preset(args: TrainArgs) -> bool:
    """PPO without a hyperparameter file trains with the PPO preset (``--preset``)."""
    return args.algo == "ppo" and args.hyperparams is None


def resolved_hyperparams(args: TrainArgs) -> Hyperparams | None:
    """The rl-zoo3 entry of the run's algorithm and env, or None for a PPO preset run."""
    if uses_ppo_preset(args):
        return None
    if args.net_arch:
        raise AlgoError("--net-arch sizes the PPO presets; with --algo or --hyperparams set policy_kwargs in the file")
    return hyperparams(args.algo, gym_id(args.env), args.hyperparams)


def resolved_ppo(args: TrainArgs) -> PpoPreset:
    """The PPO preset with the run's own network size."""
    ppo = ppo_preset(args.preset)
    return replace(ppo, net_arch=tuple(args.net_arch)) if args.net_arch else ppo


def run_name(args: TrainArgs) -> str:
    """``<env>__<preset or algo>__<seed>__<timestamp>`` unless given."""
    label = args.preset if uses_ppo_preset(args) else args.algo
    return args.run_name or f"{args.env}__{label}__{args.seed}__{time.strftime('%Y%m%d-%H%M%S')}"


def replay_buffer_path(checkpoint: Path, algo_name: str) -> Path:
    """Where the replay buffer of an off-policy checkpoint lies: ``replay_buffer.pkl`` beside
    ``model.zip``, ``<algo>_replay_buffer_<n>_steps.pkl`` beside ``<algo>_<n>_steps.zip``."""
    if checkpoint.name == "model.zip":
        return checkpoint.with_name("replay_buffer.pkl")
    return checkpoint.with_name(checkpoint.name.replace(f"{algo_name}_", f"{algo_name}_replay_buffer_", 1)).with_suffix(".pkl")


def build_model(args: TrainArgs, venv, run_dir: Path, hp: Hyperparams | None):
    """A new model of ``args.algo``, or the one in ``args.resume`` attached to ``venv``."""
    from gymnasium import spaces

    algorithm = algo(args.algo)
    cls = algorithm.load_class()
    if args.resume is not None:
        checkpoint, record = resolve_checkpoint(args.resume)
        trained = algo_of_record(record).name if record else args.algo
        if trained != args.algo:
            raise AlgoError(f"--resume {args.resume} was trained with --algo {trained}; pass --algo {trained}")
        model = cls.load(checkpoint, env=venv, device=args.device, tensorboard_log=str(run_dir / "tb"))
        if algorithm.off_policy:
            buffer = replay_buffer_path(checkpoint, args.algo)
            if buffer.is_file():
                model.load_replay_buffer(buffer)
            else:
                log.warning(">> [train] %s has no replay buffer beside it (%s): resuming with an empty one", checkpoint, buffer.name)
        return model
    common = dict(seed=args.seed, device=args.device, tensorboard_log=str(run_dir / "tb"), verbose=0)
    if hp is not None:
        return cls(hp.policy, venv, **common, **hp.algo_kwargs(venv.action_space.shape[0]))
    policy = "MultiInputPolicy" if isinstance(venv.observation_space, spaces.Dict) else "MlpPolicy"
    return cls(policy, venv, **common, **resolved_ppo(args).ppo_kwargs())


def write_record(run_dir: Path, args: TrainArgs, venv, hp: Hyperparams | None, timing: TimingCallback | None, origin: dict, extra: dict) -> None:
    """``run.json``: arguments, PPO preset or rl-zoo3 hyperparameters, env spec, provenance
    (``origin``: commit, command, machine and torch's kernels, versions, taken when the training
    started: :mod:`lookout.commands.provenance`), timings."""
    hyper = {"ppo": resolved_ppo(args).record()} if hp is None else {"hyperparams": {"source": hp.source, **hp.entry}}
    record = {
        "args": {k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(args).items()},
        **hyper,
        "env_spec": wire.spec_record(venv.env_spec),
        "provenance": origin,
        "timing": timing.summary() if timing else None,
        **extra,
    }
    (run_dir / "run.json").write_text(json.dumps(record, indent=2, default=str))


def train(args: TrainArgs) -> Path:
    """Trains and returns the run folder."""
    hp = resolved_hyperparams(args)
    num_envs = args.envs or (ppo_preset(args.preset).num_envs if hp is None else hp.n_envs or 1)
    run_dir = args.runs_dir / run_name(args)
    (run_dir / "checkpoints").mkdir(parents=True, exist_ok=True)
    venv, workers = open_vec_env(
        num_envs,
        local_workers=args.local_workers,
        zenoh_config=args.zenoh_config,
        connect=args.connect or None,
        env=args.env,
        seed=args.seed,
        namespace=args.namespace,
        step_timeout_s=args.step_timeout_s,
        env_overrides=args.env_overrides,
        profile=args.profile or "",
        discover_timeout_s=args.discover_timeout_s,
        learner_id=args.learner_id,
    )
    args = replace(args, profile=venv.env_spec.profile)
    try:
        model = build_model(args, venv, run_dir, hp)
        off_policy = algo(args.algo).off_policy
        timing = TimingCallback()
        # The code as it was when the training started (a commit landing during it is not its code).
        origin = provenance()
        write_record(run_dir, args, venv, hp, None, origin, {"status": "running"})
        checkpoints = CheckpointCallback(
            save_freq=max(1, args.checkpoint_every // num_envs),
            save_path=str(run_dir / "checkpoints"),
            name_prefix=args.algo,
            save_replay_buffer=off_policy,
        )
        started = time.perf_counter()
        bar = args.progress and on_terminal()
        callbacks = [timing, checkpoints] + ([] if bar else [ProgressLogCallback(venv, args.steps)])
        model.learn(
            total_timesteps=args.steps,
            callback=CallbackList(callbacks),
            progress_bar=bar,
            reset_num_timesteps=args.resume is None,
            tb_log_name=args.algo,
        )
        wall_s = time.perf_counter() - started
        model.save(run_dir / "model.zip")
        if off_policy:
            model.save_replay_buffer(replay_buffer_path(run_dir / "model.zip", args.algo))
        steps_done = model.num_timesteps
        write_record(
            run_dir,
            args,
            venv,
            hp,
            timing,
            origin,
            {
                "status": "done", "wall_s": wall_s, "num_timesteps": steps_done, "env_steps_per_s": steps_done / wall_s,
                "weights_sha256": policy_sha256(model.policy),
            },
        )
        log.info(">> [train] done: %s (%.0f s, rollout %.0f%%)", run_dir, wall_s, 100 * (timing.summary()["rollout_fraction"] or 0))
        return run_dir
    finally:
        venv.close()
        if workers is not None:
            workers.stop()


def run(args: TrainArgs) -> int:
    """``lookout train``: trains and prints the run folder; 2 on hyperparameters it cannot use."""
    try:
        print(train(args))
    except (AlgoError, RunError) as err:
        print(f">> [train] error: {err}", file=sys.stderr)
        return 2
    return 0


COMMAND = Command("train", "train a policy with PPO (or --algo) on the workers", TrainArgs, run)
