"""The client layer: the learner's side of the workers, over Zenoh.

- :mod:`lookout.client.vec_env`: :class:`~lookout.client.vec_env.ZenohVecEnv`, the SB3
  ``VecEnv`` (spaces from the workers, auto-reset infos, fault tolerance);
- :mod:`lookout.client.fleet`: its sessions across the workers (discovery, placement with a
  bounded capacity wait, reset, reopening after a worker is lost), with
  :mod:`~lookout.client.session`, :mod:`~lookout.client.placement` and
  :mod:`~lookout.client.rebalance`;
- :mod:`lookout.client.transport`: the one module that talks Zenoh (session, liveliness,
  queries) and builds the Zenoh config;
- :mod:`lookout.client.infos`, :mod:`lookout.client.meter`, :mod:`lookout.client.overrides`:
  SB3 info dicts, the learner's step rate, env overrides as TOML;
- :mod:`lookout.client.local_workers`: ``lookout-worker`` daemons started on this host;
- :mod:`lookout.client.gym_env` and :mod:`lookout.client.sim_presets`: one env as a gymnasium
  env, registered per simulation preset.

It builds on :mod:`lookout.wire` and imports nothing from :mod:`lookout.commands`.
"""
