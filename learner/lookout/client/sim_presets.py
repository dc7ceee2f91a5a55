"""The simulation preset names, for registering gymnasium ids before any worker is reached.

The presets themselves are defined in the Rust sim (``sim-server/sim/src/config/presets.rs``):
``<action>_<observation>[_maps]``. Registration has to happen at import time, without a worker
to ask, so the names are spelt out here once more; ``learner/tests/test_gym_env.py`` checks them
against what a real worker announces, so the two cannot drift apart.
"""

from __future__ import annotations

ACTIONS = ("pattern", "position", "velocity", "absolute")
OBSERVATIONS = ("base", "history", "demo")

#: Every preset a worker offers, the ``_maps`` (CNN) variants included.
PRESETS = tuple(f"{a}_{o}{m}" for a in ACTIONS for o in OBSERVATIONS for m in ("", "_maps"))


def gym_id(preset: str) -> str:
    """``pattern_base`` -> ``lookout/PatternBase-v0``."""
    return "lookout/" + "".join(part.capitalize() for part in preset.split("_")) + "-v0"
