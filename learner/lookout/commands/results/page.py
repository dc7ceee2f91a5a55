"""A results page's generated blocks: found by their markers, made from the records they name,
written back or compared.

A block is everything between an opening marker and the next ``<!-- end generated -->``::

    <!-- generated: KIND from RECORD[, RECORD ...] [with KEY=VALUE[, KEY=VALUE ...]] -->
    ...made by `lookout results`, never typed...
    <!-- end generated -->

- ``KIND``: a key of :data:`lookout.commands.results.blocks.KINDS`.
- ``RECORD``: ``[LABEL =] PATH[ + PATH ...]``, a path relative to the root (the repository's,
  where ``lookout results`` is run): a ``report.json``, a ``lookout eval --paired-out`` file, or
  eval files (several joined by ``+``, or a folder of them). ``LABEL`` names a sensitivity row
  (default: the record's folder name). Records may go on lines of their own inside the marker.
- ``with``: the kind's options (:data:`~lookout.commands.results.blocks.KIND_OPTIONS`); a list
  value is space-separated (``baselines=track-search random``).

Whatever is outside the blocks is the page's prose and is never touched.
"""

from __future__ import annotations

import difflib
import re
from dataclasses import dataclass
from pathlib import Path

from lookout.commands.results.blocks import KIND_OPTIONS, KINDS, BlockError
from lookout.commands.results.records import Record, RecordError, load

OPEN = re.compile(r"<!--\s*generated:(?P<spec>.*?)-->", re.DOTALL)
CLOSE = "<!-- end generated -->"
SPEC = re.compile(r"\s*(?P<kind>[\w-]+)\s+from\s+(?P<records>.*?)(?:\s+with\s+(?P<options>.*?))?\s*", re.DOTALL)


class PageError(ValueError):
    """A page whose markers cannot be read, or a block that cannot be made; names the page,
    line and block."""


@dataclass(frozen=True)
class Block:
    """One generated block of a page."""

    kind: str
    #: ``(label, paths)`` of each record, as the marker names them (label ``""``: none given).
    records: list[tuple[str, list[str]]]
    options: dict[str, str]
    #: The marker's text after ``generated:``, whitespace collapsed: the block's name in messages.
    name: str
    line: int
    #: Offsets of the block's body (between the markers) in the page text.
    start: int
    end: int

    def where(self, page: Path | str) -> str:
        return f"{page} line {self.line}, block '{self.name}'"


def parse_spec(spec: str) -> tuple[str, list[tuple[str, list[str]]], dict[str, str]]:
    """``(kind, records, options)`` of a marker's text, else :class:`ValueError` saying why."""
    match = SPEC.fullmatch(spec)
    if match is None:
        raise ValueError("expected 'KIND from RECORD[, RECORD ...] [with KEY=VALUE, ...]'")
    kind = match["kind"]
    if kind not in KINDS:
        raise ValueError(f"unknown kind {kind!r} (the kinds: {', '.join(KINDS)})")
    records = []
    for entry in filter(None, (e.strip() for e in re.split(r"[,\n]", match["records"]))):
        label, _, paths = entry.rpartition("=")
        files = [p.strip() for p in paths.split("+") if p.strip()]
        if not files:
            raise ValueError(f"record {entry!r} names no file")
        records.append((label.strip(), files))
    if not records:
        raise ValueError("names no record")
    options = {}
    for pair in filter(None, (p.strip() for p in (match["options"] or "").split(","))):
        key, equals, value = pair.partition("=")
        if not equals or key.strip() not in KIND_OPTIONS[kind]:
            allowed = ", ".join(sorted(KIND_OPTIONS[kind])) or "none"
            raise ValueError(f"option {pair!r}: a {kind} block takes KEY=VALUE with KEY one of: {allowed}")
        options[key.strip()] = value.strip()
    return kind, records, options


def blocks(text: str, page: Path | str) -> list[Block]:
    """The generated blocks of a page's text, in order."""
    found, at = [], 0
    while (opening := OPEN.search(text, at)) is not None:
        stray_close(text, at, opening.start(), page)
        line = text.count("\n", 0, opening.start()) + 1
        name = " ".join(opening["spec"].split())
        close = text.find(CLOSE, opening.end())
        nested = OPEN.search(text, opening.end(), close if close >= 0 else len(text))
        if close < 0 or nested is not None:
            raise PageError(f"{page} line {line}, block '{name}': no '{CLOSE}' before the next marker or the end of the page")
        try:
            kind, records, options = parse_spec(opening["spec"])
        except ValueError as err:
            raise PageError(f"{page} line {line}, block '{name}': {err}") from None
        found.append(Block(kind, records, options, name, line, opening.end(), close))
        at = close + len(CLOSE)
    stray_close(text, at, len(text), page)
    return found


def stray_close(text: str, start: int, end: int, page: Path | str) -> None:
    """:class:`PageError` if an end marker stands between ``start`` and ``end`` (outside any block)."""
    stray = text.find(CLOSE, start, end)
    if stray >= 0:
        raise PageError(f"{page} line {text.count(chr(10), 0, stray) + 1}: '{CLOSE}' without a marker before it")


def body(block: Block, root: Path, cache: dict[tuple, Record], page: Path | str) -> str:
    """The text between a block's markers, made from its records (a blank line each side)."""
    try:
        records = []
        for label, paths in block.records:
            key = tuple(paths)
            if key not in cache:
                cache[key] = load(" + ".join(paths), [root / p for p in paths])
            records.append((label or default_label(root, paths), cache[key]))
        made = KINDS[block.kind](records, block.options)
    except (RecordError, BlockError) as err:
        raise PageError(f"{block.where(page)}: {err}") from None
    return "\n\n" + made.strip("\n") + "\n\n"


def default_label(root: Path, paths: list[str]) -> str:
    """A record's row label when the marker gives none: the folder it is (eval files), else the
    folder its first file is in (``docs/results/exposure_1ms/report.json``: ``exposure_1ms``)."""
    first = Path(paths[0])
    return first.name if (root / first).is_dir() else first.parent.name or first.name


@dataclass(frozen=True)
class Regenerated:
    """A page's text with every block made from its records, and the blocks that changed."""

    text: str
    #: ``(block, its text as it was, as made)`` of each block that differed.
    changed: list[tuple[Block, str, str]]
    blocks: list[Block]


def regenerate(text: str, root: Path, page: Path | str = "page") -> Regenerated:
    """Every block of ``text`` made again from its records (:class:`PageError` on the first that cannot be)."""
    cache: dict[tuple, Record] = {}
    parts, changed, at = [], [], 0
    found = blocks(text, page)
    for block in found:
        made = body(block, root, cache, page)
        old = text[block.start : block.end]
        if made != old:
            changed.append((block, old, made))
        parts += [text[at : block.start], made]
        at = block.end
    return Regenerated("".join(parts) + text[at:], changed, found)


def diff(block: Block, old: str, new: str, page: Path | str) -> str:
    """A unified diff of a block, as it is on the page against as its records make it."""
    lines = difflib.unified_diff(
        old.strip("\n").splitlines(keepends=True), new.strip("\n").splitlines(keepends=True),
        fromfile=f"{block.where(page)} (on the page)", tofile=f"{block.where(page)} (from its records)",
    )
    return "".join(line if line.endswith("\n") else line + "\n" for line in lines)
