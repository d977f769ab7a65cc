"""The FMI 2.0 API driven by hand (fmpy.fmi2.FMU2Slave): misuse gives the right status and a
log message naming the culprit; FMU state get/set and (de)serialisation round-trip.

Expected statuses (FMI 2.0 §2.1.3): invalid arguments and calls in the wrong state are
fmi2Error (3). Each error case uses a fresh instance, since after fmi2Error only
fmi2FreeInstance / fmi2Reset are allowed.
"""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
import textwrap
from ctypes import byref

import numpy as np
import pytest
from fmpy import calloc, free
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2Discard, fmi2Error)

ERROR = {fmi2Error}
OUTPUTS = ["v", "a", "jerk", "a_rp", "T_m", "T_hyd", "w_sun", "w_carrier", "w_ring",
           "delta_s1", "F_s1"]


class Slave:
    """FMU2Slave with a recording logger; use as a context manager (frees the instance)."""

    def __init__(self, model_description, unzipdir, name="test"):
        self.md = model_description
        self.vr = {v.name: v.valueReference for v in model_description.modelVariables}
        self.messages: list[tuple[int, str, str]] = []

        def logger(_component, _instance, status, category, message):
            self.messages.append((int(status), (category or b"").decode("utf-8", "replace"),
                                  (message or b"").decode("utf-8", "replace")))

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(logger)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        from fmpy.logging import addLoggerProxy
        addLoggerProxy(byref(cb))      # formats printf-style messages before our logger
        self._logger, self.callbacks = logger, cb
        self.fmu = FMU2Slave(guid=model_description.guid, unzipDirectory=unzipdir,
                             modelIdentifier=model_description.coSimulation.modelIdentifier,
                             instanceName=name)
        self.fmu.instantiate(callbacks=self.callbacks, loggingOn=True)
        self.freed = False

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.free()

    def free(self):
        if not self.freed:
            self.freed = True
            try:
                self.fmu.terminate()
            except Exception:
                pass
            self.fmu.freeInstance()

    def init(self, stop_time=None, **params):
        self.fmu.setupExperiment(startTime=0.0, stopTime=stop_time)
        self.set(**params)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def set(self, **params):
        for name, value in params.items():
            v = next(x for x in self.md.modelVariables if x.name == name)
            if v.type == "Integer":
                self.fmu.setInteger([v.valueReference], [int(value)])
            else:
                self.fmu.setReal([v.valueReference], [float(value)])

    def get(self, names=OUTPUTS):
        return np.array(self.fmu.getReal([self.vr[n] for n in names]))

    def run(self, t_start, t_end, h=1e-3, names=OUTPUTS):
        rows = []
        n = int(round((t_end - t_start) / h))
        for k in range(n):
            self.fmu.doStep(currentCommunicationPoint=t_start + k * h, communicationStepSize=h)
            rows.append(self.get(names))
        return np.array(rows)

    def error_text(self) -> str:
        return "\n".join(f"[{s}] {c}: {m}" for s, c, m in self.messages)


def expect_status(exc_info, allowed=ERROR):
    e = exc_info.value
    assert e.status in allowed, f"{e.function} returned {e.status}, expected one of {sorted(allowed)}"


def assert_logged(slave: Slave, pattern: str, min_status: int = fmi2Discard):
    rx = re.compile(pattern, re.IGNORECASE)
    hits = [m for s, _c, m in slave.messages if s >= min_status and rx.search(m)]
    assert hits, (f"no log message with status >= {min_status} matching /{pattern}/; got:\n"
                  + (slave.error_text() or "(no messages)"))


@pytest.fixture
def slave(model_description, unzipdir):
    s = Slave(model_description, unzipdir)
    yield s
    s.free()


# ------------------------------------------------------------------ invalid parameter values
@pytest.mark.parametrize("value", [0, 9])
def test_N_out_of_range(slave, value):
    with pytest.raises(FMICallException) as ei:
        slave.fmu.setInteger([slave.vr["N"]], [value])
    expect_status(ei)
    assert_logged(slave, r"\bN\b")


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_v0_not_finite(slave, value):
    with pytest.raises(FMICallException) as ei:
        slave.fmu.setReal([slave.vr["v0"]], [value])
    expect_status(ei)
    assert_logged(slave, r"\bv0\b")


@pytest.mark.parametrize("name, value, message", [
    ("vehicle_mass", 1e30, "vehicle_mass = 1e30 kg is outside [100, 100000] kg"),
    ("vehicle_mass", 50.0, "vehicle_mass = 50 kg is outside [100, 100000] kg"),
    ("frontal_area", 25.0, "frontal_area = 25 m2 is outside [0, 20] m2"),
    ("v0", -1.0, "v0 = -1 m/s is outside [0, 83.33333333333333] m/s"),
    ("tsrbm_dt", 0.0, "tsrbm_dt = 0 s is outside [0.001, 5] s"),
    ("N", 9, "N = 9 is outside [1, 8]"),
])
def test_parameter_past_its_declared_range(slave, model_description, name, value, message):
    """Each parameter's min/max in modelDescription.xml is the range the FMU enforces: a value
    past it is refused with the variable, value, unit and range named."""
    v = next(x for x in model_description.modelVariables if x.name == name)
    lo, hi = float(v.min), float(v.max)
    assert not lo <= value <= hi, f"{name} = {value} inside the declared [{lo}, {hi}]"
    with pytest.raises(FMICallException) as ei:
        slave.set(**{name: value})
    expect_status(ei)
    assert_logged(slave, re.escape(message))


def test_every_numeric_parameter_declares_min_and_max(model_description):
    missing = [v.name for v in model_description.modelVariables
               if v.causality == "parameter" and v.type in ("Real", "Integer")
               and (v.min is None or v.max is None)]
    assert not missing, f"parameters without a declared min/max: {missing}"


def test_declared_bounds_are_accepted(model_description, unzipdir):
    """Setting a parameter to its declared min or max is accepted (except where a cross-field
    rule of the default set forbids it: the motor envelope for T_md, lash_hold_torque and the
    envelope itself; the regenerative fade band low <= high, spec §17.2)."""
    envelope = {"T_md", "lash_hold_torque", "motor_peak_torque", "motor_peak_regen_torque",
                "regen_fade_high", "regen_fade_low"}
    refused = []
    for v in model_description.modelVariables:
        if v.causality != "parameter" or v.type not in ("Real", "Integer") or v.name in envelope:
            continue
        for b in (v.min, v.max):
            s = Slave(model_description, unzipdir)
            try:
                s.set(**{v.name: float(b)})
            except FMICallException:
                refused.append((v.name, b, s.error_text()))
            finally:
                s.free()
    assert not refused, f"declared bounds refused: {refused}"


# ------------------------------------------------------------------ unknown value reference
def test_unknown_value_reference_get(slave):
    slave.init(stop_time=0.1)
    with pytest.raises(FMICallException) as ei:
        slave.fmu.getReal([999999])
    expect_status(ei)
    assert_logged(slave, r"999999")


def test_unknown_value_reference_set(slave):
    with pytest.raises(FMICallException) as ei:
        slave.fmu.setReal([999999], [1.0])
    expect_status(ei)
    assert_logged(slave, r"999999")


# ------------------------------------------------------------------ doStep misuse
def test_negative_step_size(slave):
    slave.init(stop_time=0.1)
    with pytest.raises(FMICallException) as ei:
        slave.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=-1e-3)
    expect_status(ei)
    assert_logged(slave, r"step")


def test_step_past_stop_time(slave):
    slave.init(stop_time=0.01)
    slave.run(0.0, 0.01, h=1e-3, names=["v"])
    with pytest.raises(FMICallException) as ei:
        slave.fmu.doStep(currentCommunicationPoint=0.01, communicationStepSize=1e-3)
    expect_status(ei)
    assert_logged(slave, r"stop")


def test_step_before_exit_initialization(slave):
    slave.fmu.setupExperiment(startTime=0.0, stopTime=0.1)
    with pytest.raises(FMICallException) as ei:
        slave.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-3)
    expect_status(ei)
    assert_logged(slave, r"step")


def test_step_in_initialization_mode(slave):
    slave.fmu.setupExperiment(startTime=0.0, stopTime=0.1)
    slave.fmu.enterInitializationMode()
    with pytest.raises(FMICallException) as ei:
        slave.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-3)
    expect_status(ei)
    assert_logged(slave, r"step")


def test_fixed_parameter_after_initialization(slave):
    slave.init(stop_time=0.1)
    with pytest.raises(FMICallException) as ei:
        slave.fmu.setInteger([slave.vr["N"]], [3])
    expect_status(ei)
    assert_logged(slave, r"\bN\b")


def test_valid_calls_are_ok_and_silent_about_errors(slave):
    slave.init(stop_time=0.05, N=3, v0=20.0)
    out = slave.run(0.0, 0.05, h=1e-3)
    assert np.all(np.isfinite(out))
    assert not [m for m in slave.messages if m[0] >= fmi2Error], slave.error_text()


# ------------------------------------------------------------------ FMU state
def test_get_set_fmu_state_round_trip(slave):
    slave.init(stop_time=0.3)
    slave.run(0.0, 0.19, h=1e-3)
    state = slave.fmu.getFMUstate()
    a = slave.run(0.19, 0.23, h=1e-3)            # through t0 and the first impact
    slave.fmu.setFMUstate(state)
    b = slave.run(0.19, 0.23, h=1e-3)
    assert np.array_equal(a, b), f"max |Δ| after setFMUstate: {np.max(np.abs(a - b))}"
    slave.fmu.freeFMUstate(state)


def test_serialize_deserialize_round_trip(model_description, unzipdir):
    with Slave(model_description, unzipdir, "a") as s1:
        s1.init(stop_time=0.3)
        s1.run(0.0, 0.19, h=1e-3)
        state = s1.fmu.getFMUstate()
        blob = s1.fmu.serializeFMUstate(state)
        assert isinstance(blob, bytes) and len(blob) > 0
        a = s1.run(0.19, 0.23, h=1e-3)
        # same instance: restore from the bytes
        st2 = s1.fmu.deSerializeFMUstate(blob)
        s1.fmu.setFMUstate(st2)
        b = s1.run(0.19, 0.23, h=1e-3)
        assert np.array_equal(a, b), f"max |Δ| after deSerialize: {np.max(np.abs(a - b))}"
        s1.fmu.freeFMUstate(state)
        s1.fmu.freeFMUstate(st2)
    # another instance, same parameters: continues identically from the bytes
    with Slave(model_description, unzipdir, "b") as s2:
        s2.init(stop_time=0.3)
        st3 = s2.fmu.deSerializeFMUstate(blob)
        s2.fmu.setFMUstate(st3)
        c = s2.run(0.19, 0.23, h=1e-3)
        assert np.array_equal(a, c), f"max |Δ| in a new instance: {np.max(np.abs(a - c))}"
        s2.fmu.freeFMUstate(st3)


CORRUPT_SCRIPT = textwrap.dedent(r"""
    import json, os, random, sys
    from test_errors import Slave
    from fmpy import read_model_description
    from fmpy.fmi1 import FMICallException
    md = read_model_description(sys.argv[1])
    s = Slave(md, sys.argv[2], "corrupt")
    s.init(stop_time=0.3)
    s.run(0.0, 0.05, h=1e-3, names=["v"])
    blob = s.fmu.serializeFMUstate(s.fmu.getFMUstate())
    rnd = random.Random(1)
    n = len(blob)
    cases = {
        "empty": b"",
        "truncated_8": blob[:8],
        "truncated_half": blob[: n // 2],
        "extended": blob + b"\x00" * 16,
        "garbage_same_length": bytes(rnd.randrange(256) for _ in range(n)),
        "header_flipped": bytes([blob[0] ^ 0xFF]) + blob[1:],
        "middle_flipped": blob[: n // 2] + bytes([blob[n // 2] ^ 0xFF]) + blob[n // 2 + 1:],
        "tail_flipped": blob[:-1] + bytes([blob[-1] ^ 0xFF]),
    }
    out = {}
    for name, bad in cases.items():
        s.messages.clear()
        try:
            s.fmu.deSerializeFMUstate(bad)
            out[name] = {"status": 0, "messages": [m for _, _, m in s.messages]}
        except FMICallException as e:
            out[name] = {"status": e.status, "messages": [m for _, _, m in s.messages]}
    s.free()
    print("RESULT " + json.dumps(out))
""")


def test_corrupt_serialized_state_is_an_error_not_a_crash(fmu_path, unzipdir):
    import os
    here = os.path.dirname(os.path.abspath(__file__))
    scripts = os.path.join(os.path.dirname(os.path.dirname(here)), "scripts")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([here, scripts, os.environ.get("PYTHONPATH", "")]))
    p = subprocess.run([sys.executable, "-c", CORRUPT_SCRIPT, fmu_path, unzipdir, here],
                       capture_output=True, text=True, timeout=120, env=env)
    assert p.returncode == 0, f"subprocess crashed (rc {p.returncode}):\n{p.stdout[-2000:]}\n{p.stderr[-2000:]}"
    line = [x for x in p.stdout.splitlines() if x.startswith("RESULT ")]
    assert line, p.stdout + p.stderr
    res = json.loads(line[-1][len("RESULT "):])
    # Flipping a payload byte may still give a decodable state only if the format has no
    # integrity check; every case here must be rejected (the format should carry a checksum).
    bad = {k: v for k, v in res.items() if v["status"] not in ERROR}
    assert not bad, f"accepted or wrong status: {bad}"
    silent = [k for k, v in res.items() if not v["messages"]]
    assert not silent, f"no log message for {silent}"
