"""What a user sees of long work: a progress line every :data:`EVERY_S` seconds when the
output is a log (a file or a pipe), where a progress bar would draw only its last frame; on a
terminal the commands keep their bars. One line says how far, how fast, how long to go, and
what the work reports (workers in use, the latest episodes' return and metrics)."""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable
from typing import IO, Any

#: Seconds between two progress lines (``LOOKOUT_PROGRESS_EVERY_S`` overrides it, e.g. for a
#: test that wants several lines from a short run).
EVERY_S = float(os.environ.get("LOOKOUT_PROGRESS_EVERY_S", "10"))


def on_terminal(stream: IO[str] | None = None) -> bool:
    """Whether ``stream`` (default: stderr) is a terminal, where a progress bar redraws in place."""
    stream = sys.stderr if stream is None else stream
    return bool(getattr(stream, "isatty", lambda: False)())


def duration(seconds: float) -> str:
    """``75`` -> ``1 min 15 s``; ``3725`` -> ``1 h 02 min``."""
    seconds = max(0, round(seconds))
    if seconds < 60:
        return f"{seconds} s"
    minutes, s = divmod(seconds, 60)
    if minutes < 60:
        return f"{minutes} min {s:02d} s"
    hours, minutes = divmod(minutes, 60)
    return f"{hours} h {minutes:02d} min"


class ProgressLog:
    """Prints ``>> [<command>] <done> / <total> <unit> (<pct>), <rate>/s, ETA <t>; <extras>``
    at most every ``every_s`` seconds (and once at :meth:`finish`) while ``done`` grows;
    ``extras()`` says what else to show (workers, the latest episodes)."""

    def __init__(
        self,
        command: str,
        total: int,
        unit: str,
        extras: Callable[[], str] = lambda: "",
        every_s: float | None = None,
        stream: IO[str] | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.command, self.total, self.unit, self.extras = command, max(1, total), unit, extras
        self.every_s = EVERY_S if every_s is None else every_s
        self.stream, self.clock = stream, clock
        self.started = self.last = clock()
        self.done = 0

    def update(self, done: int) -> None:
        """Records ``done`` units; prints a line when one is due."""
        self.done = done
        now = self.clock()
        if now - self.last >= self.every_s:
            self.last = now
            self._print(now)

    def finish(self) -> None:
        """The last line, whenever the previous one was."""
        self._print(self.clock())

    def line(self, now: float) -> str:
        elapsed = max(now - self.started, 1e-9)
        rate = self.done / elapsed
        eta = (self.total - self.done) / rate if rate > 0 else float("inf")
        pct = 100.0 * self.done / self.total
        text = f">> [{self.command}] {self.done:,} / {self.total:,} {self.unit} ({pct:.0f} %), {rate:,.0f} {self.unit}/s"
        text += f", {duration(elapsed)} in" + (f", ETA {duration(eta)}" if self.done < self.total and eta != float("inf") else "")
        extra = self.extras()
        return f"{text}; {extra}" if extra else text

    def _print(self, now: float) -> None:
        print(self.line(now), file=self.stream or sys.stderr, flush=True)


def episodes_summary(returns: list[float], metrics: list[dict[str, Any]], shown: int = 3) -> str:
    """``last 12 episode(s): return 8,310.2, upright_fraction 0.840, ...`` (means over the
    episodes that ended since the previous line; the first ``shown`` metrics every episode
    reports, in the env's order, which lists its headline metrics first)."""
    if not returns:
        return "no episode ended yet"
    parts = [f"return {sum(returns) / len(returns):,.1f}"]
    common = [name for name in (metrics[0] if metrics else {}) if all(name in m for m in metrics)]
    names = common[:shown]
    parts += [f"{name} {sum(float(m[name]) for m in metrics) / len(metrics):.3f}" for name in names]
    return f"last {len(returns)} episode(s): " + ", ".join(parts)
