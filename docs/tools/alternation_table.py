"""Summarises a run of ``docs/tools/alternate_builds.sh``: for each figure, the old and new
build's value per round, the per-round ratio new / old, its median, and the geometric mean of
the ratios with a paired 95 % interval (Student t over the rounds' log ratios; rounds pair the
builds, so load that drifts from round to round cancels).

    .venv/bin/python docs/tools/alternation_table.py out/alternate
    .venv/bin/python docs/tools/alternation_table.py out/alternate --builds old,new,hmac   # each against the first
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
from pathlib import Path


#: (label, file stem, how to read the figure from that file's JSON)
FIGURES = [
    ("loadgen 64 envs, env-steps/s", "loadgen", lambda d: d["env_steps_per_s"]),
    ("loadgen 64 envs, p50 round trip us", "loadgen", lambda d: d["rtt_p50_us"]),
]


def bench_figures(envs: int) -> list[tuple]:
    def cell(d: dict) -> dict:
        return next(c for c in d["cells"] if c["backend"] == "ZenohVecEnv" and c["envs"] == envs)

    return [
        (f"bench {envs} envs, env-steps/s", "bench", lambda d: cell(d)["env_steps_per_s"]),
        (f"bench {envs} envs, p50 step us", "bench", lambda d: cell(d)["step_p50_us"]),
    ]


def read(out: Path, stem: str, build: str, round_: int) -> dict | None:
    path = out / (f"{stem}-{build}-{round_}.json" if stem == "loadgen" else f"{stem}-{build}-{round_}/bench.json")
    return json.loads(path.read_text()) if path.is_file() else None


#: Student t's 97.5 % quantile by degrees of freedom (beyond 30, 2.0 is within 2 %).
T_975 = [12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145, 2.131,
         2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042]


def paired_interval(ratios: list[float]) -> tuple[float, float, float]:
    """Geometric mean of ``ratios`` and its 95 % interval."""
    logs = [math.log(r) for r in ratios]
    mean = statistics.fmean(logs)
    half = T_975[min(len(logs) - 2, len(T_975) - 1)] * statistics.stdev(logs) / math.sqrt(len(logs)) if len(logs) > 1 else math.inf
    return math.exp(mean), math.exp(mean - half), math.exp(mean + half)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("out", type=Path)
    p.add_argument("--builds", default="old,new", help="build names, comma-separated: each after the first against the first")
    args = p.parse_args()
    base, *others = args.builds.split(",")
    rounds = sorted({int(f.stem.rsplit("-", 1)[1]) for f in args.out.glob(f"loadgen-{base}-*.json")})
    figures = FIGURES + bench_figures(8) + bench_figures(64)
    print(f"| figure | build | rounds | {base} (median) | build (median) | build / {base} per round: median (range) "
          "| geometric mean [95 % paired interval] |")
    print("|---|---|---:|---:|---:|---:|---:|")
    for label, stem, get in figures:
        for build in others:
            pairs = []
            for r in rounds:
                old, new = read(args.out, stem, base, r), read(args.out, stem, build, r)
                if old is not None and new is not None:
                    pairs.append((get(old), get(new)))
            if not pairs:
                continue
            ratios = [n / o for o, n in pairs]
            gm, lo, hi = paired_interval(ratios)
            print(f"| {label} | {build} | {len(pairs)} | {statistics.median(o for o, _ in pairs):,.1f} | "
                  f"{statistics.median(n for _, n in pairs):,.1f} | {statistics.median(ratios):.3f} "
                  f"({min(ratios):.2f}-{max(ratios):.2f}) | {gm:.3f} [{lo:.3f}, {hi:.3f}] |")


if __name__ == "__main__":
    main()
