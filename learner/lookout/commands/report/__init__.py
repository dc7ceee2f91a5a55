"""``lookout report``: :mod:`~lookout.commands.report.command` writes the folder from the
inputs sorted out by :mod:`~lookout.commands.run_evals`, the numbers of
:mod:`~lookout.commands.report.data`, the figures of :mod:`~lookout.commands.report.figures`
(the episode from :mod:`~lookout.commands.report.episode_frames`) and the text of
:mod:`~lookout.commands.report.markdown`."""
