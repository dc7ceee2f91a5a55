"""``lookout bench``: tiny runs against real workers write a complete JSON, markdown and PNG report.

Only structure and sanity are checked (positive rates, p50 <= p99, ratios consistent with the
cells, every column measured or skipped with a reason), never the performance targets: the host
is shared and timings are noisy. The targets' thresholds are checked on made-up cells.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from stable_baselines3.common.env_checker import check_env

from lookout import wire
from lookout.commands import ppo_presets
from lookout.commands.bench.cell import DUMMY, PING_PONG, RUST_SIM, SUBPROC, ZENOH, ZENOH_NETNS
from lookout.commands.bench.command import NullEnv
from lookout.commands.bench.pingpong import message_bytes
from lookout.commands.bench.results import METHODS, targets
from lookout.commands.cli import main
from lookout.commands.ppo_presets import PpoPreset

pytestmark = pytest.mark.worker

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def test_null_env_has_pattern_base_spaces_and_truncates_at_4000_steps():
    env = NullEnv()
    check_env(env)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (18,) and obs.dtype == np.float32 and env.action_space.shape == (4,)
    truncated = [env.step(env.action_space.sample())[3] for _ in range(4000)]
    assert not any(truncated[:-1]) and truncated[-1]


def cell(backend: str, workers: int | None, n: int, rate: float, p50_us: float) -> dict:
    return {"backend": backend, "workers": workers, "envs_per_worker": n, "envs": n, "env_steps_per_s": rate, "step_p50_us": p50_us}


def test_targets_compare_one_loopback_worker_with_the_thresholds_and_name_what_is_missing():
    cells = [
        cell(ZENOH, 1, 64, 310_000, 200.0), cell(SUBPROC, None, 64, 40_000, 1500.0),
        cell(ZENOH, 1, 8, 40_000, 260.0), cell(SUBPROC, None, 8, 50_000, 150.0),
        cell(ZENOH, 2, 8, 90_000, 100.0),  # two workers never count for issue 4's targets
    ]
    got = {t["target"]: t for t in targets(cells, None)}
    assert [t["met"] for t in got.values()] == [True, False, False, False, None, None, None]
    assert got["64 envs: >= 10x SubprocVecEnv env-steps/s"]["measured"] == pytest.approx(7.75)
    assert got["thesis PPO: rollout <= 10% of wall time"]["shown"] == "not measured in this run"
    assert targets(cells, {"rollout_fraction": 0.08})[4]["met"] is True
    floors = [cell(PING_PONG, None, 8, 35_000, 230.0), cell(DUMMY, None, 64, 600_000, 100.0)]
    lean = {t["target"]: t for t in targets(cells + floors, None)}
    assert lean["8 envs: p50 step() <= 1.2x the raw Zenoh ping-pong's"]["measured"] == pytest.approx(260 / 230)
    assert lean["8 envs: p50 step() <= 1.2x the raw Zenoh ping-pong's"]["met"] is True
    assert lean["64 envs: >= 0.5x DummyVecEnv's no-op env-steps/s"]["shown"] == "0.52x"
    assert lean["64 envs: >= 0.5x DummyVecEnv's no-op env-steps/s"]["met"] is True


def test_the_ping_pong_carries_a_sealed_steps_bytes():
    learner, worker = wire.Handshake(), wire.Handshake()
    key = learner.learner_key(worker.share)
    request = wire.StepRequestEncoder(1, bytes(16), 8 * 4, key).encode(1, np.zeros(8 * 4, np.float32))
    reply = worker.worker_key(learner.share).seal(wire.encode(wire.StepReply(
        1, 1, 8, 40, np.ones(8, np.float32), bytes(8), bytes(8), [], [], [], b"", np.ones(8 * 18, np.float32), b"")), 1)
    assert message_bytes(8) == (len(request), len(reply)) == (199, 751)


def test_tiny_sweep_writes_every_column_or_why_not_and_a_png(worker, tmp_path, capsys):
    """Local workers (1 and 2), the namespaces (measured as root, else skipped with the reason),
    both SB3 baselines and the raw sim at 1 and 8 envs per worker."""
    out = tmp_path / "bench"
    argv = ["bench", "--envs", "1,8", "--workers", "1,2", "--seconds", "0.2", "--warmup-s", "0.05", "--ppo-iterations", "0"]
    assert main(argv + ["--out", str(out), "--namespace", worker.namespace]) == 0

    result = json.loads((out / "bench.json").read_text())
    assert {"started", "args", "workers", "machine", "cells", "skipped", "ratios", "ppo", "targets"} <= result.keys()
    assert result["machine"]["cores"] >= 1 and "lookout_worker" in result["machine"]["versions"]
    skipped = {s["backend"]: s["reason"] for s in result["skipped"]}
    assert result["ppo"] is None and skipped.pop("PPO split") == "--ppo-iterations 0"

    cells = {(c["backend"], c["workers"], c["envs_per_worker"]): c for c in result["cells"]}
    expected = {(b, None, n) for b in (DUMMY, SUBPROC, RUST_SIM, PING_PONG) for n in (1, 8)}
    expected |= {(b, w, n) for b in (ZENOH, ZENOH_NETNS) for w in (1, 2) for n in (1, 8)}
    for key in expected:
        if key[0] in skipped:
            assert key not in cells and skipped[key[0]], key
        else:
            assert key in cells, f"{key} neither measured nor skipped"
    assert set(skipped) <= {ZENOH_NETNS}, skipped
    for (backend, workers, n), c in cells.items():
        assert c["envs"] == n * (workers or 1) and c["vector_steps"] > 0 and c["env_steps_per_s"] > 0
        if backend != RUST_SIM:
            assert 0 < c["step_p50_us"] <= c["step_p99_us"], backend
        if backend in (ZENOH, ZENOH_NETNS):
            assert c["placement"] == [n] * workers and c["worker_step_p50_us"] >= 0, c

    ratios = {(r["ratio"], r["envs_per_worker"]): r["env_steps_per_s_ratio"] for r in result["ratios"]}
    rate = cells[(ZENOH, 1, 8)]["env_steps_per_s"] / cells[(SUBPROC, None, 8)]["env_steps_per_s"]
    assert ratios[(f"{ZENOH} x1 / {SUBPROC}", 8)] == pytest.approx(rate)
    assert ratios[(f"{ZENOH} x2 / {ZENOH} x1", 1)] > 0
    shown = {t["target"]: t for t in result["targets"]}
    assert len(shown) == 7 and shown["1 worker, 8 envs: p50 step() <= 250 us"]["measured"] > 0
    floor = cells[(PING_PONG, None, 8)]
    assert (floor["request_bytes"], floor["reply_bytes"]) == message_bytes(8)
    assert shown["8 envs: p50 step() <= 1.2x the raw Zenoh ping-pong's"]["measured"] == pytest.approx(
        cells[(ZENOH, 1, 8)]["step_p50_us"] / floor["step_p50_us"])
    assert shown["1 worker, 64 envs: >= 300,000 env-steps/s"]["met"] is None

    md = (out / "bench.md").read_text()
    assert "| method | workers | envs/worker | envs | env-steps/s | p50 us | p99 us | worker p50 us | load |" in md
    assert f"| {ZENOH} | 2 | 8 | 16 |" in md and f"| {SUBPROC} | - | 8 | 8 |" in md
    assert "| target | measured | met |" in md and "- PPO split: --ppo-iterations 0" in md
    assert all(f"| {m} |" in md or f"- {m}: " in md for m in METHODS)
    assert md in capsys.readouterr().out

    png = (out / "bench.png").read_bytes()
    assert png.startswith(PNG_MAGIC)
    import matplotlib.image

    image = matplotlib.image.imread(out / "bench.png")
    assert image.shape[0] > 100 and image.shape[1] > 100 and image.std() > 0  # decodes, not blank


def test_connected_workers_and_the_ppo_split(worker, tmp_path, monkeypatch):
    """``--connect`` measures the given worker; the PPO split runs on a shrunken ``thesis``
    preset (one iteration of 8 x 64 steps, 1 epoch)."""
    monkeypatch.setitem(ppo_presets.PRESETS, "thesis", PpoPreset(name="thesis", num_envs=8, n_steps=64, batch_size=64, n_epochs=1))
    worker(capacity=8)
    out = tmp_path / "bench"
    argv = ["bench", "--envs", "8", "--seconds", "0.2", "--warmup-s", "0.05", "--ppo-iterations", "1", "--no-rust-sim", "--no-netns"]
    assert main(argv + ["--out", str(out), "--namespace", worker.namespace, "--connect", worker.endpoints[0]]) == 0

    result = json.loads((out / "bench.json").read_text())
    assert {(c["backend"], c["workers"]) for c in result["cells"]} == {(ZENOH, 1), (PING_PONG, None), (SUBPROC, None), (DUMMY, None)}
    assert {s["backend"]: s["reason"] for s in result["skipped"]} == {RUST_SIM: "--no-rust-sim", ZENOH_NETNS: "--no-netns"}
    assert result["workers"] == worker.endpoints[0]
    ppo = result["ppo"]
    assert ppo["iterations"] == 1 and ppo["env_steps"] == 8 * 64
    assert ppo["rollout_s"] > 0 and ppo["update_s"] > 0 and 0 < ppo["rollout_fraction"] < 1
    assert 0 < ppo["env_step_s"] <= ppo["rollout_s"]
    measured = [t for t in result["targets"] if t["measured"] is not None]
    assert len(measured) == 4  # p50 at 8 envs, faster than SubprocVecEnv at 8, rollout fraction, ping-pong at 8
    assert all(t["measured"] > 0 and isinstance(t["met"], bool) for t in measured)
    md = (out / "bench.md").read_text()
    assert "| rollout s | update s | rollout fraction |" in md
