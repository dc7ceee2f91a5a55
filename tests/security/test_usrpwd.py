"""User/password logins against ``docs/zenoh/users.txt`` (``worker-acl.json5``,
``learner-usrpwd.json5``): the right login steps; a wrong password, an unknown user or no login
gets no link, the learner's error names the endpoint that refused it (all Zenoh tells the
connecting side), and the worker's log says why."""

from __future__ import annotations

import pytest
import zenoh

from lookout.wire.errors import NoWorkersFound

BOB = 'usrpwd: { user: "bob", password: "change-me-bob" },'


def test_the_right_login_steps(lab_worker, learner_config, open_env, step_zeros):
    env = open_env(learner_config("learner-usrpwd.json5", lab_worker), "team-b")
    assert step_zeros(env, 3).shape == (2,)


@pytest.mark.parametrize(
    ("login", "worker_says"),
    [
        ('usrpwd: { user: "bob", password: "change-me-alice" },', "Invalid password."),
        ('usrpwd: { user: "mallory", password: "change-me-bob" },', "Invalid user."),
        ("", "Expected extension."),
    ],
    ids=["wrong password", "unknown user", "no login"],
)
def test_a_wrong_login_is_refused_and_the_worker_logs_why(lab_worker, learner_config, open_env, login, worker_says):
    config = learner_config("learner-usrpwd.json5", lab_worker, {BOB: login})
    mark = lab_worker.log_mark()
    with pytest.raises(zenoh.ZError, match=r"Unable to connect to any of .*quic/127\.0\.0\.1:%d" % lab_worker.port):
        open_env(config, "team-b")
    line = lab_worker.wait_for_log(worker_says, since=mark)
    assert "DEBUG zenoh_transport::unicast::establishment::accept: UsrPwd extension" in line, line


def test_a_peer_with_a_wrong_password_finds_no_worker(lab_worker, learner_config, open_env):
    """A peer-mode learner keeps retrying in the background, so it sees no worker instead."""
    wrong = 'usrpwd: { user: "bob", password: "wrong" },'
    config = learner_config("learner-usrpwd.json5", lab_worker, {BOB: wrong, 'mode: "client"': 'mode: "peer"'})
    mark = lab_worker.log_mark()
    with pytest.raises(NoWorkersFound, match="team-b"):
        open_env(config, "team-b", finds_nothing=True)
    lab_worker.wait_for_log("Invalid password.", since=mark)
