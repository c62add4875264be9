//! The compiled core of aeroharvest: 2D point-vortex kernels, the UVLM lattice and wake, and one
//! aerodynamic evaluation of an array of rigid plates.
//!
//! ```
//! use aeroharvest::kernel::{induced_velocity, INV_TWO_PI};
//! // A unit clockwise vortex at the origin induces v = −1/2π at (1, 0).
//! let (mut u, mut v) = ([0.0], [0.0]);
//! induced_velocity(&[1.0], &[0.0], &[0.0], &[0.0], &[1.0], 0.0, &mut u, &mut v);
//! assert!((v[0] + INV_TWO_PI).abs() < 1e-15 && u[0] == 0.0);
//! ```

/// One aerodynamic evaluation: circulations and unsteady-Bernoulli loads over a frozen wake.
pub mod aero;
/// pyo3 wrappers: numpy in and out, GIL released, errors as Python exceptions.
mod bindings;
/// Fast multipole method for large vortex sets (quadtree, complex expansions).
pub mod fmm;
/// Regularised point-vortex kernel and direct sums, parallel over targets.
pub mod kernel;
/// Plate geometry and influence-matrix assembly.
pub mod lattice;
/// The wake store and its convection.
pub mod wake;
