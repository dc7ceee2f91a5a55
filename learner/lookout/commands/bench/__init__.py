"""``lookout bench``: :mod:`~lookout.commands.bench.command` runs the sweep, each cell is
measured by :mod:`~lookout.commands.bench.cell` (also ``python -m`` in another network
namespace, wired by :mod:`~lookout.commands.bench.netns`), and
:mod:`~lookout.commands.bench.results` turns the numbers into tables and a plot."""
