"""Splices result files into README.md verbatim, so the numbers README quotes are the ones a
command wrote.

Each block ``<!-- BEGIN FILE <path> -->`` … ``<!-- END FILE -->`` of README.md holds the text
of the file ``<path>`` (relative to the repository), e.g. the drive-cycle tables that
``python -m pgep_py.cycle`` writes to ``scripts/results/cycle-udds-<set>.md``.

A README Python block followed (after one blank line) by a file block is an *example with its
output*: ``--run-examples`` runs each such block from the repository root and writes what it
printed into that file, in a ```` ```text ```` fence under a line naming this command;
tests/python/test_readme_blocks.py runs the block again and checks its output against the file.

    .venv/bin/python -m pgep_py.tools.readme_files                 # rewrite the blocks
    .venv/bin/python -m pgep_py.tools.readme_files --check         # exit 1 if a block is out of date
    .venv/bin/python -m pgep_py.tools.readme_files --run-examples  # re-run the examples first
"""
from __future__ import annotations

import argparse
import re
import subprocess
import sys
from pathlib import Path

from ..paths import REPO
from . import readme_block

README = REPO / "README.md"
BLOCK = readme_block.FILE_BLOCK
#: a Python block (no fence inside) directly followed by the file block of its output
EXAMPLE = re.compile(r"^```python\n(?P<code>(?:(?!```).)*?)^```\n\n<!-- BEGIN FILE (?P<path>\S+) -->\n",
                     re.S | re.M)
#: the printed output inside an example's output file
OUTPUT = re.compile(r"^```text\n(?P<out>.*?)^```$", re.S | re.M)
RUN_EXAMPLES = "python -m pgep_py.tools.readme_files --run-examples"


def render(text: str) -> str:
    """README text with every file block replaced by its file's text."""
    return readme_block.splice_files(text, REPO)


def examples(text: str) -> dict[str, str]:
    """{code: output file (repository-relative)} of every example with its output in ``text``."""
    return {m.group("code"): m.group("path") for m in EXAMPLE.finditer(text)}


def output_of(file_text: str) -> str:
    """The printed output an example's output file holds; ValueError without a text fence."""
    m = OUTPUT.search(file_text)
    if not m:
        raise ValueError("an example's output file holds its output in a ```text fence")
    return m.group("out")


def output_file(out: str) -> str:
    """The text of an example's output file for the printed ``out``."""
    if not out.endswith("\n"):
        out += "\n"
    return (f"Output of the example above, written by `{RUN_EXAMPLES}` (it runs the README "
            f"block from the repository root; tests/python/test_readme_blocks.py checks it):\n\n"
            f"```text\n{out}```\n")


def run_examples(text: str, python: str = sys.executable, repo: Path = REPO) -> list[Path]:
    """Runs every example of ``text`` from ``repo`` with ``python`` and writes its output file;
    returns the files written. CalledProcessError when an example fails."""
    written = []
    for code, path in examples(text).items():
        r = subprocess.run([python, "-c", code], cwd=repo, capture_output=True, text=True,
                           check=True)
        (Path(repo) / path).write_text(output_file(r.stdout))
        written.append(Path(repo) / path)
    return written


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pgep_py.tools.readme_files", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--check", action="store_true", help="exit 1 if README.md is out of date")
    ap.add_argument("--run-examples", action="store_true",
                    help="run every README Python block followed by a file block and write its "
                         "output there first (needs dist/PGEP.fmu and the venv's fmpy)")
    a = ap.parse_args(argv)
    if a.run_examples:
        for p in run_examples(README.read_text()):
            print(f"wrote {p.relative_to(REPO)}")
    return readme_block.write_or_check(README, render(README.read_text()), a.check,
                                       "a result-file block",
                                       "python -m pgep_py.tools.readme_files")


if __name__ == "__main__":
    sys.exit(main())
