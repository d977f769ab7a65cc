"""Co-simulation with fmpy as master: an outside driver (``driver``), an outside vehicle body
(``vehicle``, ``body``), a fixed-step SSP master (``ssp_master``), and the pythonfmu source of
the vehicle-body FMU (``vehicle_fmu/PGEPVehicle.py``)."""
