"""The version of the ``lookout`` package, in a module of its own so that every layer can read
it without importing the top-level package (which imports the client lazily)."""

__version__ = "0.1.0"
