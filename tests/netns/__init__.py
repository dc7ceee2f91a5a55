"""Multi-host tests in Linux network namespaces; see ``conftest.py`` for the topology."""
