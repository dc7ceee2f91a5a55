"""No module of a Rust crate depends on itself through others: each crate's top-level modules
form a layered graph (read from ``crate::`` paths; ``rust_modules``), so a module can be read,
changed and tested from the bottom up."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from lookout_test_support import REPO_ROOT

sys.path.insert(0, str(Path(__file__).parent))
from rust_modules import graph  # noqa: E402

sys.path.insert(0, str(REPO_ROOT / "learner" / "tests"))
from test_layers import cycles  # noqa: E402

CRATES = sorted(p.parent for p in REPO_ROOT.glob("*/Cargo.toml") if (p.parent / "src").is_dir()) + sorted(
    p.parent for p in REPO_ROOT.glob("*/*/Cargo.toml") if (p.parent / "src").is_dir() and "target" not in p.parts
)


@pytest.mark.parametrize("crate", CRATES, ids=lambda p: str(p.relative_to(REPO_ROOT)))
def test_the_modules_of_a_crate_have_no_cycle(crate: Path) -> None:
    assert cycles(graph(crate / "src")) == []


def test_the_graph_sees_a_use_tree_and_a_path() -> None:
    proto = graph(REPO_ROOT / "proto" / "src")
    assert "error" in proto["codec"], "use crate::error::{DecodeError, MAX_MESSAGE_BYTES}"
    assert {"kind", "error"} <= proto["step"]


def test_a_cycle_through_a_use_tree_and_a_path_is_found(tmp_path) -> None:
    src = tmp_path / "src"
    (src / "b").mkdir(parents=True)
    (src / "lib.rs").write_text("mod a;\nmod b;\n")
    (src / "a.rs").write_text("use crate::{b::Thing, c};\n// crate::d in a comment is no edge\n")
    (src / "b" / "mod.rs").write_text("mod inner;\n")
    (src / "b" / "inner.rs").write_text("fn f() { crate::a::g() }\n#[cfg(test)]\nmod tests { use crate::c; }\n")
    (src / "c.rs").write_text("")
    assert graph(src) == {"a": {"b", "c"}, "b": {"a"}, "c": set()}
    assert cycles(graph(src)) == [["a", "b"]]
