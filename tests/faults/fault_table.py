"""The fault table: one row per injected fault, what the learner saw, how long it took to
notice, and how many env steps it cost.

The tests add rows through the ``fault_table`` fixture (``tests/faults/conftest.py``); at the
end of the session the rows go to ``$LOOKOUT_FAULT_TABLE`` (JSON) and a markdown table next
to it (same name, ``.md``). Run as a script, this turns such a JSON file into the markdown
table again::

    .venv/bin/python tests/faults/fault_table.py out/faults.json

Columns:

- ``fault``: what was done, and to what;
- ``learner_saw``: the learner's own words (its ``lookout.fleet`` log line) or what SB3 got;
- ``detection_s``: seconds from the fault to the learner (or, for a learner fault, the worker)
  acting on it; empty where nothing is to be detected;
- ``env_steps_lost``: env steps the learner returned without the simulation having run them
  (a lost env's truncated step: reward 0, ``terminal_observation`` = its previous
  observation), or, for a learner fault, env steps the worker ran that no learner received;
- ``notes``: the rest of what was measured (stalls, cut episodes, counters).
"""

from __future__ import annotations

import json
import os
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

#: Where the session's rows go (JSON); unset: nowhere, the terminal summary only.
TABLE_ENV_VAR = "LOOKOUT_FAULT_TABLE"
COLUMNS = ("fault", "learner_saw", "detection_s", "env_steps_lost", "notes")


@dataclass(frozen=True)
class FaultRow:
    """One measured fault."""

    fault: str
    learner_saw: str
    detection_s: float | None
    env_steps_lost: int
    notes: str


class FaultTable:
    """The rows of one test session, in the order the tests ran."""

    def __init__(self) -> None:
        self.rows: list[FaultRow] = []

    def record(
        self, fault: str, learner_saw: str, detection_s: float | None, env_steps_lost: int, notes: str
    ) -> FaultRow:
        row = FaultRow(fault, learner_saw, None if detection_s is None else round(detection_s, 3), env_steps_lost, notes)
        self.rows.append(row)
        return row

    def document(self) -> dict[str, Any]:
        """The JSON document: the rows and the machine they were measured on."""
        return {
            "measured_at_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "cpus": os.cpu_count(),
            "load_average": [round(x, 2) for x in os.getloadavg()],
            "rows": [asdict(r) for r in self.rows],
        }

    def write(self, path: Path) -> None:
        """``path`` (JSON) and its ``.md`` sibling."""
        document = self.document()
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(document, indent=2) + "\n")
        path.with_suffix(".md").write_text(markdown(document))


def _cell(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.3f}"
    return str(value).replace("|", "\\|").replace("\n", " ")


def markdown(document: dict[str, Any]) -> str:
    """The rows of a :meth:`FaultTable.document` as a markdown table, with the load line."""
    load = ", ".join(f"{x:.2f}" for x in document["load_average"])
    lines = [
        f"Measured {document['measured_at_utc']} on {document['cpus']} CPUs, load average {load} (1/5/15 min).",
        "",
        "| " + " | ".join(COLUMNS) + " |",
        "|" + "---|" * len(COLUMNS),
    ]
    for row in document["rows"]:
        lines.append("| " + " | ".join(_cell(row[c]) for c in COLUMNS) + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print("usage: fault_table.py <faults.json>", file=sys.stderr)
        return 2
    print(markdown(json.loads(Path(argv[0]).read_text())), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
