"""The records of docs/results.md's sensitivity table: for every row (config) of a sensitivity
grid, its trained cell and track-search evaluated on the same games under the row's change
(`lookout eval --extra-overrides`, so both evals name it and pair), in one folder per row
(`lookout results` reads each folder as one record).

The change of a row is its config's `env_overrides` without the tables that shape the policy
rather than the games (`[observation]`, `[reward]`), which `lookout eval --extra-overrides`
refuses; those tables are the same in every row.

    .venv/bin/python docs/tools/sensitivity_records.py --grid sensitivity --cells out/experiments/sensitivity \
        --out docs/results/sensitivity
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

from lookout.client.overrides import to_toml
from lookout.commands.experiment import grid_file, load_grid

#: Tables of a row's overrides that shape the policy, not the games.
POLICY_TABLES = ("observation", "reward")


def game_overrides(env_overrides: str | None) -> str:
    """The row's overrides of the games: its TOML without the policy's tables."""
    tables = tomllib.loads(env_overrides or "")
    return to_toml({table: values for table, values in tables.items() if table not in POLICY_TABLES})


def row_record(cell_dir: Path, overrides: str, out: Path, episodes: int, seed: int, profile: str) -> None:
    """The row's folder: the cell's and track-search's evals, both under the row's change."""
    if not (cell_dir / "model.zip").is_file():
        raise SystemExit(f"{cell_dir} has no model.zip: run `lookout experiment` to the end first")
    out.mkdir(parents=True, exist_ok=True)
    command = [
        str(Path(sys.executable).with_name("lookout")), "eval", "--model", str(cell_dir), "--baseline", "track-search",
        "--episodes", str(episodes), "--seed", str(seed), "--profile", profile, "--actions", "mean,sampled", "--out", str(out),
    ]
    if overrides:
        change = out / "overrides.toml"
        change.write_text(overrides)
        command += ["--extra-overrides", str(change)]
    subprocess.run(command, check=True)
    for path in sorted((cell_dir / "eval").glob("*.json")):
        if json.loads(path.read_text()).get("eval_overrides") == (overrides or None):
            shutil.copy(path, out / path.name)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--grid", type=Path, default=Path("sensitivity"), help="the sensitivity grid (file or shipped name)")
    parser.add_argument("--cells", type=Path, required=True, help="the grid's folder of trained cells")
    parser.add_argument("--out", type=Path, required=True, help="where each row's folder goes")
    args = parser.parse_args()
    grid = load_grid(grid_file(args.grid))
    for cell in grid.cells:
        row_record(
            args.cells / cell.name, game_overrides(cell.env_overrides), args.out / cell.config,
            grid.eval_episodes, grid.eval_seed, grid.profile,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
