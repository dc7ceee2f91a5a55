"""Cross-component tests (a package, so the conftest modules of the folders do not collide)."""
