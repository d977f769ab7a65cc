"""Splices result files into README.md verbatim, so the numbers README quotes are the ones a
command wrote.

Each block ``<!-- BEGIN FILE <path> -->`` … ``<!-- END FILE -->`` of README.md holds the text
of the file ``<path>`` (relative to the repository), e.g. the drive-cycle tables that
``python -m pgep_py.cycle`` writes to ``scripts/results/cycle-udds-<set>.md``.

    .venv/bin/python -m pgep_py.tools.readme_files          # rewrite the blocks
    .venv/bin/python -m pgep_py.tools.readme_files --check  # exit 1 if a block is out of date
"""
from __future__ import annotations

import argparse
import sys

from ..paths import REPO
from . import readme_block

README = REPO / "README.md"
BLOCK = readme_block.FILE_BLOCK


def render(text: str) -> str:
    """README text with every file block replaced by its file's text."""
    return readme_block.splice_files(text, REPO)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pgep_py.tools.readme_files", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--check", action="store_true", help="exit 1 if README.md is out of date")
    a = ap.parse_args(argv)
    return readme_block.write_or_check(README, render(README.read_text()), a.check,
                                       "a result-file block",
                                       "python -m pgep_py.tools.readme_files")


if __name__ == "__main__":
    sys.exit(main())
