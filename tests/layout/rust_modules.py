"""The module graph of each Rust crate of the workspace, read from its sources: an edge from a
top-level module to another when it names it through ``crate::`` (a ``use`` or a path in
code). Tests are left out, a test may use anything: ``#[cfg(test)]`` items and the files of
test modules (``tests.rs``, anything under a ``tests/`` folder of ``src``)."""

from __future__ import annotations

import re
from pathlib import Path

IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def strip_comments_and_tests(text: str) -> str:
    """``text`` without comments, string literals and ``#[cfg(test)]`` items."""
    text = re.sub(r"//[^\n]*", "", text)
    text = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    text = re.sub(r'"(?:\\.|[^"\\])*"', '""', text)
    out, i = [], 0
    while True:
        at = text.find("#[cfg(test)]", i)
        if at < 0:
            out.append(text[i:])
            return "".join(out)
        out.append(text[i:at])
        brace, semi = text.find("{", at), text.find(";", at)
        if semi >= 0 and (brace < 0 or semi < brace):
            i = semi + 1
            continue
        depth, j = 0, brace
        while j < len(text):
            depth += {"{": 1, "}": -1}.get(text[j], 0)
            j += 1
            if depth == 0:
                break
        i = j


def used_tree(text: str, start: int) -> list[str]:
    """The first segments of every path in the ``use`` tree starting at ``text[start:]``
    (just after ``crate::``)."""
    if text[start] != "{":
        match = IDENT.match(text, start)
        return [match.group()] if match else []
    names, depth, expect = [], 0, True
    for match in re.finditer(r"\{|\}|,|::|[A-Za-z_][A-Za-z0-9_]*", text[start:]):
        token = match.group()
        if token == "{":
            depth += 1
            expect = depth == 1
        elif token == "}":
            depth -= 1
            if depth == 0:
                return names
        elif token == ",":
            expect = depth == 1
        elif token == "::":
            expect = False
        elif expect and depth == 1:
            names.append(token)
            expect = False
    return names


def crate_modules(src: Path) -> dict[str, Path]:
    """Top-level module name -> its file (``foo.rs`` or ``foo/mod.rs``), the crate root as ``crate``."""
    modules = {"crate": src / "lib.rs" if (src / "lib.rs").exists() else src / "main.rs"}
    for path in src.iterdir():
        if path.suffix == ".rs" and path.stem not in ("lib", "main"):
            modules[path.stem] = path
        elif path.is_dir() and (path / "mod.rs").exists():
            modules[path.name] = path / "mod.rs"
    return modules


def module_files(src: Path, name: str, root: Path) -> list[Path]:
    """Every file of top-level module ``name`` (its submodules' files too)."""
    if name == "crate":
        return [root]
    folder = src / name
    if not folder.is_dir():
        return [root]
    return [root] + sorted(p for p in folder.rglob("*.rs") if p != root and p.name != "tests.rs" and "tests" not in p.relative_to(folder).parts[:-1])


def graph(src: Path) -> dict[str, set[str]]:
    """Top-level module -> the crate's other top-level modules it names."""
    modules = crate_modules(src)
    edges: dict[str, set[str]] = {}
    for name, root in modules.items():
        found: set[str] = set()
        for path in module_files(src, name, root):
            text = strip_comments_and_tests(path.read_text())
            for match in re.finditer(r"\bcrate::", text):
                found.update(used_tree(text, match.end()))
        edges[name] = {m for m in found if m in modules and m not in (name, "crate")}
    edges.pop("crate")
    return edges
