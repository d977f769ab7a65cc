"""pgep_py.cosim.driver: fmpy as master, the brake pedal from an outside driver model.

The coupled run (use_brake_pedal_input = true, pedal ramp sent every communication step with
its first-order derivative) matches the FMU's internal scenario: v and a within 1 %, the 10 Hz
low-pass jerk peak within 5 %, at communication steps 1e-4 s and 1e-3 s. The error growth
with the step, with and without input derivatives, is printed (pytest -s) and recorded in
the test's user properties."""

from __future__ import annotations

import pytest

from pgep_py.cosim import driver as cosim_driver
from pgep_py.paths import REPO

STEPS = (1e-4, 1e-3, 1e-2)


@pytest.fixture(scope="module")
def reference(fmu_path):
    return cosim_driver.cosimulate(fmu_path, 1e-4, 0.6, outside=False)


@pytest.fixture(scope="module")
def table(fmu_path, reference):
    return cosim_driver.error_table(
        lambda h, der: cosim_driver.cosimulate(fmu_path, h, 0.6, derivatives=der), reference,
        STEPS, title="coupled vs internal, flag = input derivatives")


@pytest.mark.parametrize("h", [1e-4, 1e-3])
def test_coupled_run_matches_the_internal_vehicle_run(table, h, record_property):
    e = table[(True, h)]
    record_property(f"errors_h{h:g}", e)
    assert e["v"] < 0.01 and e["a"] < 0.01 and e["jerk10"] < 0.05, e


def test_error_grows_with_the_step_without_derivatives(table):
    v = [table[(False, h)]["v"] for h in STEPS]
    assert v[0] < v[1] < v[2], v
    # the input derivatives remove the one-step lag of the held pedal
    for h in STEPS:
        assert table[(True, h)]["v"] < table[(False, h)]["v"]


def test_readme_table_file_holds_these_runs(fmu_path, table, reference):
    """scripts/results/cosim-driver.md (README's table, written by `--md`) holds the errors of
    these runs: a re-run of the same couplings gives the same cells."""
    for h in STEPS:
        cells = cosim_driver.md_row((REPO / "scripts" / "results" / "cosim-driver.md").read_text(), h)
        ctl = cosim_driver.errors(cosim_driver.cosimulate(fmu_path, h, 0.6, True, True), reference)
        assert cells == [cosim_driver.md_cells(table[(True, h)]),
                         cosim_driver.md_cells(table[(False, h)]), cosim_driver.md_cells(ctl)], h


def test_pedal_really_comes_from_outside(fmu_path):
    """Switched on but never sent (pedal at its start value 0): no braking at all."""
    import numpy as np
    from fmpy import simulate_fmu

    r = simulate_fmu(fmu_path, stop_time=0.4, output_interval=1e-3,
                     start_values={"use_brake_pedal_input": True}, output=["z", "T_hyd"])
    assert np.all(r["z"] == 0.0) and np.all(r["T_hyd"] == 0.0)
