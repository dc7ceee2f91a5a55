"""The learner, two worker hosts and a router host in network namespaces (see ``conftest.py``),
for each router: a plain Zenoh router (``lookout-router``), ``lookout-worker --mode router``, and
``zenohd`` where one is installed.

- PPO trains across both worker hosts, each hosting one session of the learner.
- A worker host's link goes down mid-training: its envs come back truncated with
  ``lookout.worker_lost`` and training goes on on the other host; the link comes back: the
  returning worker hosts envs again (rebalancing at an episode boundary). The detection time,
  the env steps lost and the time until the worker is used again are printed at the end of
  the session ("network namespace measurements").
"""

from __future__ import annotations

import time
import uuid

import pytest

from .conftest import MEASUREMENTS, ROUTERS, Driver, start_router, start_worker


ENVS = 8
#: How long a cut lasts at least, s: longer than the lease, so every side has noticed it.
CUT_S = 3.0
#: Each worker alone can host every env, so the run goes on when one is cut off.
CAPACITY = 8
EPISODE_STEPS = 50


def start_run(topology, router: str, max_seconds: float) -> Driver:
    namespace = f"netns-{uuid.uuid4().hex[:8]}"
    start_router(topology, router)
    for host in ("w1", "w2"):
        start_worker(topology, host, namespace, CAPACITY)
    return Driver(topology, namespace, ["--envs", str(ENVS), "--episode-steps", str(EPISODE_STEPS),
                                        "--max-seconds", str(max_seconds)])


def on_both(event: dict) -> bool:
    return event["event"] == "placement" and set(event["placement"]) == {"w1", "w2"}


@pytest.mark.parametrize("router", ROUTERS)
def test_ppo_trains_across_both_worker_hosts(topology, router: str) -> None:
    t0 = time.monotonic()
    driver = start_run(topology, router, max_seconds=40)
    placed = driver.wait_for("envs on both workers", on_both, timeout_s=40)
    assert placed["sessions"] == {"w1": 1, "w2": 1}
    driver.wait_for("training progress", lambda e: e["steps"] >= placed["steps"] + 3 * 32 * ENVS, timeout_s=40)
    result = driver.finish()
    assert result["env_steps"] >= 3 * 32 * ENVS and result["lost_env_steps"] == 0
    for host in ("w1", "w2"):  # as the workers report it
        assert result["workers"][host]["sessions"] == 1, result["workers"]
        assert result["workers"][host]["free_slots"] == CAPACITY - ENVS // 2, result["workers"]
    MEASUREMENTS.append({"test": f"train[{router}]", "env_steps": result["env_steps"],
                         "wall_s": round(time.monotonic() - t0, 1)})


@pytest.mark.parametrize("router", ROUTERS)
def test_a_cut_worker_host_is_survived_and_used_again_when_it_returns(topology, router: str) -> None:
    t0 = time.monotonic()
    driver = start_run(topology, router, max_seconds=80)
    placed = driver.wait_for("envs on both workers", on_both, timeout_s=40)
    on_w1 = placed["placement"]["w1"]
    driver.wait_for("training before the cut", lambda e: e["steps"] >= placed["steps"] + 64 * ENVS, timeout_s=30)

    t_down = topology.link("w1", up=False)
    lost = driver.wait_for("lost envs", lambda e: e["event"] == "lost", timeout_s=15)
    assert len(lost["envs"]) == on_w1
    gone = driver.wait_for("w1 token gone", lambda e: e["event"] == "workers" and "w1" not in e["alive"], 1)
    only_w2 = driver.wait_for("envs all on w2", lambda e: e["event"] == "placement" and set(e["placement"]) == {"w2"}, 10)
    assert only_w2["placement"] == {"w2": ENVS}
    driver.wait_for("training on w2 alone", lambda e: e["steps"] >= lost["steps"] + 2 * EPISODE_STEPS * ENVS, 30)
    time.sleep(max(0.0, t_down + CUT_S - time.time()))

    t_up = topology.link("w1", up=True)
    steps_up = driver.wait_for("progress after the restore", lambda e: e["t"] >= t_up, 10)["steps"]
    seen = driver.wait_for("w1 token back", lambda e: e["event"] == "workers" and e["t"] > t_up and "w1" in e["alive"], 30)
    back = driver.wait_for("w1 hosting envs again", lambda e: e["event"] == "placement" and e["t"] > t_up and "w1" in e["placement"], 30)
    assert back["placement"] == {"w1": on_w1, "w2": ENVS - on_w1} and back["sessions"] == {"w1": 1, "w2": 1}
    driver.wait_for("training after the return", lambda e: e["steps"] >= back["steps"] + 32 * ENVS, timeout_s=30)
    result = driver.finish()
    assert result["lost_env_steps"] == on_w1  # one truncated step per env of the cut host, no more
    assert result["workers"]["w1"]["sessions"] == 1 and result["workers"]["w2"]["sessions"] == 1, result["workers"]
    MEASUREMENTS.append({
        "test": f"cut-and-restore[{router}]",
        "token_gone_s": round(gone["t"] - t_down, 3),
        "detection_s": round(lost["t"] - t_down, 3),
        "stalled_step_s": lost["step_s"],
        "lost_env_steps": result["lost_env_steps"],
        "cut_s": round(t_up - t_down, 3),
        "token_back_s": round(seen["t"] - t_up, 3),
        "used_again_after_s": round(back["t"] - t_up, 3),
        "env_steps_until_used_again": back["steps"] - steps_up,
        "moved_envs": result["moved_envs"],
        "env_steps": result["env_steps"],
        "wall_s": round(time.monotonic() - t0, 1),
    })
