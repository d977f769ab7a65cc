//! FMI 2.0 Co-Simulation ABI (all `unsafe` of the crate lives here).
