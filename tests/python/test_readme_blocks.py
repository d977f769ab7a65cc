"""Every ```sh / ```bash / ```python block of README.md runs as written (issue 15 item 3).

Each block runs from a scratch directory that looks like the repository root (symlinks to
dist/, target/, scripts/, src/, tests/, modelDescription/ and .venv), so the files it writes
(run.csv, m.json, results/...) do not land in the work tree. Shell blocks run with
``bash -euo pipefail``; Python blocks with this interpreter. A Python block's
``# prints: TEXT`` comment is its expected output: the numbers of TEXT must be printed, each
within 1 % (the FMU is deterministic at a fixed tolerance; 1 % covers the printed rounding).
A Python block followed by a file block (pgep_py.tools.readme_files ``--run-examples``) has its
expected output in that file, checked the same way; every Python block has an expected output.

Nothing is skipped silently. Two kinds of lines are not run as written, each listed below with
its reason, and each must still occur in README (so the lists cannot go stale):

* CI_BLOCK: the Quick start block ``./scripts/demo`` / ``./scripts/test``: these two commands
  are the CI itself (.ci/run runs ./scripts/test, which runs this test; ./scripts/demo builds
  the FMU and runs pgep_py.demo, whose code tests/python/test_demo_module.py covers);
* SUBSTITUTES: a long or environment-bound line, replaced by the cheaper equivalent shown.
"""
from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from pgep_py.tools import readme_files

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
LANGS = ("sh", "bash", "python")

#: the one block that is not run: the CI's own two commands
CI_BLOCK = ("./scripts/demo", "./scripts/test")

QUICK_SWEEP = "--stop-time 0.21 --interval 1e-4 --no-progress"
#: logical line of README (continuations joined, trailing comment dropped) -> (reason, what runs)
SUBSTITUTES = {
    "cargo build --release": (
        "the release build is what scripts/build-fmu ran before the Python tests (scripts/test "
        "phase 3, or the fmu_path fixture); a second cargo invocation here could relink the "
        "whole crate with fat LTO",
        "test -x target/release/pgep && target/release/pgep --version"),
    ".venv/bin/python -m pgep_py.sweep --grid backlash_sun=3e-5,5.682e-5,1e-4 --grid "
    "mesh_stiffness_scale=0,1 --grid shaper=0,1 --grid v0=11.1,22.2 --out results/sweep": (
        "24 runs of 0.5 s at 1e-5 s output on a LocalCluster (about a minute on 2 cores): the same "
        "grid on the same LocalCluster, 10 ms past t0 on the 1e-4 s grid",
        ".venv/bin/python -m pgep_py.sweep --grid backlash_sun=3e-5,5.682e-5,1e-4 --grid "
        "mesh_stiffness_scale=0,1 --grid shaper=0,1 --grid v0=11.1,22.2 --out results/sweep "
        + QUICK_SWEEP),
    ".venv/bin/python -m pgep_py.sweep --random 200 --range backlash_sun=2e-5:1.2e-4 --range "
    "tsrbm_dt=0.03:0.2 --set shaper=1 --seed 1 --scheduler tcp://scheduler:8786": (
        "needs a running Dask scheduler at tcp://scheduler:8786 and 200 runs: the same sample "
        "(2 cases) in this process",
        ".venv/bin/python -m pgep_py.sweep --random 2 --range backlash_sun=2e-5:1.2e-4 --range "
        "tsrbm_dt=0.03:0.2 --set shaper=1 --seed 1 --serial --out results/mc " + QUICK_SWEEP),
    ".venv/bin/python -m pgep_py.cycle --cycle udds --set compliant --shapers 0,1,best": (
        "the whole UDDS three times (about 5 min of CPU, and it rewrites the README's result "
        "file): the same command on the first 30 s, without writing the results file",
        ".venv/bin/python -m pgep_py.cycle --cycle udds --set compliant --shapers 0,1,best "
        "--duration 30 --no-results --out results/cycle-c"),
    ".venv/bin/python -m pgep_py.cycle --cycle udds --set reference --shapers 0,1": (
        "the whole UDDS twice at 1 ms steps (about 7 min of CPU, and it rewrites the "
        "README's result file): the same command on the first 20 s, without the results file",
        ".venv/bin/python -m pgep_py.cycle --cycle udds --set reference --shapers 0,1 "
        "--duration 20 --no-results --out results/cycle-r"),
}


def blocks(text: str) -> list[tuple[int, str, str]]:
    """(line number, language, body) of every fenced block in ``LANGS``."""
    out, lines, i = [], text.splitlines(), 0
    while i < len(lines):
        m = re.match(r"^```(\w+)\s*$", lines[i])
        if m:
            j = i + 1
            while not lines[j].startswith("```"):
                j += 1
            if m.group(1) in LANGS:
                out.append((i + 1, m.group(1), "\n".join(lines[i + 1:j]) + "\n"))
            i = j
        i += 1
    return out


def logical_lines(body: str) -> list[str]:
    """Shell lines with continuations joined and a trailing ``# comment`` dropped."""
    out, cur = [], ""
    for raw in body.splitlines():
        line = raw.rstrip()
        if line.endswith("\\"):
            cur += line[:-1].strip() + " "
            continue
        line = (cur + line.strip()).strip()
        cur = ""
        line = re.sub(r"\s+#.*$", "", line) if not line.startswith("#") else ""
        if line:
            out.append(re.sub(r"\s+", " ", line))
    return out


def is_ci_block(body: str) -> bool:
    return tuple(logical_lines(body)) == CI_BLOCK


BLOCKS = blocks(README.read_text())
#: {code: output file} of the Python blocks whose output README splices from a file
EXAMPLES = readme_files.examples(README.read_text())


def expected_outputs(body: str) -> list[str]:
    """What a Python block must print: its ``# prints: TEXT`` lines and, for an example with
    its output file, that file's output lines."""
    out = re.findall(r"^# prints: (.*)$", body, re.M)
    if body in EXAMPLES:
        out += readme_files.output_of((ROOT / EXAMPLES[body]).read_text()).splitlines()
    return out


@pytest.fixture(scope="module")
def workdir(tmp_path_factory, fmu_path) -> Path:
    """A scratch directory that looks like the repository root."""
    d = tmp_path_factory.mktemp("readme")
    for name in ("dist", "target", "scripts", "src", "tests", "modelDescription"):
        (d / name).symlink_to(ROOT / name)
    venv = ROOT / ".venv" if (ROOT / ".venv" / "bin" / "python").exists() else Path(sys.prefix)
    (d / ".venv").symlink_to(venv)
    return d


def _env() -> dict:
    # this checkout's pgep_py first (the venv's .pth may point at another clone)
    return dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT / "scripts"),
                                                       os.environ.get("PYTHONPATH", "")]))


def test_readme_has_blocks_and_the_exclusions_are_current():
    langs = {lang for _, lang, _ in BLOCKS}
    assert {"sh", "python"} <= langs, langs
    assert sum(is_ci_block(b) for _, _, b in BLOCKS) == 1, "the CI block is gone or doubled"
    lines = {ln for _, lang, b in BLOCKS if lang != "python" for ln in logical_lines(b)}
    mute = [n for n, lang, b in BLOCKS if lang == "python" and not expected_outputs(b)]
    assert not mute, f"README Python blocks at lines {mute} have no expected output"
    stale = [k for k in SUBSTITUTES if k not in lines]
    assert not stale, f"SUBSTITUTES lists lines README no longer has: {stale}"


@pytest.mark.parametrize("line, lang, body", BLOCKS, ids=[f"L{n}-{lang}" for n, lang, _ in BLOCKS])
def test_readme_block_runs_as_written(line, lang, body, workdir):
    if lang == "python":
        r = subprocess.run([sys.executable, "-c", body], cwd=workdir, env=_env(),
                           capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, f"README line {line}:\n{r.stderr[-3000:]}"
        for expected in expected_outputs(body):
            want = [float(x) for x in re.findall(r"[-+]?\d+\.?\d*(?:e[-+]?\d+)?", expected)]
            got = [float(x) for x in re.findall(r"[-+]?\d+\.?\d*(?:e[-+]?\d+)?", r.stdout)]
            assert len(got) >= len(want), r.stdout
            for w, g in zip(want, got[-len(want):]):
                assert g == pytest.approx(w, rel=0.01), f"README line {line}: {r.stdout}"
        return
    if is_ci_block(body):
        # not run here: ./scripts/test is the CI (.ci/run), and it runs this test
        assert tuple(logical_lines(body)) == CI_BLOCK
        return
    if "pgep_py.sweep" in body:
        # the sweep is an extra (requirements-extras.txt); scripts/test installs it, so CI runs it
        pytest.importorskip("dask.distributed", reason="extras not installed (requirements-extras.txt: "
                            "PGEP_EXTRAS=1 pgep_venv; scripts/test installs them)")
    script = "\n".join(SUBSTITUTES[ln][1] if ln in SUBSTITUTES else ln
                       for ln in logical_lines(body))
    r = subprocess.run(["bash", "-euo", "pipefail", "-c", script], cwd=workdir, env=_env(),
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, f"README line {line}:\n{script}\n{r.stdout[-2000:]}\n{r.stderr[-3000:]}"
