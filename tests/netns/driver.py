"""The learner of the namespace tests: SB3 PPO over a ``ZenohVecEnv`` in Zenoh client mode.

Runs inside the learner namespace (``ip netns exec``) and talks to the test only through
files: it appends JSON lines to ``--events`` (``workers`` whenever the set of workers with a
liveliness token changes, ``placement`` whenever the workers hosting envs change, ``lost`` when
envs come back flagged ``lookout.worker_lost``, ``progress`` about four times a second) and, when ``--stop`` exists or ``--max-seconds`` passed, writes ``--result``.
Times are wall-clock seconds (``time.time()``), comparable with the test's on one machine.
"""

from __future__ import annotations

import argparse
import json
import time
from collections import Counter
from pathlib import Path
from typing import Any

from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback

from lookout import ZenohVecEnv
from lookout.client.transport import Transport, make_config
from lookout import wire

PROGRESS_EVERY_S = 0.25


def client_config() -> dict[str, Any]:
    return {"mode": "client", "scouting": {"multicast": {"enabled": False}}}


def wait_for_workers(namespace: str, connect: list[str], count: int, timeout_s: float) -> None:
    """Waits until ``count`` workers answer the info query, so placement sees them all."""
    probe = Transport(namespace, "netns-probe", make_config(client_config(), connect))
    try:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if sum(isinstance(i, wire.WorkerInfo) for i in probe.worker_infos(1.0)) >= count:
                return
            time.sleep(0.1)
        raise SystemExit(f"fewer than {count} workers answered within {timeout_s} s")
    finally:
        probe.close()


class Recorder(BaseCallback):
    """Writes the events of the module docs; stops training on the stop file or the deadline."""

    def __init__(self, env: ZenohVecEnv, events: Path, stop: Path, max_seconds: float) -> None:
        super().__init__()
        self.env_ = env
        self.out = events.open("a", buffering=1)
        self.stop = stop
        self.deadline = time.monotonic() + max_seconds
        self.lost_env_steps = 0
        self.placement: dict[str, int] = {}
        self.alive: list[str] = []
        self.last_step_t = time.time()
        self.last_progress = 0.0

    def emit(self, event: str, **fields: Any) -> None:
        self.out.write(json.dumps({"event": event, "t": time.time(), "steps": self.num_timesteps, **fields}) + "\n")

    def _on_step(self) -> bool:
        now = time.time()
        lost = [i for i, info in enumerate(self.locals["infos"]) if info.get("lookout.worker_lost")]
        if lost:
            self.lost_env_steps += len(lost)
            self.emit("lost", envs=lost, step_s=round(now - self.last_step_t, 3))
        alive = sorted(self.env_.transport.alive())
        if alive != self.alive:
            self.alive = alive
            self.emit("workers", alive=alive)
        hosted = dict(Counter(w for w, idx in self.env_.placement() for _ in idx))
        if hosted != self.placement:
            self.placement = hosted
            self.emit("placement", placement=hosted, sessions=dict(Counter(w for w, _ in self.env_.placement())))
        if now - self.last_progress >= PROGRESS_EVERY_S:
            self.last_progress = now
            self.emit("progress")
        self.last_step_t = time.time()
        return not self.stop.exists() and time.monotonic() < self.deadline


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--namespace", required=True)
    p.add_argument("--connect", required=True)
    p.add_argument("--events", type=Path, required=True)
    p.add_argument("--stop", type=Path, required=True)
    p.add_argument("--result", type=Path, required=True)
    p.add_argument("--envs", type=int, default=8)
    p.add_argument("--episode-steps", type=int, default=50)
    p.add_argument("--workers", type=int, default=2, help="wait for this many workers before opening")
    p.add_argument("--max-seconds", type=float, default=60.0)
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args()

    wait_for_workers(a.namespace, [a.connect], a.workers, timeout_s=20.0)
    env = ZenohVecEnv(
        a.envs, "pattern_base", seed=a.seed, namespace=a.namespace, zenoh_config=client_config(), connect=[a.connect],
        env_overrides={"episode_steps": a.episode_steps}, step_timeout_s=5.0, capacity_wait_s=20.0,
    )
    recorder = Recorder(env, a.events, a.stop, a.max_seconds)
    try:
        model = PPO("MlpPolicy", env, n_steps=32, batch_size=128, n_epochs=1, seed=a.seed, device="cpu")
        model.learn(10**9, callback=recorder)
        infos = [i for i in env.transport.worker_infos(2.0) if isinstance(i, wire.WorkerInfo)]
        result = {
            "env_steps": model.num_timesteps,
            "lost_env_steps": recorder.lost_env_steps,
            "moved_envs": env.moved_envs,
            "placement": env.placement(),
            "episodes": len(model.ep_info_buffer),
            "workers": {i.worker_id: {"sessions": i.sessions, "free_slots": i.free_slots, "capacity": i.capacity} for i in infos},
        }
    finally:
        env.close()
    a.result.write_text(json.dumps(result))


if __name__ == "__main__":
    main()
