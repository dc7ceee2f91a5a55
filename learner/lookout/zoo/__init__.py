"""rl-zoo3 hyperparameter files for the lookout presets, shipped as package data.

One YAML file per algorithm, in rl-zoo3's own format and under rl-zoo3's algorithm names
(``ppo``, ``a2c``, ``trpo``, ``ppo_lstm`` for RecurrentPPO, ``sac``, ``td3``, ``tqc``): a
``default`` entry for every vector-observation preset and one entry per ``_maps`` preset
(``lookout/PatternBaseMaps-v0``, ...) with a ``MultiInputPolicy``. rl-zoo3 reads them with
``--conf-file``; ``python -m lookout.zoo ALGO`` prints the path::

    python -m rl_zoo3.train --algo sac --env lookout/PatternBase-v0 --gym-packages lookout \\
        --conf-file "$(python -m lookout.zoo sac)"

``lookout train --algo ALGO`` takes the same files as its defaults (see
:mod:`lookout.commands.algos`). This module imports nothing heavy: no torch, no SB3.
"""

from __future__ import annotations

from pathlib import Path

import yaml

#: The folder of the YAML files.
ZOO_DIR = Path(__file__).resolve().parent


def hyperparams_file(algo: str) -> Path:
    """The shipped file of ``algo`` (rl-zoo3's name); raises naming the ones there are."""
    path = ZOO_DIR / f"{algo}.yml"
    if not path.is_file():
        raise ValueError(f"no shipped hyperparameters for {algo!r}; there are: {', '.join(shipped_algos())}")
    return path


def shipped_algos() -> list[str]:
    """The algorithms with a shipped file, sorted."""
    return sorted(p.stem for p in ZOO_DIR.glob("*.yml"))


def hyperparams_for(env_id: str, path: Path) -> dict:
    """The entry of ``env_id`` in the rl-zoo3 file ``path``, else its ``default`` entry (as
    rl-zoo3 picks it); raises naming the file and the ids it has."""
    try:
        table = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as err:
        raise ValueError(f"cannot read the hyperparameter file {path}: {err}") from None
    if not isinstance(table, dict):
        raise ValueError(f"{path} is not an rl-zoo3 hyperparameter file: expected a mapping of env ids")
    entry = table.get(env_id, table.get("default"))
    if not isinstance(entry, dict):
        raise ValueError(f"{path} has no entry for {env_id!r} and no 'default'; it has {', '.join(map(str, table))}")
    return dict(entry)
