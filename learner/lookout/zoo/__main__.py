"""``python -m lookout.zoo ALGO``: prints the path of the shipped rl-zoo3 file of ``ALGO``."""

from __future__ import annotations

import sys

from lookout.zoo import hyperparams_file, shipped_algos


def main(argv: list[str]) -> int:
    """Prints the file of ``argv[0]``; exit code 2 with the list when it is missing or unknown."""
    if len(argv) != 1 or argv[0] not in shipped_algos():
        print(f"usage: python -m lookout.zoo ALGO, ALGO one of {', '.join(shipped_algos())}", file=sys.stderr)
        return 2
    print(hyperparams_file(argv[0]))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
