"""``lookout status`` (and ``lookout workers list``, which prints its workers table) against
real ``lookout-worker`` daemons, fake workers and live ``ZenohVecEnv`` learners: what each row
shows, a worker of another protocol version as a row of its own, learners without a readable
info reply, the JSON shape, ``--watch``; and the learner's :class:`lookout.client.meter.StepMeter`."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
import zenoh

from lookout import ZenohVecEnv
from lookout.client.meter import RATE_WINDOW_S, SAMPLE_PERIOD_S, StepMeter
from lookout.commands import cli, namespace_view, status
from lookout import wire
from lookout.wire import keyexpr

from lookout_test_support import free_port, loopback_config, unique_namespace

WORKER_KEYS = {
    "worker_id", "version", "protocol_version", "host", "cores", "capacity", "free_slots", "presets", "profiles", "default_profile", "scripted_policies",
    "evaluation_overrides", "sessions",
    "env_steps_total", "env_steps_per_s", "dropped_messages", "forged_messages", "refused_requests", "uptime_s",
    "slots_in_use", "problem",
}
LEARNER_KEYS = {
    "learner_id", "version", "protocol_version", "host", "pid", "preset", "num_envs", "sessions", "env_steps_total",
    "env_steps_per_s", "dropped_messages", "lost_workers", "moved_envs", "uptime_s", "problem",
}


def learner(namespace: str, endpoints: list[str], num_envs: int) -> tuple[ZenohVecEnv, str]:
    """A ``ZenohVecEnv`` that also listens on an endpoint of its own (returned): peers do not
    route for each other, and a status tool connecting there reaches the learner's info
    queryable without depending on Zenoh's gossip."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    config = loopback_config(endpoints) | {"listen": {"endpoints": [endpoint]}}
    env = ZenohVecEnv(num_envs, namespace=namespace, zenoh_config=config, seed=1, discover_timeout_s=10.0)
    return env, endpoint


def status_cli(capsys, namespace: str, endpoints: list[str], *flags: str) -> tuple[int, str]:
    argv = ["status", "--namespace", namespace, *[f for e in endpoints for f in ("--connect", e)], *flags]
    code = cli.main(argv)
    return code, capsys.readouterr().out


def status_json(capsys, namespace: str, endpoints: list[str]) -> dict:
    code, out = status_cli(capsys, namespace, endpoints, "--json")
    assert code == 0, out
    return json.loads(out)


def step(env: ZenohVecEnv, steps: int) -> None:
    actions = np.zeros((env.num_envs, env.action_space.shape[0]), np.float32)
    for _ in range(steps):
        env.step(actions)


# --------------------------------------------------------------------------- real workers
def test_status_shows_the_worker_slots_in_use_and_the_learner_stepping(worker, capsys) -> None:
    worker(capacity=8)
    env, learner_endpoint = learner(worker.namespace, worker.endpoints, 3)
    try:
        env.reset()
        step(env, 20)
        endpoints = [*worker.endpoints, learner_endpoint]
        snapshot = status_json(capsys, worker.namespace, endpoints)
        [w] = snapshot["workers"]
        assert (w["worker_id"], w["capacity"], w["slots_in_use"], w["sessions"]) == ("w0", 8, 3, 1)
        assert w["problem"] is None and w["env_steps_total"] >= 3 * 20
        [lr] = snapshot["learners"]
        assert (lr["learner_id"], lr["num_envs"], lr["preset"]) == (env.learner_id, 3, "pattern_base")
        assert [(s["worker_id"], s["envs"]) for s in lr["sessions"]] == [("w0", 3)]
        assert lr["env_steps_total"] == 3 * 20 and lr["env_steps_per_s"] > 0
        assert lr["lost_workers"] == 0 and lr["moved_envs"] == 0 and lr["problem"] is None

        code, text = status_cli(capsys, worker.namespace, endpoints)
        assert code == 0
        worker_line = next(line for line in text.splitlines() if line.startswith("w0 "))
        assert "3/8" in worker_line.split()
        learner_line = next(line for line in text.splitlines() if line.startswith(env.learner_id))
        assert "w0:3" in learner_line.split() and "pattern_base" in learner_line.split()
    finally:
        env.close()


def test_workers_list_prints_the_status_workers_table(worker, capsys) -> None:
    worker(capacity=4)
    argv = ["workers", "list", "--namespace", worker.namespace, "--connect", worker.endpoints[0]]
    assert cli.main(argv) == 0
    lines = capsys.readouterr().out.splitlines()
    header = next(line for line in lines if line.startswith("worker "))
    assert header.split()[:4] == ["worker", "host", "version", "protocol"]
    assert next(line for line in lines if line.startswith("w0 ")).split()[5] == "0/4"
    assert not any(line.startswith("learners") for line in lines)


# --------------------------------------------------------------------------- fake workers
def test_a_worker_of_another_protocol_version_is_a_row_not_hidden(fake_workers, capsys) -> None:
    fake_workers(worker_id="w-new", capacity=4)
    fake_workers(worker_id="w-old", protocol_version=wire.PROTOCOL_VERSION + 1)
    snapshot = status_json(capsys, fake_workers.namespace, fake_workers.endpoints)
    rows = {w["worker_id"]: w for w in snapshot["workers"]}
    theirs, ours = wire.PROTOCOL_VERSION + 1, wire.PROTOCOL_VERSION
    problem = f"protocol v{theirs} (ours v{ours})"
    assert rows["w-old"] == {"worker_id": "w-old", "problem": problem, "protocol_version": theirs}
    assert rows["w-new"]["problem"] is None and rows["w-new"]["capacity"] == 4

    code, text = status_cli(capsys, fake_workers.namespace, fake_workers.endpoints)
    assert code == 0
    assert ["w-old", problem] in [line.split(None, 1) for line in text.splitlines()]
    argv = ["workers", "list", "--namespace", fake_workers.namespace, *[f for e in fake_workers.endpoints for f in ("--connect", e)]]
    assert cli.main(argv) == 0
    assert ["w-old", problem] in [line.split(None, 1) for line in capsys.readouterr().out.splitlines()]


def test_learners_without_a_readable_info_reply_are_rows(fake_workers, capsys) -> None:
    """A learner of another protocol version (its reply's header says ours + 1) and one of an
    older release (a liveliness token, no info queryable)."""
    fake_workers(capacity=4)
    ns, endpoint = fake_workers.namespace, f"tcp/127.0.0.1:{free_port()}"
    config = zenoh.Config.from_json5(json.dumps({"mode": "peer", "scouting": {"multicast": {"enabled": False}}, "listen": {"endpoints": [endpoint]}}))
    session = zenoh.open(config)
    info = wire.LearnerInfo("l-v2", "9.0.0", 2, "h", 1, "pattern_base", 1, [], 0, 0.0, 0, 0, 0, 1.0)
    payload = bytearray(wire.encode(info))
    theirs = wire.PROTOCOL_VERSION + 1
    payload[4:6] = theirs.to_bytes(2, "little")
    entities = [
        session.declare_queryable(keyexpr.learner_info(ns, "l-v2"), lambda q: q.reply(q.key_expr, bytes(payload))),
        session.liveliness().declare_token(keyexpr.learner_token(ns, "l-v2")),
        session.liveliness().declare_token(keyexpr.learner_token(ns, "l-old")),
    ]
    try:
        snapshot = status_json(capsys, ns, [*fake_workers.endpoints, endpoint])
        rows = {lr["learner_id"]: lr for lr in snapshot["learners"]}
        assert set(rows) == {"l-v2", "l-old"}
        problem = f"protocol v{theirs} (ours v{wire.PROTOCOL_VERSION})"
        assert rows["l-v2"] == {"learner_id": "l-v2", "problem": problem, "protocol_version": theirs}
        assert rows["l-old"]["problem"].startswith("liveliness token, but no info reply")
    finally:
        for entity in entities:
            entity.undeclare()
        session.close()


def test_json_shape_and_the_learner_leaving(fake_workers, capsys) -> None:
    fake_workers(capacity=4)
    fake_workers(capacity=4)
    env, learner_endpoint = learner(fake_workers.namespace, fake_workers.endpoints, 6)
    endpoints = [*fake_workers.endpoints, learner_endpoint]
    try:
        env.reset()
        step(env, 5)
        snapshot = status_json(capsys, fake_workers.namespace, endpoints)
    finally:
        env.close()
    assert set(snapshot) == {"namespace", "time_unix_s", "protocol_version", "workers", "learners"}
    assert snapshot["namespace"] == fake_workers.namespace and snapshot["protocol_version"] == wire.PROTOCOL_VERSION
    assert abs(snapshot["time_unix_s"] - time.time()) < 60
    assert [w["worker_id"] for w in snapshot["workers"]] == ["w0", "w1"]
    assert all(set(w) == WORKER_KEYS for w in snapshot["workers"])
    assert sum(w["slots_in_use"] for w in snapshot["workers"]) == 6
    [lr] = snapshot["learners"]
    assert set(lr) == LEARNER_KEYS
    assert sorted(s["worker_id"] for s in lr["sessions"]) == ["w0", "w1"]
    assert all(set(s) == {"worker_id", "session_id", "envs"} for s in lr["sessions"])
    assert sum(s["envs"] for s in lr["sessions"]) == 6 and lr["env_steps_total"] == 30
    after = status_json(capsys, fake_workers.namespace, fake_workers.endpoints)
    assert after["learners"] == [] and all(w["slots_in_use"] == 0 for w in after["workers"])


def test_watch_refreshes_until_ctrl_c(fake_workers, capsys, monkeypatch) -> None:
    fake_workers(capacity=4)
    sleeps: list[float] = []
    real_sleep = time.sleep

    def sleep(seconds: float) -> None:
        if seconds != 0.5:  # the first look's polling
            real_sleep(seconds)
            return
        sleeps.append(seconds)
        if len(sleeps) == 2:
            raise KeyboardInterrupt

    monkeypatch.setattr(status.time, "sleep", sleep)
    code, out = status_cli(capsys, fake_workers.namespace, fake_workers.endpoints, "--watch", "0.5")
    assert code == 0 and sleeps == [0.5, 0.5]
    assert out.count(f">> [status] namespace {fake_workers.namespace!r}") == 2
    assert out.count("\nw0 ") == 2


def test_nothing_answering_is_exit_code_1(capsys) -> None:
    code, out = status_cli(capsys, unique_namespace("empty"), [], "--wait-s", "0.3", "--timeout-s", "0.2")
    assert code == 1
    assert "workers (0)" in out and "learners (0)" in out


# --------------------------------------------------------------------------- pieces
def test_the_meter_reports_the_rate_over_the_last_window() -> None:
    assert RATE_WINDOW_S == 5.0 and SAMPLE_PERIOD_S == 0.5  # the numbers below assume these
    meter = StepMeter(0.0)
    assert meter.env_steps_per_s(0.0) == 0.0
    rates = {}
    for tick in range(1, 41):  # 20 s sampled every 0.5 s: 100 steps/s for 10 s, then none
        now = tick * SAMPLE_PERIOD_S
        if now <= 10.0:
            meter.env_steps_total += 50
        meter.sample(now)
        meter.sample(now + 0.1)  # too soon after the last kept sample: ignored
        rates[now] = meter.env_steps_per_s(now)
    assert meter.env_steps_total == 1000
    assert rates[2.0] == pytest.approx(100.0)  # the window reaches back to the start
    assert rates[10.0] == pytest.approx(100.0)
    assert rates[12.5] == pytest.approx(50.0)  # 250 steps in the 5 s from 7.5 s
    assert rates[15.0] == 0.0 and rates[20.0] == 0.0


def test_plain_tables_align_columns_and_keep_note_rows_whole() -> None:
    ours = wire.PROTOCOL_VERSION
    info = wire.WorkerInfo("w-long-name", "0.1.0", ours, "h", 2, 64, 60, [], [], "", [], "", 1, 10, 12345.6, 0, 0, 0, 3700.0)
    text = namespace_view.plain(namespace_view.workers_table([info, namespace_view.Unreadable("w9", "protocol v3 (ours v1)", 3)]))
    lines = text.splitlines()
    assert lines[0] == "workers (2)"
    assert lines[1].index("host") == lines[2].index(" h ") + 1
    assert lines[2].split() == ["w-long-name", "h", "0.1.0", f"v{ours}", "2", "4/64", "1", "12,346", "0", "1h01m"]
    assert lines[3] == "w9".ljust(len("w-long-name")) + "  protocol v3 (ours v1)"


def _info(cls, **given):
    """A ``cls`` (a wire info message) with ``given`` fields and the golden message's others."""
    from lookout_test_support import GOLDEN_DIR

    golden = {wire.WorkerInfo: "worker_info", wire.LearnerInfo: "learner_info"}[cls]
    return wire.replace(wire.decode((GOLDEN_DIR / f"{golden}.bin").read_bytes()), **given)


def test_wire_strings_are_shown_literally_never_as_rich_markup() -> None:
    """Ids, hosts, versions, presets and problems come from peers: a peer naming itself
    ``[bold red]x[/]`` is printed as exactly that, not as a bold red ``x``."""
    import io

    from rich.console import Console

    evil = "[bold red]x[/]"
    worker = _info(wire.WorkerInfo, worker_id=f"w{evil}", host=f"h{evil}", version=f"v{evil}", capacity=4)
    learner = _info(
        wire.LearnerInfo, learner_id=f"l{evil}", host=f"lh{evil}", version=f"lv{evil}", preset=f"p{evil}",
        sessions=[wire.LearnerSession(f"s{evil}", 0, 2)],
    )
    snapshot = namespace_view.Snapshot(
        "ns", time.time(), [worker, namespace_view.Unreadable(f"u{evil}", f"why{evil}")], [learner, namespace_view.Unreadable(f"ul{evil}", "silent")]
    )
    out = namespace_view.Output(as_json_lines=False)
    buffer = io.StringIO()
    out.console, out.rich = Console(file=buffer, force_terminal=True, color_system="truecolor", width=400), True
    out.show(snapshot, namespace_view.tables(snapshot))
    text = buffer.getvalue()
    for shown in ["w", "h", "v", "u", "why", "l", "lh", "lv", "p", "ul"]:
        assert f"{shown}{evil}" in text, (shown, text)
    assert f"s{evil}:2" in text  # the learner's placement, worker:envs
    assert "\x1b[1;31m" not in text  # nothing was made bold red
