"""Parameter sweeps of dist/PGEP.fmu (``sweep``) and scipy's differential evolution of the
TS-RBM cubic on the same task function (``de``), serial or on Dask."""
