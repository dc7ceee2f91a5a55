"""Names the metrics of records written before records named them: eval files of format
``lookout.eval/1``, ``report.json`` files and ``--paired-out`` files without ``"metrics"``.

Those were all made by the soccer worker of protocol versions 1 to 3, whose episode metrics were
fixed: this tool writes that list (the one ``sim-server/sim/src/served.rs`` advertises as
``SOCCER_METRICS``, plus the field coverage and the return every evaluation added) into each file
given, and changes nothing else; a paired file also gets its ``baselines`` (the labels naming one
of that worker's four scripted policies). Files that already name their metrics are left alone.

    python learner/tools/name_record_metrics.py docs/results out/experiments ...
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

#: (name, label, unit, better, headline) of the soccer metrics of protocol versions 1 to 3, in
#: the order protocol 4 sends them.
SOCCER_METRICS = [
    ("mean_ball_confidence", "ball confidence", "1", "Higher", True),
    ("mean_robot_confidence", "robot confidence", "1", "Higher", True),
    ("ball_localised_fraction", "ball localised", "1", "Higher", True),
    ("robots_localised_fraction", "robots localised", "1", "Higher", True),
    ("ball_visible_fraction", "ball visible fraction", "1", "Higher", False),
    ("mean_visible_robots", "visible robots", "robots", "Higher", False),
    ("std_ball_confidence", "ball confidence spread", "1", "Neither", False),
    ("std_robot_confidence", "robot confidence spread", "1", "Neither", False),
]
FIELD_COVERAGE = ("field_coverage", "field coverage", "1", "Higher", False)
EPISODE_RETURN = ("episode_return", "episode return", "1", "Higher", False)
SCRIPTED_POLICIES = ("entropy", "static-pattern", "random", "track-search")


def records(rows) -> list[dict]:
    return [{"name": n, "label": label, "unit": unit, "better": better, "headline": headline} for n, label, unit, better, headline in rows]


def named(doc: dict) -> dict | None:
    """``doc`` with its metrics named, or None when it needs nothing."""
    if not isinstance(doc, dict) or "metrics" in doc and doc.get("format") != "lookout.eval/1":
        return None
    fmt = doc.get("format")
    if fmt == "lookout.eval/1":
        return doc | {"format": "lookout.eval/2", "metrics": records([*SOCCER_METRICS, FIELD_COVERAGE, EPISODE_RETURN])}
    compared = [m for m in SOCCER_METRICS if m[3] != "Neither"]
    if fmt == "lookout.report/1":
        return doc | {"metrics": records([*compared, FIELD_COVERAGE])}
    if fmt == "lookout.paired/1":
        labels = {label for c in doc.get("comparisons", []) for label in (c["a"], c["b"])}
        baselines = sorted(label for label in labels if re.sub(r" \(.*\)$", "", label) in SCRIPTED_POLICIES)
        return doc | {"metrics": records([*compared, FIELD_COVERAGE, EPISODE_RETURN]), "baselines": baselines}
    return None


def main(paths: list[str]) -> int:
    changed = 0
    for root in map(Path, paths):
        for path in sorted(root.rglob("*.json")) if root.is_dir() else [root]:
            try:
                doc = json.loads(path.read_text())
            except (OSError, ValueError):
                continue
            new = named(doc)
            if new is not None:
                # as lookout wrote them: reports indented by 2, the others by 1
                path.write_text(json.dumps(new, indent=2 if new.get("format") == "lookout.report/1" else 1, default=str))
                changed += 1
    print(f"named the metrics of {changed} record(s)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
