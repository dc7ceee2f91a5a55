"""``lookout bench``: a tiny run against a real worker writes a complete JSON and markdown report.

Only structure and sanity are checked (positive rates, p50 <= p99, ratios consistent with the
cells), never the performance targets: the host is shared and timings are noisy.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from stable_baselines3.common.env_checker import check_env

from lookout import ppo_presets
from lookout.bench import DUMMY, RUST_SIM, SUBPROC, ZENOH, NullEnv
from lookout.cli import main
from lookout.ppo_presets import PpoPreset

pytestmark = pytest.mark.worker


def test_null_env_has_pattern_base_spaces_and_truncates_at_4000_steps():
    env = NullEnv()
    check_env(env)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (18,) and obs.dtype == np.float32 and env.action_space.shape == (4,)
    truncated = [env.step(env.action_space.sample())[3] for _ in range(4000)]
    assert not any(truncated[:-1]) and truncated[-1]


def test_tiny_bench_writes_json_and_markdown(worker, tmp_path, capsys):
    worker(capacity=8)
    out = tmp_path / "bench"
    argv = ["bench", "--envs", "2", "--seconds", "0.3", "--warmup-s", "0.1", "--ppo-iterations", "0", "--out", str(out)]
    argv += ["--namespace", worker.namespace, "--connect", worker.endpoints[0]]
    assert main(argv) == 0

    result = json.loads((out / "bench.json").read_text())
    assert {"started", "args", "workers", "machine", "cells", "ratios", "ppo", "targets"} <= result.keys()
    machine = result["machine"]
    assert machine["cores"] >= 1 and machine["cpu_model"] and "lookout_worker" in machine["versions"]
    assert result["ppo"] is None

    cells = {c["backend"]: c for c in result["cells"]}
    assert set(cells) == {ZENOH, SUBPROC, DUMMY, RUST_SIM}
    for backend, c in cells.items():
        assert c["envs"] == 2 and c["vector_steps"] > 0 and c["env_steps_per_s"] > 0, backend
        if backend != RUST_SIM:
            assert 0 < c["step_p50_us"] <= c["step_p99_us"], backend
    assert cells[ZENOH]["worker_step_p50_us"] >= 0

    ratios = {r["ratio"]: r for r in result["ratios"]}
    assert set(ratios) == {f"{ZENOH} / {SUBPROC}", f"{ZENOH} / {DUMMY}"}
    expected = cells[ZENOH]["env_steps_per_s"] / cells[SUBPROC]["env_steps_per_s"]
    assert ratios[f"{ZENOH} / {SUBPROC}"]["env_steps_per_s_ratio"] == pytest.approx(expected)
    assert result["targets"] == []  # issue 4's targets are about 8 and 64 envs and PPO

    md = (out / "bench.md").read_text()
    assert "| backend | envs | env-steps/s | p50 us | p99 us |" in md
    for backend in (ZENOH, SUBPROC, DUMMY, RUST_SIM):
        assert f"| {backend} | 2 |" in md
    assert f"| ratio {ZENOH} / {SUBPROC} | 2 |" in md
    assert md in capsys.readouterr().out


def test_ppo_split_and_targets_at_8_envs(worker, tmp_path, monkeypatch):
    """The PPO split on a shrunken ``thesis`` preset (one iteration of 8 x 64 steps, 1 epoch)."""
    monkeypatch.setitem(ppo_presets.PRESETS, "thesis", PpoPreset(name="thesis", num_envs=8, n_steps=64, batch_size=64, n_epochs=1))
    worker(capacity=8)
    out = tmp_path / "bench"
    argv = ["bench", "--envs", "8", "--seconds", "0.2", "--warmup-s", "0.05", "--ppo-iterations", "1", "--no-rust-sim", "--out", str(out)]
    assert main(argv + ["--namespace", worker.namespace, "--connect", worker.endpoints[0]]) == 0

    result = json.loads((out / "bench.json").read_text())
    assert {c["backend"] for c in result["cells"]} == {ZENOH, SUBPROC, DUMMY}
    ppo = result["ppo"]
    assert ppo["iterations"] == 1 and ppo["env_steps"] == 8 * 64
    assert ppo["rollout_s"] > 0 and ppo["update_s"] > 0 and 0 < ppo["rollout_fraction"] < 1
    assert 0 < ppo["env_step_s"] <= ppo["rollout_s"]
    targets = {t["target"]: t for t in result["targets"]}
    assert len(targets) == 3  # p50 at 8 envs, faster than SubprocVecEnv at 8, rollout fraction
    assert all(t["measured"] > 0 and isinstance(t["met"], bool) for t in targets.values())
    md = (out / "bench.md").read_text()
    assert "| rollout s | update s | rollout fraction |" in md and "| target (issue 4) | measured | met |" in md
