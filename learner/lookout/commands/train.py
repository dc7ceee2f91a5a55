"""``lookout train``: PPO (Stable-Baselines3) on the Rust workers through one ``ZenohVecEnv``.

Reads top to bottom: resolve the PPO preset, find workers (or start local ones), build the
model (or resume one), learn with checkpoints and a timing split, save the model and a run
record. A run folder ``runs/<env>__<preset>__<seed>__<timestamp>/`` holds ``run.json`` (the
full configuration and versions), ``tb/`` (tensorboard), ``checkpoints/`` and ``model.zip``.
"""

from __future__ import annotations

import json
import logging
import platform
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

from stable_baselines3.common.callbacks import BaseCallback, CallbackList, CheckpointCallback

from lookout.client.local_workers import open_vec_env
from lookout.commands.options import Command, ZenohOptions, count, file_text, option
from lookout.commands.ppo_presets import PpoPreset
from lookout.commands.ppo_presets import preset as ppo_preset

log = logging.getLogger(__name__)


@dataclass
class TrainArgs(ZenohOptions):
    """Arguments of ``lookout train``."""

    env: str = option("pattern_base", "simulation preset, e.g. pattern_base, position_demo")
    """Simulation preset, e.g. ``pattern_base`` or ``position_demo``."""
    steps: int = option(5_000_000, "total env steps (5e6 works)", type=count)
    """Total env steps to train for."""
    envs: int | None = option(None, "number of envs (default: the PPO preset's)")
    seed: int = option(0)
    """Run seed: PPO's and the simulation's."""
    preset: str = option("thesis", "PPO hyperparameters", choices=["thesis", "fast"])
    """PPO preset: ``thesis`` (table 5.3) or ``fast`` (wall time on a small CPU)."""
    net_arch: list[int] | None = None
    """Hidden layer sizes of the policy and of the value MLP (default: the preset's 64-64)."""
    profile: str = option("default", "simulation profile", choices=["default", "reference"])
    """Simulation profile: ``default`` (thesis) or ``reference`` (the author's code)."""
    env_overrides: str | None = option(None, "TOML/YAML file of simulation overrides", type=file_text)
    """TOML/YAML text of simulation parameter overrides (on the command line: a file)."""
    local_workers: int = option(1, "local workers to start when none answer (0: never)")
    """Local workers to start when none answers in the namespace (0: never start any)."""
    device: str = option("auto", choices=["auto", "cpu", "cuda"])
    """Torch device: ``auto``, ``cpu`` or ``cuda``."""
    runs_dir: Path = option(Path("runs"))
    """Where run folders go."""
    run_name: str | None = option(None)
    """Run folder name (default ``<env>__<preset>__<seed>__<timestamp>``)."""
    resume: Path | None = option(None, "checkpoint .zip to continue from")
    """A checkpoint (``.zip``) to continue training from."""
    checkpoint_every: int = option(250_000, "env steps between checkpoints", type=count)
    """Save a checkpoint every this many env steps."""
    progress: bool = option(True, "no progress bar")
    """Show a progress bar with steps/s."""
    step_timeout_s: float = option(5.0)
    """A worker that does not answer a step within this is dropped."""
    discover_timeout_s: float = 3.0
    """How long to look for workers in the namespace before starting local ones, s."""


class TimingCallback(BaseCallback):
    """Logs rollout (collection) time and update (gradient) time separately, per iteration and
    in total, as ``time/rollout_s``, ``time/update_s`` and ``time/rollout_fraction``."""

    def __init__(self) -> None:
        super().__init__()
        self.rollout_s = 0.0
        self.update_s = 0.0
        self._rollout_start: float | None = None
        self._update_start: float | None = None

    def _on_rollout_start(self) -> None:
        now = time.perf_counter()
        if self._update_start is not None:
            self.update_s += now - self._update_start
        self._rollout_start = now

    def _on_rollout_end(self) -> None:
        now = time.perf_counter()
        self.rollout_s += now - self._rollout_start
        self._update_start = now
        total = self.rollout_s + self.update_s
        self.logger.record("time/rollout_s", self.rollout_s)
        self.logger.record("time/update_s", self.update_s)
        self.logger.record("time/rollout_fraction", self.rollout_s / total if total else 1.0)

    def _on_step(self) -> bool:
        return True

    def _on_training_end(self) -> None:
        if self._update_start is not None:
            self.update_s += time.perf_counter() - self._update_start
            self._update_start = None

    def summary(self) -> dict:
        """Totals for the run record."""
        total = self.rollout_s + self.update_s
        return {
            "rollout_s": self.rollout_s,
            "update_s": self.update_s,
            "rollout_fraction": self.rollout_s / total if total else None,
        }


def resolved_ppo(args: TrainArgs) -> PpoPreset:
    """The PPO preset with the run's own network size."""
    ppo = ppo_preset(args.preset)
    return replace(ppo, net_arch=tuple(args.net_arch)) if args.net_arch else ppo


def run_name(args: TrainArgs) -> str:
    """``<env>__<preset>__<seed>__<timestamp>`` unless given."""
    return args.run_name or f"{args.env}__{args.preset}__{args.seed}__{time.strftime('%Y%m%d-%H%M%S')}"


def versions() -> dict:
    """Versions of everything that shapes a run."""
    import gymnasium
    import numpy
    import stable_baselines3
    import torch
    import zenoh

    from lookout.version import __version__
    from lookout.wire.codec import PROTOCOL_VERSION

    return {
        "lookout": __version__,
        "protocol": PROTOCOL_VERSION,
        "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__,
        "gymnasium": gymnasium.__version__,
        "numpy": numpy.__version__,
        "eclipse_zenoh": getattr(zenoh, "__version__", "unknown"),
        "python": platform.python_version(),
        "host": platform.node(),
    }


def build_model(args: TrainArgs, venv, run_dir: Path):
    """A new PPO model, or the one in ``args.resume`` attached to ``venv``."""
    from gymnasium import spaces
    from stable_baselines3 import PPO

    if args.resume is not None:
        return PPO.load(args.resume, env=venv, device=args.device, tensorboard_log=str(run_dir / "tb"))
    policy = "MultiInputPolicy" if isinstance(venv.observation_space, spaces.Dict) else "MlpPolicy"
    return PPO(
        policy,
        venv,
        seed=args.seed,
        device=args.device,
        tensorboard_log=str(run_dir / "tb"),
        verbose=0,
        **resolved_ppo(args).ppo_kwargs(),
    )


def write_record(run_dir: Path, args: TrainArgs, venv, timing: TimingCallback | None, extra: dict) -> None:
    """``run.json``: arguments, PPO preset, env spec, versions, timings."""
    record = {
        "args": {k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(args).items()},
        "ppo": resolved_ppo(args).record(),
        "env_spec": asdict(venv.spec),
        "versions": versions(),
        "timing": timing.summary() if timing else None,
        **extra,
    }
    (run_dir / "run.json").write_text(json.dumps(record, indent=2, default=str))


def train(args: TrainArgs) -> Path:
    """Trains and returns the run folder."""
    num_envs = args.envs or ppo_preset(args.preset).num_envs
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
        profile=args.profile,
        discover_timeout_s=args.discover_timeout_s,
    )
    try:
        model = build_model(args, venv, run_dir)
        timing = TimingCallback()
        write_record(run_dir, args, venv, None, {"status": "running"})
        checkpoints = CheckpointCallback(
            save_freq=max(1, args.checkpoint_every // num_envs),
            save_path=str(run_dir / "checkpoints"),
            name_prefix="ppo",
        )
        started = time.perf_counter()
        model.learn(
            total_timesteps=args.steps,
            callback=CallbackList([timing, checkpoints]),
            progress_bar=args.progress,
            reset_num_timesteps=args.resume is None,
            tb_log_name="ppo",
        )
        wall_s = time.perf_counter() - started
        model.save(run_dir / "model.zip")
        steps_done = model.num_timesteps
        write_record(
            run_dir,
            args,
            venv,
            timing,
            {"status": "done", "wall_s": wall_s, "num_timesteps": steps_done, "env_steps_per_s": steps_done / wall_s},
        )
        log.info(">> [train] done: %s (%.0f s, rollout %.0f%%)", run_dir, wall_s, 100 * (timing.summary()["rollout_fraction"] or 0))
        return run_dir
    finally:
        venv.close()
        if workers is not None:
            workers.stop()


def run(args: TrainArgs) -> int:
    """``lookout train``: trains and prints the run folder."""
    print(train(args))
    return 0


COMMAND = Command("train", "train a head policy with PPO on the workers", TrainArgs, run)
