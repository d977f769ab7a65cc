"""Build and maintenance tools: SSP and vehicle-FMU packers (``build_ssp``,
``build_vehicle_fmu``), the README's variable table (``readme_table``) and the refresh of the
reference data and the spec texts (``trim_reference_data``)."""
