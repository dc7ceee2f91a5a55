"""The commands layer: what the ``lookout`` command line runs, on top of :mod:`lookout.client`.

- :mod:`lookout.commands.cli`: the ``lookout`` entry point, put together from the commands;
- :mod:`lookout.commands.options`: how a command declares its arguments (a dataclass whose
  fields are its flags) and :class:`~lookout.commands.options.ZenohOptions`, the
  ``--namespace``/``--connect``/``--config`` every command that reaches workers takes
  (:class:`~lookout.commands.options.LearnerOptions` adds ``--learner-id`` for those that
  open sessions on them);
- one module per command: :mod:`~lookout.commands.train` (with the PPO presets of
  :mod:`~lookout.commands.ppo_presets` and the ``--algo`` table of
  :mod:`~lookout.commands.algos`, whose shipped hyperparameters live in :mod:`lookout.zoo`),
  :mod:`~lookout.commands.evaluate` (with :mod:`~lookout.commands.paired`, its paired
  comparisons, and :mod:`~lookout.commands.eval_file`, what its result files say about
  themselves to the commands that read them),
  :mod:`~lookout.commands.export`, :mod:`~lookout.commands.experiment` (its shipped grids in
  ``grids/``), :mod:`~lookout.commands.status` and :mod:`~lookout.commands.workers` (both
  show :mod:`~lookout.commands.namespace_view`);
- :mod:`lookout.commands.bench` and :mod:`lookout.commands.report`: the two commands made of
  several modules.
"""
