"""The commands layer: what the ``lookout`` command line runs, on top of :mod:`lookout.client`.

- :mod:`lookout.commands.cli`: the ``lookout`` entry point;
- :mod:`lookout.commands.train` (with the PPO presets of :mod:`lookout.commands.ppo_presets`),
  :mod:`lookout.commands.evaluate`, :mod:`lookout.commands.export`,
  :mod:`lookout.commands.experiment` (grids in ``grids/``), :mod:`lookout.commands.status`;
- :mod:`lookout.commands.bench` and :mod:`lookout.commands.report`: the two commands made of
  several modules.
"""
