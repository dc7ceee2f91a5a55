"""``lookout acl``: the rules give each credential only its own id's keys (checked with Zenoh's
own key-expression inclusion, the test the access control applies), Zenoh accepts the config
it writes, the shipped ``docs/zenoh/router-acl.json5`` is its output, and its files and
refusals. ``tests/security/test_acl_identity.py`` runs the config against real processes."""

from __future__ import annotations

import json
import shlex
import stat
from pathlib import Path

import pytest
import zenoh

from lookout.commands import acl, cli
from lookout.wire import keyexpr
from lookout_test_support import REPO_ROOT, free_port

NS = "lab"
TEMPLATE = REPO_ROOT / "docs" / "zenoh" / "router-acl.json5"


def allows(uses: keyexpr.Uses, side: str, message: str, key: str) -> bool:
    """Whether ``uses`` lets ``message`` on ``key`` pass on ``side``, as the router decides:
    some allowed key expression includes it."""
    return any(zenoh.KeyExpr(pattern).includes(zenoh.KeyExpr(key)) for pattern in getattr(uses, side).get(message, ()))


def own_keys(ns: str, wid: str, lid: str, sid: int = 1) -> dict[str, list[str]]:
    """What worker ``wid`` and learner ``lid`` send on, by message: what nobody else may."""
    return {
        "put": [
            keyexpr.step_results(ns, wid, lid, sid), keyexpr.step_errors(ns, wid, lid, sid),
            keyexpr.worker_goodbye(ns, wid), keyexpr.step_actions(ns, wid, lid, sid),
        ],
        "reply": [keyexpr.worker_control(ns, wid), keyexpr.worker_info(ns, wid), keyexpr.learner_info(ns, lid)],
        "declare_queryable": [keyexpr.worker_control(ns, wid), keyexpr.worker_info(ns, wid), keyexpr.learner_info(ns, lid)],
        "liveliness_token": [keyexpr.worker_token(ns, wid), keyexpr.learner_token(ns, lid)],
        "declare_subscriber": [
            keyexpr.step_actions_all(ns, wid), keyexpr.step_actions(ns, wid, lid, sid),
            keyexpr.learner_step_results(ns, lid), keyexpr.learner_step_errors(ns, lid),
        ],
    }


OTHERS = [keyexpr.worker_uses(NS, "w1"), keyexpr.learner_uses(NS, "mallory"), keyexpr.learner_uses(NS, "w0")]


@pytest.mark.parametrize("uses", OTHERS, ids=["worker w1", "learner mallory", "learner named w0"])
def test_no_credential_may_send_on_another_ids_keys(uses: keyexpr.Uses) -> None:
    for message, keys in own_keys(NS, "w0", "victim").items():
        for key in keys:
            assert not allows(uses, "sends", message, key), f"{message} on {key}"


@pytest.mark.parametrize("uses", OTHERS, ids=["worker w1", "learner mallory", "learner named w0"])
def test_no_credential_receives_another_ids_data(uses: keyexpr.Uses) -> None:
    for key in (keyexpr.step_actions(NS, "w0", "victim", 1), keyexpr.step_results(NS, "w0", "victim", 1),
                keyexpr.step_errors(NS, "w0", "victim", 1)):
        assert not allows(uses, "receives", "put", key), key
    assert not allows(uses, "receives", "query", keyexpr.worker_control(NS, "w0"))


def test_each_side_may_do_what_it_does() -> None:
    worker, learner = keyexpr.worker_uses(NS, "w0"), keyexpr.learner_uses(NS, "victim")
    for message, key in [
        ("put", keyexpr.step_results(NS, "w0", "victim", 7)), ("put", keyexpr.worker_goodbye(NS, "w0")),
        ("reply", keyexpr.worker_control(NS, "w0")), ("liveliness_token", keyexpr.worker_token(NS, "w0")),
        ("declare_subscriber", keyexpr.step_actions_all(NS, "w0")),
        ("declare_liveliness_subscriber", keyexpr.learner_tokens(NS)),
    ]:
        assert allows(worker, "sends", message, key), (message, key)
    assert not allows(worker, "sends", "reply", keyexpr.worker_infos(NS)), "a wildcard answer names no worker"
    assert allows(worker, "receives", "query", keyexpr.worker_infos(NS)), "or the query would wait for it"
    for message, key in [
        ("put", keyexpr.step_actions(NS, "w3", "victim", 2)), ("query", keyexpr.worker_control(NS, "w3")),
        ("query", keyexpr.worker_infos(NS)), ("query", keyexpr.learner_infos(NS)),
        ("declare_subscriber", keyexpr.learner_step_results(NS, "victim")),
        ("declare_subscriber", keyexpr.worker_goodbyes(NS)), ("liveliness_token", keyexpr.learner_token(NS, "victim")),
        ("reply", keyexpr.learner_info(NS, "victim")), ("liveliness_query", keyexpr.worker_tokens(NS)),
    ]:
        assert allows(learner, "sends", message, key), (message, key)
    assert allows(learner, "receives", "put", keyexpr.step_results(NS, "w3", "victim", 2))
    assert allows(learner, "receives", "reply", keyexpr.worker_info(NS, "w3"))
    assert not allows(learner, "sends", "query", keyexpr.namespace_all(NS))
    for uses in (worker, learner):
        assert all(key.startswith(f"lookout/{NS}/") for side in (uses.sends, uses.receives) for keys in side.values() for key in keys)


def test_the_router_config_is_what_zenoh_accepts(tmp_path: Path) -> None:
    assert cli.main(["acl", "--namespace", NS, "--worker", "w0", "--learner", "alice", "--out", str(tmp_path),
                     "--listen", f"tcp/127.0.0.1:{free_port()}"]) == 0
    config = zenoh.Config.from_file(str(tmp_path / acl.ROUTER_FILE))
    session = zenoh.open(config)  # access control that does not parse fails here
    session.close()
    policies = json.loads(config.get_json("access_control/policies"))
    assert [p["subjects"] for p in policies] == [["worker-w0"], ["learner-alice"]]


def test_the_shipped_template_is_the_generators_output(tmp_path: Path) -> None:
    first = TEMPLATE.read_text().splitlines()[0]
    command = first.split("`")[1]
    argv = shlex.split(command)
    assert argv[:2] == ["lookout", "acl"] and "--no-credentials" in argv
    assert cli.main([*argv[1:], "--out", str(tmp_path)]) == 0
    assert (tmp_path / acl.ROUTER_FILE).read_text() == TEMPLATE.read_text(), (
        f"docs/zenoh/router-acl.json5 is out of date: run `{command} --out docs/zenoh`"
    )


def test_credentials_are_private_and_kept(tmp_path: Path) -> None:
    argv = ["acl", "--worker", "w0", "--learner", "alice=alice", "--out", str(tmp_path), "--router", "tcp/10.0.0.2:7447"]
    assert cli.main(argv) == 0
    users = acl.read_users(tmp_path / acl.USERS_FILE)
    assert set(users) == {"worker-w0", "alice"} and all(len(pw) >= 20 for pw in users.values())
    for name in (acl.USERS_FILE, "worker-w0.json5", "learner-alice.json5"):
        assert stat.S_IMODE((tmp_path / name).stat().st_mode) == 0o600, name
    client = zenoh.Config.from_file(str(tmp_path / "learner-alice.json5"))
    assert json.loads(client.get_json("connect/endpoints")) == ["tcp/10.0.0.2:7447"]
    assert json.loads(client.get_json("transport/auth/usrpwd/user")) == "alice"
    assert cli.main([*argv, "--learner", "bob"]) == 0
    again = acl.read_users(tmp_path / acl.USERS_FILE)
    assert {k: again[k] for k in users} == users and "learner-bob" in again


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--worker", "w/0"], "'/'"),
        (["--worker", "w0", "--worker", "w0"], "given twice"),
        (["--worker", "w0=bad:login"], "':'"),
        (["--worker", "w0=same", "--learner", "l0=same"], "both a worker's and a learner's"),
        ([], "no --worker and no --learner"),
        (["--worker", "w0", "--tls-key", "k.pem"], "--tls-key and --tls-cert go together"),
    ],
)
def test_bad_arguments_are_refused_by_name(tmp_path: Path, capsys, extra: list[str], needle: str) -> None:
    assert cli.main(["acl", "--out", str(tmp_path), *extra]) == 2
    assert needle in capsys.readouterr().err


def test_the_client_endpoint_defaults_to_loopback_for_every_interface() -> None:
    assert acl.client_endpoints(["tcp/0.0.0.0:7447", "tls/[::]:7448", "tls/10.1.2.3:7447"]) == [
        "tcp/127.0.0.1:7447", "tls/127.0.0.1:7448", "tls/10.1.2.3:7447",
    ]


def test_a_router_with_a_key_listens_on_quic_and_its_clients_connect_there(tmp_path: Path, capsys) -> None:
    keys = ["--tls-key", "router.key", "--tls-cert", "router.pem", "--tls-ca", "ca.pem"]
    assert cli.main(["acl", "--worker", "w0", "--out", str(tmp_path), *keys]) == 0
    router = zenoh.Config.from_file(str(tmp_path / acl.ROUTER_FILE))
    worker = zenoh.Config.from_file(str(tmp_path / "worker-w0.json5"))
    assert json.loads(router.get_json("listen/endpoints")) == ["quic/0.0.0.0:7447"]
    assert json.loads(worker.get_json("connect/endpoints")) == ["quic/127.0.0.1:7447"]
    assert json.loads(worker.get_json("transport/link/tls/root_ca_certificate")) == "ca.pem"
    assert "warning" not in capsys.readouterr().err


@pytest.mark.parametrize(("where", "written_to", "key"), [
    ("--listen", acl.ROUTER_FILE, "listen/endpoints"),
    ("--router", "worker-w0.json5", "connect/endpoints"),
])
def test_a_tls_endpoint_is_written_as_asked_with_a_warning_naming_the_upstream_race(
    tmp_path: Path, capsys, where: str, written_to: str, key: str
) -> None:
    argv = ["acl", "--worker", "w0", "--out", str(tmp_path), where, "tls/10.0.0.2:7447"]
    assert cli.main(argv) == 0
    err = capsys.readouterr().err
    assert ">> [acl] warning: tls/10.0.0.2:7447: " in err and "eclipse-zenoh/zenoh#2557" in err and "quic/" in err
    config = zenoh.Config.from_file(str(tmp_path / written_to))
    assert json.loads(config.get_json(key)) == ["tls/10.0.0.2:7447"]
