"""What a namespace holds, as an operator sees it: a :class:`Snapshot` of its workers and
learners from their info queryables, and its tables (a rich table on a terminal, plain
fixed-width text otherwise, or JSON). ``lookout status`` (:mod:`lookout.commands.status`) shows
them live, ``lookout workers list`` (:mod:`lookout.commands.workers`) the workers table. Looking
declares no learner token: workers never mistake the tool for a learner.

- **Workers**, from their info queryables (``WorkerInfo``): host, version, protocol, cores,
  slots in use of the capacity, sessions, env-steps/s, dropped data-plane messages, uptime. A
  reply that does not decode is a row as well, with the worker id of its liveliness token and
  why: a worker of another protocol version reads ``protocol v2 (ours v1)``. A worker whose
  token is present but whose info query goes unanswered is listed as such.
- **Learners**, from the info queryables of their ``ZenohVecEnv`` (``LearnerInfo``): host, pid,
  version, preset, envs and the workers they run on, env-steps/s over the last few seconds
  (:mod:`lookout.client.meter`), env steps taken, dropped step replies, workers lost, envs moved by
  rebalancing, uptime. A learner with a liveliness token but no info reply (a release before
  the info queryable, or a hung process) is listed as such.
"""

from __future__ import annotations

import json
import os
import secrets
import sys
import time
from dataclasses import dataclass
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from lookout.commands.options import ZenohOptions
from lookout import wire
from lookout.wire import PROTOCOL_VERSION
from lookout.wire.errors import DecodeError, ProtocolVersionMismatch

if TYPE_CHECKING:
    from lookout.client.transport import Transport

#: How long each info query waits for answers, seconds (most arrive within milliseconds; a
#: hung worker's never does).
DEFAULT_TIMEOUT_S = 1.0
#: How often the first look repeats its queries until two looks agree, seconds.
POLL_S = 0.25


@dataclass
class Unreadable:
    """A worker or learner seen without a readable info reply, and what is wrong."""

    peer_id: str
    problem: str
    #: The protocol version it speaks, when that is what is wrong.
    protocol_version: int | None = None


@dataclass
class Snapshot:
    """Everything one look at a namespace found."""

    namespace: str
    time_unix_s: float
    workers: list[wire.WorkerInfo | Unreadable]
    learners: list[wire.LearnerInfo | Unreadable]

    def is_empty(self) -> bool:
        return not (self.workers or self.learners)

    def shape(self) -> tuple[list[tuple[str, str]], list[tuple[str, str]]]:
        """Who was seen and how (read, or what was wrong), without the numbers."""

        def who(items: list[Any], id_key: str) -> list[tuple[str, str]]:
            return [(x.peer_id, x.problem) if isinstance(x, Unreadable) else (getattr(x, id_key), "") for x in items]

        return who(self.workers, "worker_id"), who(self.learners, "learner_id")


# --------------------------------------------------------------------------- looking
def unreadable(err: DecodeError, peer_id: str) -> Unreadable:
    """The row of a peer whose info reply raised ``err``."""
    if isinstance(err, ProtocolVersionMismatch):
        return Unreadable(peer_id, f"protocol v{err.theirs} (ours v{err.ours})", err.theirs)
    return Unreadable(peer_id, f"unreadable info reply: {str(err).splitlines()[0]}")


def _rows(
    answers: list[Any], tokens: set[str], ask: Callable[[str], list[Any]], id_of: Callable[[Any], str], silent: str
) -> dict[str, Any]:
    """Rows by peer id: the readable ``answers`` of a wildcard query, then, for every token
    without one, the answer to a query of that peer alone (``ask(id)``): peers answer on the
    key queried, so only that attributes an undecodable reply. ``silent``: the problem of a
    token whose peer does not answer."""
    rows = {id_of(a): a for a in answers if not isinstance(a, DecodeError)}
    for peer_id in sorted(tokens - rows.keys()):
        own = ask(peer_id)
        if not own:
            rows[peer_id] = Unreadable(peer_id, silent)
        elif isinstance(own[0], DecodeError):
            rows[peer_id] = unreadable(own[0], peer_id)
        else:
            rows[peer_id] = own[0]
    return rows


def look(transport: Transport, timeout_s: float, learners: bool = True) -> Snapshot:
    """One snapshot of ``transport``'s namespace; ``learners=False`` looks at the workers
    only. Peers are found by their liveliness tokens and by their info replies (a peer with a
    reply but no token is shown too)."""
    workers = _rows(
        transport.worker_infos(timeout_s),
        transport.worker_tokens(timeout_s),
        lambda wid: transport.worker_infos(timeout_s, wid),
        lambda info: info.worker_id,
        f"liveliness token, but no info reply within {timeout_s:g} s",
    )
    found: dict[str, Any] = {}
    if learners:
        found = _rows(
            transport.learner_infos(timeout_s),
            transport.learner_tokens(timeout_s),
            lambda lid: transport.learner_infos(timeout_s, lid),
            lambda info: info.learner_id,
            "liveliness token, but no info reply (an older lookout, or hung)",
        )
    return Snapshot(
        transport.namespace, time.time(), [workers[k] for k in sorted(workers)], [found[k] for k in sorted(found)]
    )


def first_look(transport: Transport, timeout_s: float, wait_s: float, learners: bool = True) -> Snapshot:
    """:func:`look` repeated every :data:`POLL_S` until two looks in a row see the same peers
    in the same state and something answers, or ``wait_s`` passes: a fresh Zenoh session
    finds its peers one by one, and may see a peer's token before its info queryable."""
    deadline = time.monotonic() + wait_s
    snapshot = look(transport, timeout_s, learners)
    while time.monotonic() < deadline:
        time.sleep(POLL_S)
        previous, snapshot = snapshot, look(transport, timeout_s, learners)
        if not snapshot.is_empty() and snapshot.shape() == previous.shape():
            break
    return snapshot


# --------------------------------------------------------------------------- tables
@dataclass
class Table:
    """A titled table of text cells; a row shorter than the columns is ``(id, note)``."""

    title: str
    columns: list[tuple[str, str]]  # (header, "left" | "right")
    rows: list[list[str]]


def _count(n: float) -> str:
    return f"{n:,.0f}"


def _duration(seconds: float) -> str:
    s = int(seconds)
    if s < 60:
        return f"{s}s"
    if s < 3600:
        return f"{s // 60}m{s % 60:02d}s"
    return f"{s // 3600}h{s % 3600 // 60:02d}m"


def _protocol(version: int) -> str:
    return f"v{version}" if version == PROTOCOL_VERSION else f"v{version} (ours v{PROTOCOL_VERSION})"


def workers_table(workers: list[wire.WorkerInfo | Unreadable]) -> Table:
    """The workers table (also ``lookout workers list``)."""
    columns = [
        ("worker", "left"), ("host", "left"), ("version", "left"), ("protocol", "left"), ("cores", "right"),
        ("slots used/cap", "right"), ("sessions", "right"), ("env-steps/s", "right"), ("dropped", "right"),
        ("uptime", "right"),
    ]
    rows = []
    for w in workers:
        if isinstance(w, Unreadable):
            rows.append([w.peer_id, w.problem])
            continue
        rows.append([
            w.worker_id, w.host, w.version, _protocol(w.protocol_version), str(w.cores),
            f"{w.capacity - w.free_slots}/{w.capacity}", str(w.sessions), _count(w.env_steps_per_s),
            _count(w.dropped_messages), _duration(w.uptime_s),
        ])
    return Table("workers", columns, rows)


def _placement(sessions: list[wire.LearnerSession]) -> str:
    envs: dict[str, int] = {}
    for s in sessions:
        envs[s.worker_id] = envs.get(s.worker_id, 0) + s.envs
    return " ".join(f"{wid}:{n}" for wid, n in sorted(envs.items())) or "-"


#: The learners table's column of where the envs run, ``worker:envs`` pairs (may wrap).
PLACEMENT_COLUMN = "on workers"


def learners_table(learners: list[wire.LearnerInfo | Unreadable]) -> Table:
    """The learners table: ``lost`` counts workers lost, ``moved`` envs moved by rebalancing."""
    columns = [
        ("learner", "left"), ("host", "left"), ("pid", "right"), ("version", "left"), ("preset", "left"),
        ("envs", "right"), (PLACEMENT_COLUMN, "left"), ("env-steps/s", "right"), ("env steps", "right"),
        ("dropped", "right"), ("lost", "right"), ("moved", "right"), ("uptime", "right"),
    ]
    rows = []
    for lr in learners:
        if isinstance(lr, Unreadable):
            rows.append([lr.peer_id, lr.problem])
            continue
        rows.append([
            lr.learner_id, lr.host, str(lr.pid), lr.version, lr.preset, str(lr.num_envs), _placement(lr.sessions),
            _count(lr.env_steps_per_s), _count(lr.env_steps_total), _count(lr.dropped_messages),
            str(lr.lost_workers), str(lr.moved_envs), _duration(lr.uptime_s),
        ])
    return Table("learners", columns, rows)


def plain(table: Table) -> str:
    """``table`` as fixed-width text: a title line, a header, one line per row."""
    full = [r for r in table.rows if len(r) == len(table.columns)]
    widths = [max([len(h)] + [len(r[i]) for r in full]) for i, (h, _) in enumerate(table.columns)]
    widths[0] = max([widths[0]] + [len(r[0]) for r in table.rows])

    def line(cells: list[str]) -> str:
        if len(cells) < len(table.columns):
            return "  ".join([cells[0].ljust(widths[0]), *cells[1:]]).rstrip()
        parts = [c.rjust(w) if a == "right" else c.ljust(w) for c, w, (_, a) in zip(cells, widths, table.columns)]
        return "  ".join(parts).rstrip()

    body = [line(r) for r in table.rows] or ["(none)"]
    return "\n".join([f"{table.title} ({len(table.rows)})", line([h for h, _ in table.columns]), *body])


def rich_table(table: Table) -> Any:
    """``table`` as a ``rich.table.Table``; note rows are yellow. Every cell is a
    ``rich.text.Text``, never markup: ids, hosts, versions, presets and problems came over the
    network, and a worker calling itself ``[bold red]x[/]`` is shown as exactly that."""
    from rich.table import Table as RichTable
    from rich.text import Text

    out = RichTable(title=f"{table.title} ({len(table.rows)})", title_justify="left")
    for header, align in table.columns:
        out.add_column(header, justify=align, no_wrap=header != PLACEMENT_COLUMN)
    for row in table.rows:
        out.add_row(*[Text(cell) for cell in row], style="yellow" if len(row) < len(table.columns) else None)
    if not table.rows:
        out.caption, out.caption_justify = "(none)", "left"
    return out


def tables(snapshot: Snapshot) -> list[Table]:
    return [workers_table(snapshot.workers), learners_table(snapshot.learners)]


def heading(snapshot: Snapshot) -> str:
    stamp = time.strftime("%H:%M:%S", time.localtime(snapshot.time_unix_s))
    return f">> [status] namespace {snapshot.namespace!r} at {stamp} (protocol v{PROTOCOL_VERSION})"


def as_json(snapshot: Snapshot) -> dict[str, Any]:
    """The snapshot as JSON values: every info field, plus ``slots_in_use`` for a worker, and
    ``problem`` (null when the info was read)."""

    def row(item: Any, id_key: str) -> dict[str, Any]:
        if isinstance(item, Unreadable):
            return {id_key: item.peer_id, "problem": item.problem, "protocol_version": item.protocol_version}
        out = wire.as_dict(item)
        if isinstance(item, wire.WorkerInfo):
            out["slots_in_use"] = item.capacity - item.free_slots
        return out | {"problem": None}

    return {
        "namespace": snapshot.namespace,
        "time_unix_s": snapshot.time_unix_s,
        "protocol_version": PROTOCOL_VERSION,
        "workers": [row(w, "worker_id") for w in snapshot.workers],
        "learners": [row(lr, "learner_id") for lr in snapshot.learners],
    }


# --------------------------------------------------------------------------- output
class Output:
    """Where snapshots go: JSON lines, rich tables on a terminal (refreshed in place when
    watching), or plain text."""

    def __init__(self, as_json_lines: bool) -> None:
        from rich.console import Console

        self.json = as_json_lines
        self.console = Console(file=sys.stdout)
        self.rich = self.console.is_terminal and not as_json_lines
        self._live: Any = None

    def _renderable(self, snapshot: Snapshot, parts: list[Table]) -> Any:
        from rich.console import Group
        from rich.text import Text

        return Group(Text(heading(snapshot)), *[rich_table(t) for t in parts])

    def show(self, snapshot: Snapshot, parts: list[Table], live: bool = False) -> None:
        if self.json:
            print(json.dumps(as_json(snapshot)), flush=True)
        elif not self.rich:
            print("\n\n".join([heading(snapshot), *[plain(t) for t in parts]]) + "\n", flush=True)
        elif not live:
            self.console.print(self._renderable(snapshot, parts))
        elif self._live is None:
            from rich.live import Live

            self._live = Live(self._renderable(snapshot, parts), console=self.console, auto_refresh=False)
            self._live.start(refresh=True)
        else:
            self._live.update(self._renderable(snapshot, parts), refresh=True)

    def close(self) -> None:
        if self._live is not None:
            self._live.stop()


def open_transport(args: ZenohOptions) -> Transport:
    """A transport that looks at ``args.namespace`` without announcing itself as a learner."""
    from lookout.client.transport import Transport, make_config

    looker_id = f"status-{os.getpid()}-{secrets.token_hex(4)}"
    return Transport(args.namespace, looker_id, make_config(args.zenoh_config, args.connect), announce=False)
