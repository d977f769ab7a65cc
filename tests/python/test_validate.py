"""dist/PGEP.fmu against the interface contract (shared/spec/fmu-interface.md)."""

from __future__ import annotations

import zipfile

import pytest

from pgep_py.fmu import CONTRACT_OUTPUTS, EXTRA_OUTPUTS

# name: (type, unit, default start); unit None = Integer (FMI 2.0 Integers carry no unit)
CONTRACT_PARAMETERS = {
    "N": ("Integer", None, 4),
    "v0": ("Real", "m/s", 22.2222),
    "T_md": ("Real", "N.m", 50.0),
    "t0": ("Real", "s", 0.2),
    "distribution": ("Integer", None, 3),
    "shaper": ("Integer", None, 0),
    "tsrbm_dt": ("Real", "s", 0.09),
    "backlash_sun": ("Real", "m", 5.682e-5),
    "backlash_ring": ("Real", "m", 5.682e-5),
    "mesh_stiffness_scale": ("Real", "1", 1.0),
}
OUTPUT_UNITS = {"v": "m/s", "a": "m/s2", "jerk": "m/s3", "a_rp": "m/s2", "T_m": "N.m",
                "T_hyd": "N.m"}
EXTRA_UNITS = {"w_sun": "rad/s", "w_carrier": "rad/s", "w_ring": "rad/s", "v_ref": "m/s",
               "a_rp_planet_rms": "m/s2"}


def _unit(v):
    if v.unit is not None:
        return v.unit
    if v.declaredType is not None:
        return getattr(v.declaredType, "unit", None)
    return None


def test_validate_fmu_reports_no_problems(fmu_path):
    from fmpy.validation import validate_fmu
    problems = validate_fmu(fmu_path)
    assert problems == [], "\n".join(map(str, problems))


def test_identity(model_description, fmu_path):
    md = model_description
    assert md.fmiVersion == "2.0"
    assert md.modelName == "PGEP"
    assert md.coSimulation is not None, "no <CoSimulation> element"
    assert md.coSimulation.modelIdentifier == "pgep"
    with zipfile.ZipFile(fmu_path) as z:
        names = set(z.namelist())
    assert "modelDescription.xml" in names
    assert "binaries/linux64/pgep.so" in names


def test_documentation_ships_the_spec(fmu_path):
    """documentation/ holds the texts every `§N` reference cites, byte for byte the
    repository's copies (modelDescription/documentation/, refreshed by
    pgep_py.tools.trim_reference_data), beside the generated index.html."""
    from pgep_py.paths import SPEC_DIR

    with zipfile.ZipFile(fmu_path) as z:
        names = set(z.namelist())
        for doc in ("model-spec.md", "fmu-interface.md"):
            entry = f"documentation/{doc}"
            assert entry in names, f"{entry} missing from {fmu_path}: {sorted(names)}"
            assert z.read(entry) == (SPEC_DIR / doc).read_bytes(), f"{entry} is stale"
        assert "documentation/index.html" in names
    spec = (SPEC_DIR / "model-spec.md").read_text()
    for section in ("## 8. Outputs and metrics", "### 15.7 Optimisation set-up"):
        assert section in spec, section      # the sections the metric/objective code cites


def test_default_experiment(model_description):
    de = model_description.defaultExperiment
    assert de is not None, "no <DefaultExperiment>"
    assert float(de.startTime) == 0.0
    assert float(de.stopTime) == pytest.approx(1.0)
    assert de.stepSize is not None, "DefaultExperiment has no stepSize"
    assert 0 < float(de.stepSize) <= 1e-3


def test_state_capabilities(model_description):
    cs = model_description.coSimulation
    assert cs.canGetAndSetFMUstate, "canGetAndSetFMUstate must be true (tests use it)"
    assert cs.canSerializeFMUstate, "canSerializeFMUstate must be true (tests use it)"


@pytest.mark.parametrize("name", list(CONTRACT_PARAMETERS))
def test_contract_parameter(variables, name):
    typ, unit, start = CONTRACT_PARAMETERS[name]
    assert name in variables, f"parameter {name} missing"
    v = variables[name]
    assert v.causality == "parameter", f"{name}: causality {v.causality}"
    assert v.type == typ, f"{name}: type {v.type}, contract {typ}"
    if typ == "Real":
        got = _unit(v)
        if unit == "1":
            assert got in ("1", None, ""), f"{name}: unit {got!r}, contract dimensionless"
        else:
            assert got == unit, f"{name}: unit {got!r}, contract {unit!r}"
        assert v.start is not None, f"{name}: no start value"
        assert float(v.start) == pytest.approx(start, rel=1e-4), f"{name}: start {v.start}"
    else:
        assert v.start is not None, f"{name}: no start value"
        assert int(v.start) == start, f"{name}: start {v.start}"
    if name == "N":
        assert v.variability == "fixed", "N is structural: variability must be fixed"
        if v.min is not None:
            assert int(v.min) == 1
        if v.max is not None:
            assert int(v.max) == 8


@pytest.mark.parametrize("name", CONTRACT_OUTPUTS)
def test_contract_output(variables, name):
    assert name in variables, f"output {name} missing"
    v = variables[name]
    assert v.causality == "output", f"{name}: causality {v.causality}"
    assert v.type == "Real"
    assert _unit(v) == OUTPUT_UNITS[name], f"{name}: unit {_unit(v)!r}"


@pytest.mark.parametrize("name", EXTRA_OUTPUTS + [f"{k}{i}" for k in ("delta_s", "delta_r", "F_s", "F_r") for i in (1, 2, 3, 4)])
def test_further_outputs_used_by_tests(variables, name):
    """Not in the contract's table, but the contract's prose lists them and the tests need them."""
    assert name in variables, f"output {name} missing"
    v = variables[name]
    assert v.causality == "output" and v.type == "Real"
    if name in EXTRA_UNITS:
        assert _unit(v) == EXTRA_UNITS[name], f"{name}: unit {_unit(v)!r}"
    elif name.startswith("delta"):
        assert _unit(v) == "m"
    else:
        assert _unit(v) == "N"


def test_variable_names_unique_and_value_references_distinct(model_description):
    names = [v.name for v in model_description.modelVariables]
    assert len(names) == len(set(names))
    by_type = {}
    for v in model_description.modelVariables:
        by_type.setdefault(v.type, []).append(v.valueReference)
    for typ, vrs in by_type.items():
        assert len(vrs) == len(set(vrs)), f"duplicate {typ} value references"
