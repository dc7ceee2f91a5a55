"""The Python key expressions equal the Rust ones: checked against the table in the docs of
``proto/src/keyexpr.rs``, the one definition."""

from __future__ import annotations

import re

import pytest

from lookout.wire import keyexpr

from lookout_test_support import REPO_ROOT

PLACEHOLDERS = {"<ns>": "ns", "<wid>": "w1", "<lid>": "l1", "<sid>": "42", "<rid>": "r7"}


def rust_table() -> list[tuple[str, str]]:
    text = (REPO_ROOT / "proto" / "src" / "keyexpr.rs").read_text()
    return re.findall(r"^//! \| \[`(\w+)`\]\s*\| `([^`]+)`", text, re.MULTILINE)


def test_the_rust_table_is_found() -> None:
    assert len(rust_table()) >= 16


@pytest.mark.parametrize(("name", "template"), rust_table())
def test_every_rust_key_has_the_same_python_shape(name: str, template: str) -> None:
    args = [PLACEHOLDERS[p] for p in re.findall(r"<\w+>", template)]
    args = [42 if a == "42" else a for a in args]
    expected = template
    for placeholder, value in PLACEHOLDERS.items():
        expected = expected.replace(placeholder, value)
    assert getattr(keyexpr, name)(*args) == expected


def test_segments_are_validated_with_the_bad_character_named() -> None:
    for good in ("default", "run-1", "host_a.worker.3"):
        assert keyexpr.validate_segment(good) == good
    with pytest.raises(ValueError, match="empty"):
        keyexpr.validate_segment("")
    for bad, char in (("a/b", "/"), ("*", "*"), ("a b", " "), ("é", "é")):
        with pytest.raises(ValueError, match=re.escape(repr(char))):
            keyexpr.validate_segment(bad)


def test_token_keys_parse_back_to_their_ids() -> None:
    assert keyexpr.parse_worker_token("ns", keyexpr.worker_token("ns", "w-1")) == "w-1"
    assert keyexpr.parse_learner_token("ns", keyexpr.learner_token("ns", "l.2")) == "l.2"
    for key in (keyexpr.worker_token("other", "w"), keyexpr.learner_token("ns", "w"),
                keyexpr.worker_info("ns", "w"), keyexpr.worker_tokens("ns")):
        assert keyexpr.parse_worker_token("ns", key) is None, key
