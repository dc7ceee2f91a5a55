"""The options of the ``lookout`` commands, declared once: each command's arguments are the
fields of its own dataclass, and its parser is built from them.

- :func:`option` makes a dataclass field a command-line flag (and says, where the rules below
  do not fit, its flag name or other ``argparse`` keywords: ``choices``, ``metavar``,
  ``nargs``, ``const``, ``type``). Its help is the field's docstring, the one text a Python
  caller and ``--help`` both read (reST markup dropped; :func:`field_docs`); an option without
  one is an error. Fields made without :func:`option` are for Python callers only.
- :class:`ZenohOptions`: ``--namespace``, ``--connect`` and ``--config``, where the workers
  are; the arguments of every command that reaches workers extend it.
  :class:`LearnerOptions` adds ``--learner-id``, the id under which a command that holds
  sessions on workers (``train``, ``eval``, ``experiment``, ``bench``, ``report``) opens them,
  ``--torch-threads``, the CPU threads its policy may use, and ``--torch-capability``, the
  width of torch's kernels (:mod:`lookout.commands.torch_pin`).
- :class:`Command`: a command's name, help, arguments dataclass and run function;
  :func:`add_command` adds its parser, :func:`arguments` turns what the parser read back
  into the dataclass.

How a field becomes a flag: ``--<field-name>`` with ``-`` for ``_``; a ``bool`` defaulting to
False is ``--<name>`` (``store_true``), one defaulting to True is ``--no-<name>``
(``store_false``, helped by "do not" and its docstring, which says what True does); ``list[T]`` is repeatable (``append`` of ``T``) unless the option gives its
own ``type`` (which then reads the whole list from one argument); ``T | None`` reads a ``T``;
``positional=True`` makes it a positional argument named after the field. The flags of
:class:`ZenohOptions` (and :class:`LearnerOptions`) come after a command's own.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import functools
import inspect
import re
import types
import typing
from collections.abc import Callable
from dataclasses import MISSING, dataclass
from pathlib import Path
from typing import Any

from lookout.commands.eval_file import action_modes_problem
from lookout.commands.torch_pin import CAPABILITIES
from lookout.wire import keyexpr

#: The ``dataclasses.field`` metadata key of an option.
_OPTION = "lookout.option"


def option(
    default: Any = MISSING,
    *,
    factory: Callable[[], Any] | None = None,
    flag: str | None = None,
    positional: bool = False,
    **argparse_kwargs: Any,
) -> Any:
    """A dataclass field that is a command-line flag (see the module docs)."""
    spec = {"flag": flag, "positional": positional, "argparse": argparse_kwargs}
    return dataclasses.field(default=default, default_factory=MISSING if factory is None else factory, metadata={_OPTION: spec})


# --------------------------------------------------------------------------- converters
def count(text: str) -> int:
    """An integer written as a number of any form, ``5e6`` included."""
    return int(float(text))


def comma_counts(text: str) -> list[int]:
    """``"1,8,64"`` -> ``[1, 8, 64]``."""
    return [int(n) for n in text.split(",") if n.strip()]


def action_modes(text: str) -> list[str]:
    """``"mean,sampled"`` -> ``["mean", "sampled"]``: the action modes to evaluate a model in,
    each once, else an ``argparse`` error naming the value."""
    modes = [mode.strip() for mode in text.split(",")]
    problem = action_modes_problem(modes)
    if problem is not None:
        raise argparse.ArgumentTypeError(f"{text!r} {problem}")
    return modes


def file_text(path: str) -> str:
    """The contents of the file at ``path``."""
    return Path(path).read_text()


def positive_count(text: str) -> int:
    """An integer of at least 1, else an ``argparse`` error naming the value."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number of at least 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected at least 1, got {value}")
    return value


def key_segment(text: str) -> str:
    """``text`` if it is one key segment (``[A-Za-z0-9_.-]+``, as a learner or worker id must
    be), else an ``argparse`` error naming the first bad character."""
    try:
        return keyexpr.validate_segment(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


# --------------------------------------------------------------------------- shared options
@dataclass(kw_only=True)
class ZenohOptions:
    """Where a command finds its workers: the options every command that reaches them takes."""

    namespace: str | None = option(keyexpr.DEFAULT_NAMESPACE)
    """Zenoh key namespace of the workers, lookout/<ns>/ (``None`` only where a command gives it a
    meaning)."""
    connect: list[str] = option(factory=list, metavar="ENDPOINT")
    """Zenoh endpoint to connect to, a router or a worker on another host, e.g. tcp/10.0.0.2:7447
    (repeatable)."""
    zenoh_config: str | None = option(None, flag="--config")
    """Zenoh config file (JSON5: TLS, logins, ...)."""


@dataclass(kw_only=True)
class LearnerOptions(ZenohOptions):
    """:class:`ZenohOptions` of a command that is a learner (opens sessions on workers), and
    the learner id it opens them under."""

    learner_id: str | None = option(None, type=key_segment, metavar="ID")
    """Learner id of this command's sessions and liveliness token, a key segment [A-Za-z0-9_.-];
    with the per-identity access control of ``lookout acl``, the id its --config logs in as.
    The command opens its envs one after the other, never two at once (default, ``None``: a new
    <host>-<pid>-<random> for each, :func:`lookout.client.vec_env.default_learner_id`)."""
    torch_threads: int | None = option(None, type=positive_count, metavar="N")
    """CPU threads of torch in this command, set before it runs (default, ``None``: torch's, one
    per core; lookout experiment: the grid's torch_threads). Learners that share a host should
    split its cores: torch's threads spin while they wait for work, and two learners on 2 cores
    with the default both ran 11x slower than with 1 each (docs/operations.md)."""
    torch_capability: str | None = option(None, choices=list(CAPABILITIES))
    """Pin torch's CPU kernels to this width (ATEN_CPU_CAPABILITY, ONEDNN_MAX_CPU_ISA) before
    torch runs an operation, so hosts whose widest kernels differ run the same ones
    (docs/operations.md, Reproducible training; :func:`lookout.commands.torch_pin.pin_capability`);
    refused on a CPU without it (default, ``None``: the widest the CPU has, or what
    ATEN_CPU_CAPABILITY in the environment says; lookout experiment: the grid's
    torch_capability)."""


# --------------------------------------------------------------------------- parsers
@dataclass(frozen=True)
class Command:
    """One ``lookout`` subcommand."""

    name: str
    help: str
    #: Its arguments: a dataclass whose :func:`option` fields are its flags.
    args: type
    #: Runs it; returns the exit code.
    run: Callable[[Any], int]


def _options(cls: type) -> list[tuple[dataclasses.Field, dict[str, Any]]]:
    """The option fields of ``cls``: its own first, then those of :class:`LearnerOptions`
    (which holds those of :class:`ZenohOptions`)."""
    shared = {f.name for f in dataclasses.fields(LearnerOptions)}
    found = [(f, f.metadata[_OPTION]) for f in dataclasses.fields(cls) if _OPTION in f.metadata]
    return sorted(found, key=lambda item: item[0].name in shared)


def _value_type(hint: Any) -> tuple[Any, bool]:
    """``(the type of one value, whether the field is a list)`` of a resolved type hint."""
    if isinstance(hint, types.UnionType) or typing.get_origin(hint) is typing.Union:
        hint = next(arg for arg in typing.get_args(hint) if arg is not type(None))
    if typing.get_origin(hint) is list:
        return typing.get_args(hint)[0], True
    return hint, False


@functools.cache
def _class_bodies(source_file: str) -> dict[str, list[ast.stmt]]:
    """The body of each class the Python file defines, by qualified name (a class inside a
    function as ``f.<locals>.Name``); each file is parsed once."""
    bodies: dict[str, list[ast.stmt]] = {}

    def visit(nodes: list[ast.stmt], prefix: str) -> None:
        for node in nodes:
            if isinstance(node, ast.ClassDef):
                bodies[prefix + node.name] = node.body
                visit(node.body, f"{prefix}{node.name}.")
            elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                visit(node.body, f"{prefix}{node.name}.<locals>.")

    visit(ast.parse(Path(source_file).read_text()).body, "")
    return bodies


def _own_field_docs(cls: type) -> dict[str, str]:
    """The docstrings of the fields ``cls`` itself declares: the string statement right after
    each annotated assignment of its class body."""
    body = _class_bodies(inspect.getsourcefile(cls))[cls.__qualname__]
    return {
        node.target.id: inspect.cleandoc(after.value.value)
        for node, after in zip(body, body[1:])
        if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)
        and isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant) and isinstance(after.value.value, str)
    }


def field_docs(cls: type) -> dict[str, str]:
    """The docstring of each field of dataclass ``cls`` that has one, a subclass's over its
    base's."""
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if dataclasses.is_dataclass(klass):
            docs.update(_own_field_docs(klass))
    return docs


#: reST a docstring may hold: ``literal``, :role:`target` or :role:`~path.target`.
_REST = re.compile(r"``(?P<literal>[^`]+)``|:[a-z]+:`~?(?:[\w.]*\.)?(?P<target>[^`.]+)`")


def plain_help(doc: str) -> str:
    """``doc`` as ``argparse`` help: its reST markup dropped (a role keeps its target's last
    name), its lines joined, ``%`` escaped."""
    text = _REST.sub(lambda m: m["literal"] or m["target"], doc)
    return " ".join(text.split()).replace("%", "%%")


def add_flags(parser: argparse.ArgumentParser, cls: type) -> None:
    """Adds the flags of the option fields of dataclass ``cls`` to ``parser``, each helped by
    its docstring; a ``TypeError`` names an option that has none."""
    hints = typing.get_type_hints(cls)
    docs = field_docs(cls)
    for f, spec in _options(cls):
        if f.name not in docs:
            raise TypeError(f"option {cls.__name__}.{f.name} has no docstring, the help of its flag")
        kwargs = dict(spec["argparse"], help=plain_help(docs[f.name]))
        value_type, is_list = _value_type(hints[f.name])
        default = f.default_factory() if f.default_factory is not MISSING else f.default
        if spec["positional"]:
            kwargs.setdefault("type", value_type)
            parser.add_argument(f.name, **kwargs)
            continue
        name = spec["flag"] or "--" + f.name.replace("_", "-")
        if value_type is bool:
            if default:
                name = spec["flag"] or "--no-" + f.name.replace("_", "-")
                kwargs["help"] = "do not " + kwargs["help"][:1].lower() + kwargs["help"][1:]
            kwargs["action"] = "store_false" if default else "store_true"
        else:
            if spec["flag"]:  # as argparse would name the value after the flag
                kwargs.setdefault("metavar", spec["flag"].lstrip("-").replace("-", "_").upper())
            if is_list and "type" not in kwargs:
                kwargs.update(action="append", type=value_type if value_type is not str else None)
            elif "type" not in kwargs and value_type is not str:
                kwargs["type"] = value_type
        parser.add_argument(name, dest=f.name, default=default, **kwargs)


def add_command(subparsers: Any, command: Command) -> argparse.ArgumentParser:
    """The parser of ``command`` in ``subparsers``, its flags from ``command.args``."""
    parser = subparsers.add_parser(command.name, help=command.help)
    add_flags(parser, command.args)
    parser.set_defaults(lookout_command=command)
    return parser


def arguments(cls: type, parsed: argparse.Namespace) -> Any:
    """The ``cls`` instance of what a parser built by :func:`add_flags` read; fields that are
    not options keep their defaults."""
    return cls(**{f.name: getattr(parsed, f.name) for f, _ in _options(cls)})
