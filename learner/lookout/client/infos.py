"""SB3 info dicts from decoded step replies: the VecEnv auto-reset contract.

For every env, every step: ``info["TimeLimit.truncated"]`` (``truncated and not terminated``,
as SB3's ``DummyVecEnv`` sets it). For an env whose episode ended in the step (the worker
already reset it, so the step's observation is the new episode's first):

- ``info["terminal_observation"]``: the ended episode's last observation (an array, or a dict
  ``{"vec", "map"}`` with maps);
- ``info["episode"] = {"r": return, "l": length, "t": seconds since the VecEnv started}``,
  what SB3's ``Monitor`` writes, so ``ep_rew_mean`` / ``ep_len_mean`` are logged without one;
- ``info["lookout.metrics"]``: the episode's metrics, a dict of floats keyed by the names of
  the session's ``EnvSpec.metrics`` (what the env reports; empty when it reports none).

An env whose worker was lost gets ``info["lookout.worker_lost"] = True``, a truncation
(``TimeLimit.truncated = True``, so SB3 bootstraps from the value of ``terminal_observation``,
its last observation) and **no** ``"episode"``: a cut-short episode is not a sample of the
policy's return, and counting it would drag ``ep_rew_mean`` down after every fault.

Only the few envs whose episode ended touch Python objects beyond the list of dicts itself.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lookout.wire import EnvSpec, StepReplyView

TERMINAL_OBSERVATION = "terminal_observation"
TIME_LIMIT_TRUNCATED = "TimeLimit.truncated"
EPISODE = "episode"
METRICS = "lookout.metrics"
WORKER_LOST = "lookout.worker_lost"


def new_infos(num_envs: int) -> list[dict[str, Any]]:
    """One fresh info dict per env, ``TimeLimit.truncated`` False."""
    return [{TIME_LIMIT_TRUNCATED: False} for _ in range(num_envs)]


def terminal_rows(reply: StepReplyView, spec: EnvSpec) -> list[Any]:
    """The terminal observations of ``reply``'s ended episodes, one per ``EpisodeEnd`` row, as
    rows of one copied block (owned, writable arrays; a dict per row with maps)."""
    n = reply.episodes.shape[0]
    vec = reply.terminal_obs.reshape(n, spec.obs_dim).copy()
    if spec.map_shape is None:
        return list(vec)
    maps = reply.terminal_maps.reshape(n, *spec.map_shape).copy()
    return [{"vec": vec[k], "map": maps[k]} for k in range(n)]


def fill_episode_ends(
    infos: list[dict[str, Any]],
    reply: StepReplyView,
    env_indices: np.ndarray,
    spec: EnvSpec,
    elapsed_s: float,
) -> None:
    """Writes the ended episodes of one session's ``reply`` into ``infos`` (global indices).

    ``env_indices[slot]`` is the global index of the session's slot ``slot``.
    """
    rows = reply.episodes
    terminal = terminal_rows(reply, spec)
    names = [m.name for m in spec.metrics]
    values = reply.episode_metrics.reshape(rows.shape[0], len(names)).tolist()
    t = round(elapsed_s, 6)
    for k, (slot, length, ret, worker_lost) in enumerate(rows.tolist()):
        info = infos[int(env_indices[slot])]
        info[TIME_LIMIT_TRUNCATED] = bool(reply.truncated[slot]) and not bool(reply.terminated[slot])
        info[TERMINAL_OBSERVATION] = terminal[k]
        info[EPISODE] = {"r": float(ret), "l": int(length), "t": t}
        info[METRICS] = dict(zip(names, values[k], strict=True))
        if worker_lost:
            info[WORKER_LOST] = True


def fill_worker_lost(infos: list[dict[str, Any]], env_indices: np.ndarray, last_obs: Any) -> None:
    """Marks envs whose worker was lost: truncated, last observation as terminal, flagged.

    ``last_obs`` is the observation the learner returned for every env at the previous step
    (an array ``(N, obs_dim)`` or a dict of such arrays).
    """
    for i in env_indices.tolist():
        info = infos[i]
        info[TIME_LIMIT_TRUNCATED] = True
        if isinstance(last_obs, dict):
            info[TERMINAL_OBSERVATION] = {key: value[i].copy() for key, value in last_obs.items()}
        else:
            info[TERMINAL_OBSERVATION] = last_obs[i].copy()
        info[WORKER_LOST] = True
