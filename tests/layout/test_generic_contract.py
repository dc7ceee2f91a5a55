"""The generic layers know no soccer: the wire (``proto``), the worker contract and daemon, the
Rust client, the Python client and wire, and the generic commands name no word of the soccer
simulation. What an environment is about comes from the environment (its spec names its
metrics, its worker its profiles, scripted policies and evaluation overrides); a word of it
here is a rule kept twice. The soccer simulation (``sim-server/sim``), its worker
(``sim-server/soccer-worker``), deployment (``deploy``) and the experiment grids (data) may speak it."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
#: The generic layers, and the file kinds read in each.
GENERIC = {
    "proto/src": ".rs",
    "proto/python/src": ".rs",
    "sim-server/env-api/src": ".rs",
    "sim-server/worker/src": ".rs",
    "sim-server/client/src": ".rs",
    "learner/lookout/client": ".py",
    "learner/lookout/wire": ".py",
    "learner/lookout/commands": ".py",
}
#: Soccer words, case-insensitive; ``pan`` and ``tilt`` only as words (not in ``expand``).
SOCCER = re.compile(
    r"(?i)soccer|ball|robot|neck|wolfgang|kick|striker|goalie|bit-?bots|robocup|head[ -]polic|head[ -]behaviou?r"
    r"|(?<![a-z])(?:pan|tilt)(?![a-z])"
)


def soccer_lines(root: Path, suffix: str) -> list[str]:
    return [
        f"{path.relative_to(root)}:{number}: {line.strip()}"
        for path in sorted(root.rglob(f"*{suffix}"))
        for number, line in enumerate(path.read_text().splitlines(), 1)
        if SOCCER.search(line)
    ]


@pytest.mark.parametrize("layer", sorted(GENERIC))
def test_a_generic_layer_names_no_soccer_word(layer: str) -> None:
    root = REPO / layer
    assert root.is_dir(), f"{layer} is gone: update GENERIC"
    found = soccer_lines(root, GENERIC[layer])
    assert found == [], "soccer in a generic layer:\n" + "\n".join(found)


def test_the_word_list_finds_what_it_is_for(tmp_path: Path) -> None:
    sample = tmp_path / "sample.py"
    sample.write_text("mean_ball_confidence = 1\nexpand = spans = 2\nneck pan rad\nheader = 3\n")
    assert [line.split(": ", 1)[1] for line in soccer_lines(tmp_path, ".py")] == ["mean_ball_confidence = 1", "neck pan rad"]
