"""README's interface table is generated from the one variable table and must not drift."""
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_readme_variable_table_is_current():
    # the documented command, from the repository root (PYTHONPATH for an interpreter without
    # the venv's pgep_py.pth)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT / "scripts"),
                                                       os.environ.get("PYTHONPATH", "")]))
    r = subprocess.run([sys.executable, "-m", "pgep_py.tools.readme_table", "--check"],
                       capture_output=True, text=True, cwd=ROOT, env=env)
    assert r.returncode == 0, r.stderr
