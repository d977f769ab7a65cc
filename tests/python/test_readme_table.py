"""README's interface table is generated from the one variable table and must not drift."""
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_readme_variable_table_is_current():
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "gen_readme_table.py"), "--check"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_readme_names_every_contract_variable():
    text = (ROOT / "README.md").read_text()
    for name in ["N", "v0", "T_md", "t0", "distribution", "shaper", "tsrbm_dt", "backlash_sun",
                 "backlash_ring", "mesh_stiffness_scale", "v", "a", "jerk", "a_rp", "T_m", "T_hyd"]:
        assert f"| `{name}` |" in text, name
