#!/usr/bin/env python3
"""Instruction counts of `cargo bench -p lookout-sim --bench instructions` against a baseline.

Reads the iai-callgrind output (a file, or stdin with `-`), prints one row per benchmark: the
baseline's count, this run's, their ratio and the count per unit of work (every benchmark does
1024 units: env steps, camera poses, detections, world-model updates, map updates; see
`sim-server/sim/benches/instructions.rs`). With `--write` it records this run as the baseline.

    cargo bench -p lookout-sim --bench instructions | tee out/instructions.txt
    docs/tools/instructions_table.py out/instructions.txt sim-server/sim/benches/instructions_baseline.txt
"""

import argparse
import re
import sys

CALLS = 1024
HEADER = re.compile(r"^instructions::(\w+)::(\w+) (\w+):")
COUNT = re.compile(r"^\s+Instructions:\s+(\d+)\|")


def parse_run(text):
    """{benchmark id: instructions} of an iai-callgrind run's output, in run order."""
    counts, current = {}, None
    for line in text.splitlines():
        if m := HEADER.match(line):
            current = f"{m.group(2)}/{m.group(3)}"
        elif (m := COUNT.match(line)) and current:
            counts[current] = int(m.group(1))
            current = None
    return counts


def read_baseline(path):
    """{benchmark id: instructions} of a baseline file (`id count` lines, `#` comments)."""
    counts = {}
    with open(path) as f:
        for line in f:
            if line.strip() and not line.startswith("#"):
                name, count = line.split()[:2]
                counts[name] = int(count)
    return counts


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", help="iai-callgrind output, or - for stdin")
    parser.add_argument("baseline", help="the baseline file")
    parser.add_argument("--write", metavar="COMMENT", help="record this run as the baseline, with a comment line")
    args = parser.parse_args()
    text = sys.stdin.read() if args.run == "-" else open(args.run).read()
    run = parse_run(text)
    if not run:
        sys.exit("no iai-callgrind results in the run's output")
    if args.write:
        with open(args.baseline, "w") as f:
            f.write(f"# {args.write}\n# benchmark instructions (per {CALLS} units of work)\n")
            f.writelines(f"{name} {count}\n" for name, count in run.items())
        return
    baseline = read_baseline(args.baseline)
    print(f"| benchmark | baseline | now | now / baseline | now per unit |")
    print("|---|---:|---:|---:|---:|")
    for name, count in run.items():
        base = baseline.get(name)
        ratio = f"{count / base:.3f}" if base else "new"
        base_text = f"{base:,}" if base else "-"
        print(f"| {name} | {base_text} | {count:,} | {ratio} | {count / CALLS:,.0f} |")


if __name__ == "__main__":
    main()
