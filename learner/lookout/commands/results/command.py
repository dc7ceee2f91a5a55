"""``lookout results [PAGE] [--check]``: make every generated block of a markdown page (default
``docs/results.md``) again from the records its marker names, and write the page; with
``--check``, write nothing and exit 1 with a diff naming each block whose text differs from what
its records make (so a typed or stale number fails CI), 0 when none does.

Markers and record paths: :mod:`lookout.commands.results.page`; the kinds of block (headline,
levels, sensitivity, provenance): :mod:`lookout.commands.results.blocks`. Record paths are
relative to ``--root`` (default: the current directory, the repository's root when run from it).
Exit 2: a page or record that cannot be read, or a block that cannot be made, named.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

from lookout.commands.options import Command, option
from lookout.commands.results.page import PageError, diff, regenerate


#: The page ``lookout results`` makes when given none.
DEFAULT_PAGE = Path("docs/results.md")


def progress(message: str) -> None:
    print(f">> [results] {message}", file=sys.stderr, flush=True)


@dataclass(kw_only=True)
class ResultsArgs:
    """Arguments of ``lookout results``."""

    page: Path | None = option(None, positional=True, nargs="?")
    """The markdown page whose generated blocks to make (default, ``None``: docs/results.md); its
    prose outside the markers is never touched."""
    check: bool = option(False)
    """Compare instead of write: exit 1 with a diff of each block that differs from its records."""
    root: Path = option(Path("."))
    """The folder the markers' record paths are relative to."""


def run(args: ResultsArgs) -> int:
    if args.page is None:
        args.page = DEFAULT_PAGE
    try:
        text = args.page.read_text()
        result = regenerate(text, args.root, args.page)
    except (OSError, PageError) as err:
        progress(f"error: {err}")
        return 2
    if args.check:
        for block, old, new in result.changed:
            sys.stdout.write(diff(block, old, new, args.page))
        if result.changed:
            progress(f"{len(result.changed)} of {len(result.blocks)} block(s) differ from their records: "
                     + "; ".join(block.where(args.page) for block, _, _ in result.changed) + f" (`lookout results {args.page}` rewrites them)")
            return 1
        progress(f"{args.page}: {len(result.blocks)} block(s), each as its records make it")
        return 0
    if result.changed:
        args.page.write_text(result.text)
    for block, _, _ in result.changed:
        progress(f"made {block.where(args.page)}")
    progress(f"{args.page}: {len(result.changed)} of {len(result.blocks)} block(s) rewritten")
    return 0


COMMAND = Command("results", "make the tables of a results page (docs/results.md) from the records its markers name; --check compares", ResultsArgs, run)
