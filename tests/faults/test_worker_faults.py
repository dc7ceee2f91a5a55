"""Worker faults during SB3 training, measured: a worker SIGKILLed during ``model.learn``; a
worker SIGSTOPped (a hung host), noticed by its Zenoh lease or, when its lease is long, by the
learner's step timeout, and SIGCONTed again; the only worker SIGSTOPped and SIGCONTed; a worker
SIGKILLed and restarted under the same id and endpoint; and ``close()`` while a worker is
stopped.

The runs use 8 envs with 50-step episodes on two workers of 8 slots (4 envs on each), or on one.
The steady ``venv.step`` runs use :func:`fault_ledger.pattern_actions`, so their returns must
equal those of a fault-free run of the same seed on every episode both completed.
"""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Callable

import numpy as np
import pytest

from .fault_support import wait_for
from .fault_ledger import LedgerCallback, StepLedger, pattern_actions
from lookout import ZenohVecEnv
from lookout.client.transport import SESSION_CLOSE_TIMEOUT_S

pytestmark = pytest.mark.worker

NUM_ENVS = 8
#: Vector steps of a steady run: four episodes of env 0.
RUN_STEPS = 200
#: The step before which the fault is injected.
FAULT_AT = 10
#: The step before which a stopped worker is continued.
CONTINUE_AT = 40
#: Longest a rejoining worker may take to be seen again, seconds.
REJOIN_TIMEOUT_S = 15.0
#: How long the learner's worker info query waits for every worker (``Fleet.find_workers``), s.
INFO_QUERY_S = 2.0


def run(env: ZenohVecEnv, ledger: StepLedger, steps: int, before_step: Callable[[int], None] = lambda t: None) -> float:
    """Resets ``env`` and steps it ``steps`` times with :func:`pattern_actions`, feeding
    ``ledger``; ``before_step(t)`` runs before step ``t``. Returns the longest step, seconds."""
    env.reset()
    longest_s = 0.0
    for t in range(steps):
        before_step(t)
        t0 = time.monotonic()
        _, _, dones, infos = env.step(pattern_actions(ledger, env.action_space.shape))
        longest_s = max(longest_s, time.monotonic() - t0)
        ledger.observe(dones, infos)
    return longest_s


def reference_run(open_env, seed: int) -> StepLedger:
    """A fault-free run of ``seed``, closed again so that its slots are free."""
    env = open_env(NUM_ENVS, seed=seed)
    ledger = StepLedger(NUM_ENVS)
    run(env, ledger, RUN_STEPS)
    env.close()
    return ledger


def saw(record) -> str:
    return record.getMessage().removeprefix(">> [learner] ")


def hosted(env: ZenohVecEnv) -> dict[str, list[int]]:
    out: dict[str, list[int]] = {}
    for wid, envs in env.placement():
        out.setdefault(wid, []).extend(envs)
    return {w: sorted(e) for w, e in out.items()}


def test_sigkill_of_a_worker_during_ppo(worker, open_env, learner_log, fault_table) -> None:
    from stable_baselines3 import PPO

    worker(capacity=8)
    victim = worker(capacity=8)
    env = open_env(NUM_ENVS, seed=3)
    assert len(hosted(env)[victim.worker_id]) == 4, env.placement()
    ledger = StepLedger(NUM_ENVS)
    killed_at: list[float] = []

    def kill() -> None:
        killed_at.append(time.time())
        victim.kill(signal.SIGKILL)

    total = NUM_ENVS * 64 * 2
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=128, n_epochs=1, seed=0, device="cpu")
    model.learn(total, callback=LedgerCallback(ledger, {NUM_ENVS * 20: kill}))

    lost = learner_log(f"worker {victim.worker_id} lost")
    detection_s = lost.created - killed_at[0]
    assert "its liveliness token disappeared" in lost.getMessage()
    assert model.num_timesteps >= total
    assert ledger.lost_env_steps == 4 and [e for _, e in ledger.cut] == [0] * 4
    assert victim.worker_id not in hosted(env)
    assert len(model.ep_info_buffer) >= NUM_ENVS
    assert detection_s < 1.0
    fault_table.record(
        "SIGKILL of 1 of 2 workers during `model.learn` (PPO)",
        saw(lost),
        detection_s,
        ledger.lost_env_steps,
        f"SB3 got the truncated step {ledger.first_lost_at - killed_at[0]:.3f} s after the kill; "
        f"{len(ledger.cut)} episodes cut ({ledger.cut_episode_steps} simulated steps kept in the rollout, "
        f"not in ep_rew_mean); learn() finished all {total} steps on the other worker",
    )


def test_sigstop_noticed_by_the_lease_then_sigcont(worker, open_env, learner_log, fault_table, info_probe) -> None:
    worker(capacity=8)
    victim = worker(capacity=8)
    reference = reference_run(open_env, seed=5)
    env = open_env(NUM_ENVS, seed=5)
    marks: dict[str, float] = {}

    def stop_then_continue(t: int) -> None:
        if t == FAULT_AT:
            marks["stop"] = time.time()
            victim.proc.send_signal(signal.SIGSTOP)
        if t == CONTINUE_AT:
            marks["cont"] = time.time()
            victim.proc.send_signal(signal.SIGCONT)
            marks["back"] = wait_for(
                lambda: victim.worker_id in env.transport.alive(), REJOIN_TIMEOUT_S, "the learner sees the worker again"
            )

    ledger = StepLedger(NUM_ENVS)
    longest_s = run(env, ledger, RUN_STEPS, stop_then_continue)

    lost = learner_log(f"worker {victim.worker_id} lost")
    detection_s = lost.created - marks["stop"]
    assert "its liveliness token disappeared" in lost.getMessage()
    assert ledger.lost_env_steps == 4 and [e for _, e in ledger.cut] == [0] * 4
    compared = reference.same_returns_as(ledger)
    assert compared >= 2 * NUM_ENVS
    assert len(hosted(env).get(victim.worker_id, [])) == 4, env.placement()
    learner_log(f"moved to worker {victim.worker_id}")
    info = info_probe()[victim.worker_id]
    assert (info.sessions, info.free_slots) == (1, 4), "the worker holds only the session it got back"
    assert env.dropped_messages <= 1
    assert 0.5 < detection_s < 2.5
    fault_table.record(
        "SIGSTOP of 1 of 2 workers (lease 1 s, step timeout 5 s), SIGCONT after 30 steps",
        saw(lost),
        detection_s,
        ledger.lost_env_steps,
        f"training paused {longest_s:.2f} s in that step; after SIGCONT the learner saw the worker again in "
        f"{marks['back'] - marks['cont']:.2f} s and moved envs back at the next episode boundary; "
        f"{env.dropped_messages} stale step replies dropped; returns equal to a fault-free run on "
        f"{compared} episodes",
    )


def test_sigstop_noticed_by_the_step_timeout(worker, open_env, learner_log, fault_table, info_probe) -> None:
    step_timeout_s = 1.0
    worker(capacity=8)
    victim = worker(capacity=8, lease_ms=60_000)
    reference = reference_run(open_env, seed=6)
    env = open_env(NUM_ENVS, seed=6, step_timeout_s=step_timeout_s)
    marks: dict[str, float] = {}

    def stop_then_continue(t: int) -> None:
        if t == FAULT_AT:
            marks["stop"] = time.time()
            victim.proc.send_signal(signal.SIGSTOP)
        if t == CONTINUE_AT:
            victim.proc.send_signal(signal.SIGCONT)

    ledger = StepLedger(NUM_ENVS)
    longest_s = run(env, ledger, RUN_STEPS, stop_then_continue)

    lost = learner_log(f"worker {victim.worker_id} lost")
    excluded = learner_log(f"not using worker {victim.worker_id} for")
    detection_s = lost.created - marks["stop"]
    assert f"no step reply within {step_timeout_s:g} s" in lost.getMessage()
    assert ledger.lost_env_steps == 4
    compared = reference.same_returns_as(ledger)
    assert compared >= 2 * NUM_ENVS
    assert list(hosted(env)) == ["w0"], "a worker that timed out gets no envs during its exclusion"
    assert env.dropped_messages <= 1
    assert step_timeout_s <= detection_s < step_timeout_s + 1.0
    held = info_probe()[victim.worker_id]
    env.close()
    closed_at = time.time()
    freed_at = wait_for(
        lambda: getattr(info_probe().get(victim.worker_id), "free_slots", -1) == victim.capacity,
        10.0,
        "the timed-out worker frees the slots",
    )
    if held.sessions:
        after_cont = f"the worker held the dropped session until the learner closed ({freed_at - closed_at:.2f} s)"
    else:
        after_cont = "the worker had freed the dropped session by the end of the run"
    fault_table.record(
        "SIGSTOP of 1 of 2 workers (worker lease 60 s, step timeout 1 s), SIGCONT after 30 steps",
        f"{saw(lost)}; {saw(excluded)}",
        detection_s,
        ledger.lost_env_steps,
        f"training paused {longest_s:.2f} s in that step (the step timeout, then the reopening's info query "
        f"waits {INFO_QUERY_S:g} s for the hung worker's answer); after SIGCONT {after_cont}; "
        f"{env.dropped_messages} stale step replies reached the learner (dropped); the worker is not used "
        f"again; returns equal to a fault-free run on {compared} episodes",
    )


def test_a_worker_restarted_under_the_same_id(worker, open_env, learner_log, fault_table, info_probe) -> None:
    worker(capacity=8)
    victim = worker(capacity=8)
    reference = reference_run(open_env, seed=7)
    env = open_env(NUM_ENVS, seed=7)
    old_sessions = {s.session_id for s in env._fleet.sessions if s.worker_id == victim.worker_id}
    marks: dict[str, float] = {}
    restarted = []

    def kill_and_restart(t: int) -> None:
        if t == FAULT_AT:
            marks["kill"] = time.time()
            victim.kill(signal.SIGKILL)
            marks["seen"] = wait_for(
                lambda: victim.worker_id in env.transport.departed(), REJOIN_TIMEOUT_S, "the learner sees the kill"
            )
            restarted.append(worker(capacity=8, worker_id=victim.worker_id, endpoint=victim.endpoint))
            marks["started"] = time.time()
            marks["back"] = wait_for(
                lambda: victim.worker_id in env.transport.alive(), REJOIN_TIMEOUT_S, "the learner sees the new instance"
            )
        if t == FAULT_AT + 1:
            marks["reopened_on_it"] = len(hosted(env).get(victim.worker_id, []))

    ledger = StepLedger(NUM_ENVS)
    run(env, ledger, RUN_STEPS, kill_and_restart)

    lost = learner_log(f"worker {victim.worker_id} lost")
    detection_s = marks["seen"] - marks["kill"]
    assert ledger.lost_env_steps == 4 and [e for _, e in ledger.cut] == [0] * 4
    compared = reference.same_returns_as(ledger)
    assert compared >= 2 * NUM_ENVS
    new_sessions = {s.session_id for s in env._fleet.sessions if s.worker_id == victim.worker_id}
    assert len(hosted(env).get(victim.worker_id, [])) == 4, env.placement()
    assert new_sessions and not new_sessions & old_sessions
    info = info_probe()[victim.worker_id]
    assert (info.sessions, info.free_slots) == (1, 4)
    assert info.uptime_s < time.time() - marks["kill"] + 1.0, "the info is the new instance's"
    assert env.dropped_messages == 0
    assert detection_s < 1.0
    fault_table.record(
        "SIGKILL of 1 of 2 workers, restarted at once with the same `--id` and endpoint",
        saw(lost),
        detection_s,
        ledger.lost_env_steps,
        f"detection = token gone; the new instance listened {marks['started'] - marks['seen']:.2f} s after "
        f"that and the learner saw its token {marks['back'] - marks['started']:.2f} s later. It is a new worker "
        f"to the learner (session {sorted(new_sessions)} there now, {sorted(old_sessions)} before; no stale "
        f"reply): {marks['reopened_on_it']} of the 4 lost envs were reopened on it at once"
        f"{', the rest moved there at an episode boundary' if marks['reopened_on_it'] < 4 else ''}; returns "
        f"equal to a fault-free run on {compared} episodes",
    )


def test_close_with_a_stopped_worker_is_bounded(worker, open_env, learner_log, fault_table) -> None:
    victim = worker(capacity=2)
    env = open_env(2, seed=1)
    env.reset()
    env.step(np.zeros((2, *env.action_space.shape), np.float32))
    victim.proc.send_signal(signal.SIGSTOP)
    time.sleep(2.0)  # its lease runs out, and Zenoh's new link to it hangs in the handshake
    t0 = time.monotonic()
    env.close()
    close_s = time.monotonic() - t0
    warned = learner_log("did not close")
    assert close_s < SESSION_CLOSE_TIMEOUT_S + 1.0
    fault_table.record(
        "`ZenohVecEnv.close()` while a connected worker is SIGSTOPped (2 s after the stop)",
        saw(warned),
        None,
        0,
        f"close() returned after {close_s:.2f} s without raising (before the fix it waited for Zenoh's "
        "10 s link set-up timeout and raised `zenoh.ZError: close operation timed out`)",
    )


def test_sigstop_of_the_only_worker_then_sigcont(worker, open_env, learner_log, fault_table, info_probe) -> None:
    stopped_s = 1.5
    only = worker(capacity=8)
    reference = reference_run(open_env, seed=8)
    env = open_env(NUM_ENVS, seed=8, capacity_wait_s=10.0)
    marks: dict[str, float] = {}
    resume = threading.Timer(stopped_s, lambda: only.proc.send_signal(signal.SIGCONT))

    def stop(t: int) -> None:
        if t == FAULT_AT:
            marks["stop"] = time.time()
            only.proc.send_signal(signal.SIGSTOP)
            resume.start()

    ledger = StepLedger(NUM_ENVS)
    try:
        longest_s = run(env, ledger, RUN_STEPS, stop)
    finally:
        resume.cancel()
    lost = learner_log(f"worker {only.worker_id} lost")
    closed = learner_log(f"worker {only.worker_id} is back; closed session")
    detection_s = lost.created - marks["stop"]
    assert ledger.lost_env_steps == NUM_ENVS and [e for _, e in ledger.cut] == [0] * NUM_ENVS
    compared = reference.same_returns_as(ledger)
    assert compared >= 2 * NUM_ENVS
    info = info_probe()[only.worker_id]
    assert (info.sessions, info.free_slots) == (1, 0)
    assert 0.5 < detection_s < 2.5
    fault_table.record(
        f"SIGSTOP of the only worker (lease 1 s) for {stopped_s:g} s, then SIGCONT",
        f"{saw(lost)}; {saw(closed)}",
        detection_s,
        ledger.lost_env_steps,
        f"training paused {longest_s:.2f} s in that step: the learner waited for the worker to come back, "
        "closed the session it had kept for the learner (its 2 s return grace) and reopened all envs there; "
        f"returns equal to a fault-free run on {compared} episodes",
    )
