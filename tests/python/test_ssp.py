"""scripts/ssp/SystemStructure.ssd packed by scripts/build_ssp.py: an SSP 1.0 file that fmpy.ssp reads
(schema-validated) and simulates, the brake pedal coming from the system input."""

from __future__ import annotations

import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "scripts"))

import build_ssp  # noqa: E402
import cosim_driver  # noqa: E402

ssd_mod = pytest.importorskip("fmpy.ssp.ssd")


@pytest.fixture(scope="module")
def ssp(fmu_path, tmp_path_factory):
    return build_ssp.build_ssp(tmp_path_factory.mktemp("ssp") / "PGEP_driver.ssp", fmu_path)


def test_ssp_is_valid_ssp_1_0(ssp):
    with zipfile.ZipFile(ssp) as z:
        assert set(z.namelist()) == {"SystemStructure.ssd", "resources/PGEP.fmu"}
    ssd = ssd_mod.read_ssd(str(ssp), validate=True)      # against the SSP 1.0 XSD
    assert ssd.version == "1.0"
    (pgep,) = ssd.system.elements
    assert pgep.source == "resources/PGEP.fmu"
    names = {c.name: c.kind for c in pgep.connectors}
    assert names["brake_pedal"] == "input" and names["v"] == "output"
    params = {p.name: p.value for p in pgep.parameterBindings[0].parameterValues[0].parameters}
    assert params["use_brake_pedal_input"] == "true"


def test_ssp_simulates_with_fmpy_and_matches_the_internal_run(ssp, fmu_path):
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import Parameter, ParameterSet

    ssd = ssd_mod.read_ssd(str(ssp))
    (pgep,) = ssd.system.elements
    # fmpy's simulate_ssp applies a parameter set given by the caller (names with the element
    # path): the SSD's own binding, prefixed
    ps = ParameterSet(name="outside_driver")
    for p in pgep.parameterBindings[0].parameterValues[0].parameters:
        q = Parameter(name="PGEP." + p.name)
        q.type, q.value = p.type, p.value
        ps.parameters.append(q)
    driver = cosim_driver.Driver()
    h = 1e-3
    res = simulate_ssp(str(ssp), stop_time=0.6, step_size=h, parameter_set=ps,
                       input={"brake_pedal": lambda t: driver.pedal(t)[0]})
    ref = cosim_driver.cosimulate(fmu_path, h, 0.6, outside=False)
    v = res[[n for n in res.dtype.names if n.endswith("PGEP.v")][0]]
    n = min(len(v), len(ref["v"]) - 1)
    # fmpy's master is Jacobi with the input one step late: v within 0.1 %
    err = np.max(np.abs(v[:n] - ref["v"][1:n + 1])) / np.max(ref["v"])
    print(f"SSP (fmpy) vs internal run at h = {h}: max |dv| / max v = {err:.2e}")
    assert err < 1e-3
    # the pedal really acted: braking after the ramp
    assert v[-1] < 0.98 * v[0]
