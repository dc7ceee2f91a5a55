"""TLS 1.3 between learners and a worker, inside QUIC (``quic/`` endpoints; Zenoh's ``tls/``
link is not used: ``docs/operations.md``, "Why not tls/"), with ``docs/zenoh/worker-tls.json5`` and
``learner-tls.json5`` (and their mutual-TLS variants): a learner with the CA steps; plain TCP,
a learner without the CA, or (mutual TLS) without a certificate of its own gets no link, and
the worker's log says why where a link reached it."""

from __future__ import annotations

import errno
import socket

import numpy as np
import pytest
import zenoh

from lookout.wire.errors import NoWorkersFound

CA_LINE = 'root_ca_certificate: "/etc/lookout/tls/ca.pem",'
#: What the worker's log names a refused QUIC link by.
QUIC_ACCEPTOR = "zenoh_link_commons::quic::unicast: QUIC acceptor failed"


@pytest.fixture(scope="module")
def tls_worker(start_worker):
    return start_worker("worker-tls.json5", "team-a")


@pytest.fixture(scope="module")
def mtls_worker(start_worker):
    return start_worker("worker-mtls.json5", "team-a")


def test_a_learner_with_the_ca_steps_over_tls(tls_worker, learner_config, open_env, step_zeros):
    env = open_env(learner_config("learner-tls.json5", tls_worker), tls_worker.namespace)
    rewards = step_zeros(env, 3)
    assert rewards.shape == (2,) and np.isfinite(rewards).all()
    tls_worker.wait_for_log("session opened")


@pytest.mark.parametrize(
    ("case", "replace", "worker_says"),
    [
        # The worker listens on UDP: a TCP connection is refused before it reaches Zenoh.
        ("plain tcp", {'["quic/': '["tcp/'}, None),
        # The learner refuses the worker's certificate and says why as it closes the connection.
        ("no CA", {CA_LINE: ""}, "invalid peer certificate: UnknownIssuer"),
    ],
)
@pytest.mark.parametrize("mode", ["client", "peer"])
def test_a_learner_without_tls_or_the_ca_gets_no_link(
    tls_worker, learner_config, open_env, mode, case, replace, worker_says
):
    config = learner_config("learner-tls.json5", tls_worker, {**replace, 'mode: "client"': f'mode: "{mode}"'})
    mark = tls_worker.log_mark()
    if mode == "client":
        # A client has one way in: Zenoh refuses to open the session and names the endpoint.
        with pytest.raises(zenoh.ZError, match=r"Unable to connect to any of .*127\.0\.0\.1:%d" % tls_worker.port):
            open_env(config, tls_worker.namespace)
    else:
        # A peer opens its session and keeps retrying in the background: no worker shows up.
        with pytest.raises(NoWorkersFound, match=tls_worker.namespace):
            open_env(config, tls_worker.namespace, finds_nothing=True)
    if worker_says is None:
        # The worker listens on UDP alone: no TCP listener at its port refuses the connection.
        with socket.socket() as sock:
            assert sock.connect_ex(("127.0.0.1", tls_worker.port)) == errno.ECONNREFUSED
        return
    line = tls_worker.wait_for_log(worker_says, since=mark)
    assert "WARN" in line and QUIC_ACCEPTOR in line, line


def test_mutual_tls_needs_the_learners_certificate(mtls_worker, learner_config, open_env, step_zeros):
    env = open_env(learner_config("learner-mtls.json5", mtls_worker), mtls_worker.namespace)
    assert step_zeros(env, 2).shape == (2,)
    mark = mtls_worker.log_mark()
    with pytest.raises(zenoh.ZError, match="Unable to connect"):
        open_env(learner_config("learner-tls.json5", mtls_worker), mtls_worker.namespace)
    line = mtls_worker.wait_for_log(QUIC_ACCEPTOR, since=mark)
    assert "peer sent no certificates" in line, line


def test_a_learner_of_another_namespace_sees_no_worker(tls_worker, learner_config, open_env):
    """Without access control a namespace is a naming convention: a learner that connects
    fine but asks for another namespace finds nothing (test_acl.py enforces it)."""
    with pytest.raises(NoWorkersFound, match="team-b"):
        open_env(learner_config("learner-tls.json5", tls_worker), "team-b", finds_nothing=True)
