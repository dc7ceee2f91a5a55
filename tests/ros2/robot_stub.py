"""What the ROS 2 tests share: a traced game from ``lookout-deploy eval --trace`` (the parity
reference), the robot's view of one traced step (its pose in the map frame, detections relative
to its base), the node process (started and stopped by the test, on a random domain, on
loopback), and the latency summary."""

from __future__ import annotations

import json
import math
import os
import random
import signal
import subprocess
from dataclasses import dataclass
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]
DEPLOY = REPO_ROOT / "target" / "release" / "lookout-deploy"
#: position_history, thesis profile, a 64-64 PPO policy (deploy/tests/support/mod.rs).
MODEL = REPO_ROOT / "deploy" / "tests" / "fixtures" / "position_history.onnx"
FIELD_LENGTH_M, FIELD_WIDTH_M = 9.0, 6.0
PERIOD_NS = 100_000_000
#: Stamps start here so none is zero (a zero stamp means "now" to some consumers).
EPOCH_NS = 1_000 * 1_000_000_000
#: The node's goals must equal eval's to this (radians).
GOAL_ATOL = 1e-6


def require_deploy() -> None:
    if not DEPLOY.is_file():
        raise AssertionError(f"{DEPLOY} is missing: run `make build` first")


def traced_game(tmp: Path, steps: int, seed: int) -> tuple[Path, list[dict]]:
    """Game 0 of ``seed`` played by the fixture model for ``steps`` steps: the overrides file
    (the node must load the same configuration) and the trace."""
    require_deploy()
    overrides = tmp / "overrides.toml"
    overrides.write_text(f"episode_steps = {steps}\n")
    trace = tmp / "trace.jsonl"
    out = subprocess.run(
        [str(DEPLOY), "eval", "--model", str(MODEL), "--episodes", "1", "--seed", str(seed), "--env-overrides", str(overrides), "--trace", str(trace), "--json"],
        capture_output=True, text=True, timeout=120,
    )
    assert out.returncode == 0, out.stderr
    return overrides, [json.loads(line) for line in trace.read_text().splitlines()]


def stamp(step: dict) -> tuple[int, int]:
    """(sec, nanosec) of a step."""
    ns = EPOCH_NS + step["stamp_ns"]
    return ns // 1_000_000_000, ns % 1_000_000_000


def quaternion(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of the rotation yaw about z, then pitch about y, then roll about x."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy)


@dataclass
class RobotView:
    """One step as the robot's stack publishes it."""

    pan_rad: float
    tilt_rad: float
    #: Localisation in the map frame (field centre origin): x, y, (qx, qy, qz, qw).
    map_xy: tuple[float, float]
    orientation: tuple[float, float, float, float]
    #: The ball relative to the base (x forward, y left), if detected.
    ball: tuple[float, float] | None
    #: Per observation slot, the robot relative to the base, if detected.
    robots: list[tuple[float, float] | None]


def robot_view(step: dict) -> RobotView:
    x, y, roll, pitch, yaw = step["agent"]
    c, s = math.cos(yaw), math.sin(yaw)

    def relative(px: float, py: float) -> tuple[float, float]:
        dx, dy = px - x, py - y
        return (c * dx + s * dy, -s * dx + c * dy)

    robots: list[tuple[float, float] | None] = [None, None, None]
    for slot, rx, ry in step["robots"]:
        robots[slot] = relative(rx, ry)
    return RobotView(
        pan_rad=step["neck_rad"][0],
        tilt_rad=step["neck_rad"][1],
        map_xy=(x - FIELD_LENGTH_M / 2, y - FIELD_WIDTH_M / 2),
        orientation=quaternion(roll, pitch, yaw),
        ball=relative(*step["ball_m"]) if step["ball_m"] else None,
        robots=robots,
    )


def domain_id() -> int:
    """A random ROS domain, so parallel runs on one host do not meet."""
    return random.randint(1, 200)


def ros_env(domain: int) -> dict[str, str]:
    """The environment of a node on this host only."""
    return {**os.environ, "ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp"}


class NodeProcess:
    """``lookout-deploy ros2`` as a child process, stopped with SIGINT (then killed) on exit."""

    def __init__(self, args: list[str], env: dict[str, str], log: Path):
        require_deploy()
        self.log = log
        self._log_file = log.open("w")
        self.proc = subprocess.Popen([str(DEPLOY), "--log-level", "info", "ros2", *args], env=env, stdout=self._log_file, stderr=subprocess.STDOUT)

    def __enter__(self) -> "NodeProcess":
        return self

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self) -> int:
        if self.alive():
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=10)
        self._log_file.close()
        return self.proc.returncode

    def output(self) -> str:
        return self.log.read_text()

    def __exit__(self, *exc) -> None:
        self.stop()


def percentiles_ms(latencies_s: list[float]) -> tuple[float, float]:
    """p50 and p99 of the latencies, ms."""
    ordered = sorted(latencies_s)
    pick = lambda q: ordered[min(len(ordered) - 1, int(q * len(ordered)))] * 1e3  # noqa: E731
    return pick(0.50), pick(0.99)
