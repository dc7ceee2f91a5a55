"""A learner process for ``test_learner_faults.py`` to kill: ``learner_proc.py <namespace>
<zenoh config JSON> <num_envs>`` opens a ``ZenohVecEnv`` with 50-step episodes, resets it,
prints ``ready <learner id>`` and then ``steps <n>`` after each vector step, stepping until it
is killed."""

from __future__ import annotations

import json
import sys

import numpy as np

from lookout import ZenohVecEnv


def main(argv: list[str]) -> None:
    namespace, config, num_envs = argv[0], json.loads(argv[1]), int(argv[2])
    env = ZenohVecEnv(num_envs, namespace=namespace, zenoh_config=config, seed=0, env_overrides={"episode_steps": 50})
    env.reset()
    print("ready", env.learner_id, flush=True)
    actions = np.zeros((num_envs, *env.action_space.shape), np.float32)
    steps = 0
    while True:
        env.step(actions)
        steps += 1
        print("steps", steps, flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
