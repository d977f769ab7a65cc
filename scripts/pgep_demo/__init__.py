"""PGEP demo and test helpers (Python side of the project).

One implementation of the spec's §8/§15.4 metrics (``metrics``), the analytic braking
commands of §7 (``physics``), loaders for the reference data in ``tests/data`` (``data``),
a thin fmpy wrapper for ``dist/PGEP.fmu`` (``fmu``), and the demo that reproduces the
paper's Table 3 and figures through the FMU (``cli``; run ``scripts/demo``).

The tests in ``tests/python`` import this package (pytest.ini puts ``scripts`` on the path),
so the demo and the tests cannot disagree about a metric's definition.
"""

__all__ = ["paths", "physics", "metrics", "data", "fmu"]
