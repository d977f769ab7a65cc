"""Many instantiate/free and load/unload cycles in one process do not crash.

fmpy unloads the shared library after every fmi2FreeInstance, so the FMU must keep no threads
or globals that outlive an instance. Each loop runs in a subprocess (crash isolation): a
segfault shows up as a non-zero return code instead of killing pytest.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

CYCLES = 200

PRELUDE = textwrap.dedent(r"""
    import sys
    from fmpy import read_model_description
    from fmpy.fmi2 import FMU2Slave
    fmu_path, unzipdir, cycles = sys.argv[1], sys.argv[2], int(sys.argv[3])
    md = read_model_description(fmu_path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    def new(name):
        return FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                         modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
""")

# one library load, many instances created and freed through the raw FMI calls
INSTANTIATE_FREE = PRELUDE + textwrap.dedent(r"""
    fmu = new("keep")
    for i in range(cycles):
        fmu.instanceName = f"inst{i}"
        fmu.instantiate()
        if i % 10 == 0:                      # every 10th: a real initialisation and a step
            fmu.setupExperiment(startTime=0.0, stopTime=1e-3)
            fmu.enterInitializationMode()
            fmu.exitInitializationMode()
            fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-3)
            assert fmu.getReal([vr["v"]])[0] > 0
            fmu.terminate()
        fmu.fmi2FreeInstance(fmu.component)   # free, but keep the library loaded
    fmu.freeLibrary()
    print("OK", cycles)
""")

# load the library, instantiate, initialise, step, free and unload, many times
LOAD_UNLOAD = PRELUDE + textwrap.dedent(r"""
    for i in range(cycles):
        fmu = new(f"inst{i}")
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0, stopTime=1e-3)
        fmu.setInteger([vr["N"]], [1 + i % 8])
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-4)
        assert fmu.getReal([vr["v"]])[0] > 0
        fmu.terminate()
        fmu.freeInstance()                   # fmi2FreeInstance + unload the library
    print("OK", cycles)
""")

# instances alive at the same time, freed in another order
INTERLEAVED = PRELUDE + textwrap.dedent(r"""
    for i in range(cycles // 10):
        fmus = [new(f"inst{i}_{k}") for k in range(4)]
        for f in fmus:
            f.instantiate()
        for f in fmus[1::2] + fmus[0::2]:
            f.freeInstance()
    print("OK", cycles // 10)
""")


@pytest.mark.parametrize("script", [INSTANTIATE_FREE, LOAD_UNLOAD, INTERLEAVED],
                         ids=["instantiate_free", "load_unload", "interleaved"])
def test_cycles_do_not_crash(fmu_path, unzipdir, script):
    p = subprocess.run([sys.executable, "-c", script, fmu_path, unzipdir, str(CYCLES)],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, (f"return code {p.returncode} (negative = killed by a signal)\n"
                               f"stdout: {p.stdout[-2000:]}\nstderr: {p.stderr[-3000:]}")
    assert p.stdout.strip().splitlines()[-1].startswith("OK")
