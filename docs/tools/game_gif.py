"""Renders one minute of a `game`-profile game (SPEC section 12.2) to ``docs/game.gif``.

The agent's head follows a small track-and-search rule written here on the observation (look
towards the world model's ball while its confidence is at least 0.5, else sweep the pan), so
the picture shows what the camera sees while the robots play. The frames are the worker's
top-down renderer (``ZenohVecEnv.get_images``); the GIF plays in game time.

    .venv/bin/python docs/tools/game_gif.py [--seconds 60] [--seed 3] [--out docs/game.gif]

Needs ``target/release/lookout-worker`` (``make build``); starts a private local worker.
"""

from __future__ import annotations

import argparse
import math
import uuid
from pathlib import Path

import numpy as np

from lookout.client.local_workers import LocalWorkers
from lookout.client.vec_env import ZenohVecEnv
from lookout.commands.report.figures import episode_gif

#: Field size, m, and the neck range of the thesis camera (pan +-90 deg, tilt 0..60 deg down).
FIELD_M = (9.0, 6.0)
PAN_RANGE_RAD = math.pi
TILT_MAX_RAD = math.radians(60.0)
CAMERA_HEIGHT_M = 0.70


def head_action(obs: np.ndarray, t_s: float) -> np.ndarray:
    """Position action in [-1, 1]^2 from a ``position_base`` observation: look at a confident
    ball estimate, else sweep the pan at mid tilt."""
    x_m, y_m = obs[0] * FIELD_M[0], obs[1] * FIELD_M[1]
    yaw = math.atan2(2 * obs[2] - 1, 2 * obs[3] - 1)
    ball_x_m, ball_y_m, confidence = obs[6] * FIELD_M[0], obs[7] * FIELD_M[1], obs[8]
    if confidence >= 0.5:
        bearing = math.remainder(math.atan2(ball_y_m - y_m, ball_x_m - x_m) - yaw, math.tau)
        distance_m = max(math.hypot(ball_x_m - x_m, ball_y_m - y_m), 0.3)
        pan_n = 0.5 + bearing / PAN_RANGE_RAD
        tilt_n = math.atan(CAMERA_HEIGHT_M / distance_m) / TILT_MAX_RAD
    else:
        pan_n, tilt_n = 0.5 + 0.5 * math.sin(0.5 * math.pi * t_s), 0.3
    return np.clip(np.array([[2 * pan_n - 1, 2 * tilt_n - 1]], dtype=np.float32), -1.0, 1.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="game time to render, s")
    parser.add_argument("--seed", type=int, default=3, help="seed of the game")
    parser.add_argument("--every", type=int, default=2, help="keep a frame every this many steps")
    parser.add_argument("--out", type=Path, default=Path("docs/game.gif"))
    args = parser.parse_args()
    workers = LocalWorkers(count=1, namespace=f"gif-{uuid.uuid4().hex[:8]}").start()
    try:
        venv = ZenohVecEnv(
            1, "position_base", seed=args.seed, profile="game", namespace=workers.namespace,
            connect=workers.endpoints, multicast=False, render_px_per_m=40,
        )
        try:
            dt_s = venv.env_spec.dt_s
            obs = venv.reset()
            frames = [venv.get_images()[0]]
            for step in range(1, round(args.seconds / dt_s) + 1):
                obs, _, _, _ = venv.step(head_action(obs[0], step * dt_s))
                if step % args.every == 0:
                    frames.append(venv.get_images()[0])
        finally:
            venv.close()
    finally:
        workers.stop()
    episode_gif(frames, args.every * dt_s, args.out)
    print(f">> [game-gif] {len(frames)} frames -> {args.out}")


if __name__ == "__main__":
    main()
