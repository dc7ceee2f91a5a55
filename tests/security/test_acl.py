"""Access control by namespace (``docs/zenoh/worker-acl.json5``): alice, allowed only
``lookout/team-a/**``, cannot see, step or close a ``team-b`` session on the worker, and bob's
learner in ``team-b`` steps on unaffected. The same forged step sent with bob's login does
reach the worker, so what keeps alice out is the access control."""

from __future__ import annotations

import time

import numpy as np
import zenoh

from lookout import wire
from lookout.wire import keyexpr

BOB = 'usrpwd: { user: "bob", password: "change-me-bob" },'
ALICE = 'usrpwd: { user: "alice", password: "change-me-alice" },'
LEARNER = "bob-learner"
#: Fleet numbers a learner's sessions from 1: bob's only session.
SESSION = 1


def dropped_messages(env) -> int:
    (info,) = [i for i in env.transport.worker_infos(2.0) if isinstance(i, wire.WorkerInfo)]
    return info.dropped_messages


def test_a_user_cannot_touch_another_namespaces_sessions(lab_worker, learner_config, open_env, step_zeros):
    env = open_env(learner_config("learner-usrpwd.json5", lab_worker), "team-b", learner_id=LEARNER)
    step_zeros(env, 3)
    dropped = dropped_messages(env)
    actions_key = keyexpr.step_actions("team-b", lab_worker.worker_id, LEARNER, SESSION)
    # Both carry a capability nobody was given: the worker drops the step (counted) and refuses the close.
    stale_step = wire.encode(wire.StepRequest(SESSION, 1, bytes(16), np.zeros(env.num_envs * env.action_space.shape[0], np.float32)))
    close = wire.encode(wire.CloseRequest(LEARNER, SESSION, bytes(16)))
    mark = lab_worker.log_mark()

    alice = zenoh.open(zenoh.Config.from_file(str(learner_config("learner-usrpwd.json5", lab_worker, {BOB: ALICE}))))
    try:
        assert list(alice.liveliness().get(keyexpr.worker_tokens("team-b"), timeout=1.0)) == []
        assert list(alice.get(keyexpr.worker_infos("team-b"), timeout=1.0)) == []
        alice.put(actions_key, stale_step)
        control = keyexpr.worker_control("team-b", lab_worker.worker_id)
        assert [r.ok for r in alice.get(control, payload=close, timeout=1.0)] == []
    finally:
        alice.close()
    line = lab_worker.wait_for_log(f"is unauthorized to Put (ingress) on {actions_key}", since=mark)
    assert "Username(alice)" in line, line

    step_zeros(env, 3)
    assert dropped_messages(env) == dropped, "alice's step reached the worker"

    bob = zenoh.open(zenoh.Config.from_file(str(learner_config("learner-usrpwd.json5", lab_worker))))
    try:
        bob.put(actions_key, stale_step)
        deadline = time.monotonic() + 5.0
        while dropped_messages(env) == dropped and time.monotonic() < deadline:
            time.sleep(0.05)
    finally:
        bob.close()
    assert dropped_messages(env) == dropped + 1, "the forged step did not reach the worker even with bob's login"
    (info,) = [i for i in env.transport.worker_infos(2.0) if isinstance(i, wire.WorkerInfo)]
    assert info.forged_messages == 1, "the worker counts the step without the session's capability as forged"
    # ...and answers it with nothing: the owner's training goes on undisturbed.
    step_zeros(env, 2)
    assert env._fleet.foreign_step_errors == 0
