"""pgep_py: the project's one Python package (tests, demo, sweeps, DE, co-simulation, tools).

* ``params``: the physics numbers Python needs, read from ``src/data/pgep-*.toml`` (the one copy);
* ``metrics`` (spec §8, §15.4, §16 metrics) and ``objective`` (the objective J of §8/§15.7,
  the same keys and lash guard as the crate's ``metrics::objective``);
* ``physics``: closed-form parts of the model (§3, §6, §7), the tests' oracle;
* ``data``: loaders for the reference data in ``tests/data``; ``fmu``: a thin fmpy wrapper for
  ``dist/PGEP.fmu``; ``report``/``plots``/``demo``: the paper's Table 3 and figures through the
  FMU (``scripts/demo``);
* ``cosim``: fmpy masters (outside driver, outside vehicle body, SSP master) and the pythonfmu
  vehicle-body FMU; ``sweep``: parameter sweeps and the differential evolution on Dask;
  ``tools``: SSP/FMU packers, the README table, the reference-data refresher.

Every tool runs from the repository root as ``.venv/bin/python -m pgep_py.<sub>.<tool> --help``
(``scripts/_venv.sh`` puts ``scripts/`` on the venv's path with a ``.pth`` file; pytest.ini sets
``pythonpath = scripts`` for the tests).
"""
