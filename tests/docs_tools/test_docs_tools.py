"""The measurement scripts of ``docs/tools`` that docs/performance.md quotes still run against
the current codec, and the alternation summary computes its ratios and interval right."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from lookout_test_support import REPO_ROOT

TOOLS = REPO_ROOT / "docs" / "tools"


def run_tool(*args: str) -> str:
    out = subprocess.run([sys.executable, *args], capture_output=True, text=True, timeout=120, cwd=REPO_ROOT)
    assert out.returncode == 0, out.stderr
    return out.stdout


def test_seal_cost_measures_every_call_it_names() -> None:
    out = run_tool(str(TOOLS / "seal_cost.py"), "--envs", "8", "--rounds", "1", "--calls", "20")
    rows = [line for line in out.splitlines() if line.startswith("| 8 envs")]
    assert [row.split("|")[1].strip() for row in rows] == [
        "8 envs: step reply (887 B) viewed / read into the batch",
        "8 envs: the reply's tag alone (a seal)",
        "8 envs: step request encoded",
    ]
    assert "one Open's key exchange" in out


def write_round(out: Path, build: str, round_: int, env_steps_per_s: float, rtt_p50_us: float) -> None:
    (out / f"loadgen-{build}-{round_}.json").write_text(json.dumps({"env_steps_per_s": env_steps_per_s, "rtt_p50_us": rtt_p50_us}))


def test_the_alternation_table_pairs_the_rounds(tmp_path: Path) -> None:
    # The new build is 10 % faster in every round while the host's speed drifts 3x: the
    # paired ratio is exact, the medians of each build are not what it rests on.
    for round_, speed in enumerate([1.0, 2.0, 3.0], start=1):
        write_round(tmp_path, "old", round_, 100_000 * speed, 200 / speed)
        write_round(tmp_path, "new", round_, 110_000 * speed, 200 / speed / 1.1)
    rows = run_tool(str(TOOLS / "alternation_table.py"), str(tmp_path)).splitlines()
    throughput = next(r for r in rows if r.startswith("| loadgen 64 envs, env-steps/s"))
    assert "| new | 3 | 200,000.0 | 220,000.0 | 1.100 (1.10-1.10) | 1.100 [1.100, 1.100] |" in throughput
    latency = next(r for r in rows if r.startswith("| loadgen 64 envs, p50"))
    assert "0.909 [0.909, 0.909]" in latency
    assert not any(r.startswith("| bench") for r in rows), "no bench rows without bench runs"


@pytest.mark.worker
def test_floor_pairs_gives_each_ratio_with_its_interval() -> None:
    out = run_tool(str(TOOLS / "floor_pairs.py"), "--envs", "8", "--rounds", "2", "--seconds", "0.1")
    row = next(line for line in out.splitlines() if line.startswith("| 8 |"))
    ratio = r"(\d+\.\d+) \[(\d+\.\d+), (\d+\.\d+)\]"
    match = re.fullmatch(rf"\| 8 \| 2 \| [\d.]+ \| [\d.]+ \| [\d.]+ \| {ratio} \| {ratio} \|", row)
    assert match, row
    low, mid, high = float(match[2]), float(match[1]), float(match[3])
    assert 0 < low <= mid <= high
