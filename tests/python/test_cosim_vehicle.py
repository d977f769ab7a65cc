"""pgep_py.cosim.vehicle: PGEP.fmu coupled at the wheels (vehicle_coupling: v_body in,
T_wheel_coupling and T_hyd_body out) to an outside vehicle body and an outside driver.

The outside body's motion matches the FMU's internal-vehicle run: v and a within 1 %, the
10 Hz low-pass jerk peak within 5 %, at communication steps 1e-4 s and 1e-3 s, on the compliant
set (coupling through the tyre, the realistic case) and on the rigid paper set (coupling
through the output shaft; its raw a carries the 174 Hz shaft mode and the mesh-frequency
ringing, which needs 1e-5 s). The error grows with the step at the order of the scheme, and the
coupling goes unstable near the explicit-coupling limit 2/ω of the coupling element."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pgep_py.cosim import driver as cosim_driver
from pgep_py.cosim import vehicle as cv
from pgep_py.paths import REPO

STEPS = (1e-4, 1e-3, 1e-2)


@pytest.fixture(scope="module")
def reference(fmu_path):
    return cv.cosimulate(fmu_path, 1e-4, 0.7, compliant=True, outside=False)


@pytest.fixture(scope="module")
def table(fmu_path, reference):
    return cosim_driver.error_table(
        lambda h, der: cv.cosimulate(fmu_path, h, 0.7, compliant=True, output_derivatives=der),
        reference, STEPS, errors_fn=cv.errors,
        title="compliant set, coupled vs internal, flag = output derivatives")


@pytest.mark.parametrize("h", [1e-4, 1e-3])
def test_coupled_run_matches_the_internal_vehicle_run(table, h, record_property):
    e = table[(True, h)]
    record_property(f"errors_h{h:g}", e)
    assert e["v"] < 0.01 and e["a"] < 0.01 and e["jerk10"] < 0.05, e


def test_error_grows_with_the_step_at_the_order_of_the_scheme(table):
    """Torques extrapolated to first order (output derivatives): a second-order error; held
    torques: first order. Ratios per decade of step: ~100 and ~10."""
    for der, order in ((True, 2), (False, 1)):
        a = [table[(der, h)]["a"] for h in STEPS]
        assert a[0] < a[1] < a[2], a
        for lo, hi in zip(a, a[1:]):
            assert 10 ** (order - 0.3) < hi / lo < 10 ** (order + 0.3), (der, a)
    # output derivatives measurably help the coupled accuracy (here > 10x at 1e-3 s)
    assert table[(True, 1e-3)]["a"] * 10 < table[(False, 1e-3)]["a"]


def test_readme_table_file_holds_these_runs(table):
    """scripts/results/cosim-vehicle.md (README's tables, written by `--md`) holds, for the
    compliant set, the errors of these runs (same steps, stop time, window and reference)."""
    assert cv.MD_SETS[0][1:] == (True, STEPS, 0.7, (0.2, 0.7))
    text = (REPO / "scripts" / "results" / "cosim-vehicle.md").read_text()
    for h in STEPS:
        assert cosim_driver.md_row(text, h) == [cosim_driver.md_cells(table[(d, h)])
                                                  for d in (True, False)], h


def test_coupled_run_is_the_internal_physics(fmu_path, reference):
    """The FMU's own outputs in the coupled run (tyre force, hydraulic torque on the body,
    final-drive speed, a_rp) follow the internal run too: the coupling moves only the body."""
    c = cv.cosimulate(fmu_path, 1e-4, 0.7, compliant=True)
    for name in ("T_wheel_coupling", "T_hyd_body", "v_fd"):
        err = np.max(np.abs(c[name] - reference[name])) / np.max(np.abs(reference[name]))
        assert err < 1e-3, (name, err)
    # the MD stage drives the body: the tyre pushes it forward at t = 0
    assert c["T_wheel_coupling"][0] > 0


def test_rigid_set_coupling_through_the_output_shaft(fmu_path):
    """On the paper set the coupling element is the stiff output shaft (174 Hz, with direct
    feedthrough through c_w): v and the 10 Hz jerk hold at 1e-4 s and 1e-3 s; the raw a
    (dominated by the shaft and mesh ringing) within 1 % needs 1e-5 s."""
    ref = cv.cosimulate(fmu_path, 1e-5, 0.6, compliant=False, outside=False)
    for h in (1e-4, 1e-3):
        e = cv.errors(cv.cosimulate(fmu_path, h, 0.6, compliant=False,
                                    output_derivatives=False), ref, window=(0.2, 0.5))
        print(f"rigid set, h = {h:g}: {e}")
        assert e["v"] < 0.01 and e["jerk10"] < 0.05, (h, e)
    e = cv.errors(cv.cosimulate(fmu_path, 1e-5, 0.6, compliant=False), ref, window=(0.2, 0.5))
    assert e["v"] < 0.01 and e["a"] < 0.01 and e["jerk10"] < 0.05, e


def test_stability_limit_of_the_explicit_coupling_compliant_set(fmu_path):
    """Explicit (Gauss-Seidel, torques held) coupling of the outside body J_b = J_veh to the FMU
    through the tyre. The tyre is a Maxwell element: the carcass spring (C_k/sigma) r_w^2 in series
    with the slip damper c = C_k r_w^2 / |v|, relaxation time sigma/|v| = 11 ms at 80 km/h. For
    communication steps well above 11 ms the spring relaxes inside every step and the body sees
    the damper alone: the explicit body update v_k+1 = v_k - h c (v_k - v_wheel)/J_b is stable for
    h < 2 J_b / c = 0.36 s. Bounded through 0.2 s, flagged (error above the bound) at 0.7 s."""
    c_kappa, r_w, v = 2 * 9.0e4, 0.289, 80 / 3.6
    j_b = 124.2 - 0.15 - 2.3
    limit = 2 * j_b / (c_kappa * r_w ** 2 / v)
    stable, unstable = 0.2, 0.7
    assert stable < limit < unstable, limit
    # README's figure (cosim-vehicle.md) is the same bound, computed from the parameter files
    bound, relax = cv.coupling_time_scales()
    assert bound == pytest.approx(limit, rel=1e-3) and relax == pytest.approx(0.25 / v)
    last, res = cv.stability_limit(fmu_path, True, output_derivatives=False,
                                   steps=(0.05, 0.1, stable, unstable), stop_time=1.4)
    print(f"compliant: 2 J_b / c = {limit:.3g} s, {res}")
    assert last == stable, res
    assert isinstance(res[unstable], str) or res[unstable]["a"] >= 0.5, res


def test_rigid_set_coupling_stays_bounded_at_long_steps(fmu_path):
    """Rigid set: the coupling element is the stiff output shaft (174 Hz), unresolved at
    communication steps of 5-20 ms, so the FMU returns, at each point, the torque that accelerates
    the driveline behind the shaft along the body's imposed motion: the body's update then
    carries the factor -J_d/J_v of the driveline inertia reflected to the wheel, J_d =
    i0^2 (J_c + (1 + z_r/z_s)^2 J_s + N kappa_p^2 J_p), a few kg m^2 against J_v = 124 kg m^2, so
    the explicit coupling stays bounded at any step (the accuracy is what limits the step:
    README's <= 1e-4 s)."""
    last, res = cv.stability_limit(fmu_path, False, output_derivatives=False,
                                   steps=(5e-3, 1e-2, 2e-2), stop_time=1.4)
    print(f"rigid: {res}")
    assert last == 2e-2, res


def test_coupling_input_really_drives_the_body(fmu_path):
    """Switched on but held at its start value (80 km/h): the body speed stays at 80 km/h
    while the driveline brakes, so the tyre force keeps growing (a brake-on-a-dyno test)."""
    from fmpy import simulate_fmu

    r = simulate_fmu(fmu_path, stop_time=0.6, output_interval=1e-3,
                     start_values={"vehicle_coupling": True, "driveline_compliance": True},
                     output=["v", "T_wheel_coupling", "v_fd"])
    assert np.all(np.abs(r["v"] - 80 / 3.6) < 1e-9)
    assert r["T_wheel_coupling"][-1] < -500.0      # regenerative braking against the dyno
