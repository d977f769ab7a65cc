//! # pgep — planetary-gear electrical powertrain (PGEP) transient torsional model
//!
//! A safe-Rust library of the corrected PGEP model of `model-spec.md` (seed: Wang et al.,
//! MSSP 2021) and, in [`fmi2`], an FMI 2.0 Co-Simulation C ABI around it.
//!
//! Every `§N` reference in this crate cites `modelDescription/documentation/model-spec.md`.
//!
//! Data flows one way: [`params::Params`] → derived constants ([`model::gear::GearSet`],
//! [`shaper::Shaper`], [`model::Model`], all immutable once built) → [`sim::Simulation`]
//! (state, solver workspace and the runtime state [`model::RunState`]: outside inputs and the
//! shaper's discrete state) → samples ([`model::Outputs`]) → [`metrics`]. The FMU, the CLI and
//! the optimiser all use the same [`sim::Simulation`].
//! Applications over the library (the paper's comparison, the optimiser reports, the table and
//! trajectory writers) sit in [`app`]; the `pgep` binary only adds the command line.
//!
//! Unsafe code is denied crate-wide and allowed only in the FMI ABI modules
//! [`fmi2::boundary`] and [`fmi2::exports`]: the physics, solver, shapers and optimiser are
//! safe Rust by construction.
#![deny(unsafe_code)]
#![deny(unsafe_op_in_unsafe_fn)]

pub mod app;
pub mod fmi2;
pub mod inputs;
pub mod metrics;
pub mod model;
pub mod optimize;
pub mod params;
pub mod shaper;
pub mod sim;
pub mod solver;
