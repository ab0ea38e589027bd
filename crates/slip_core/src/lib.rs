//! The deterministic core of MELP (Model Embedded Linear Policies):
//!
//! - [`slip`]: the Spring-Loaded Inverted Pendulum template model — stance
//!   integration with precise liftoff, ballistic flight, hop references,
//!   the apex return map and its fixed points, batched in parallel;
//! - [`policy`]: the sparse linear policy `a = W s` with a mask of
//!   trainable entries;
//! - [`ars`]: Augmented Random Search (V1, V2 and their top-b variants)
//!   driven by ask/tell, with a counter-based RNG and a running observation
//!   normalizer.
//!
//! Beside them: [`ode`] (the DOP853 integrator under the SLIP stance),
//! [`error`] (the one error type, naming the offending argument) and [`io`]
//! (atomic file writes).
//!
//! Nothing here knows of Digit (its layout, kinematics, phase controller and
//! task are in `digit_control`), of MuJoCo or of Python (`melp_py` binds
//! it).

pub mod ars;
pub mod error;
pub mod io;
pub mod ode;
pub mod policy;
pub mod slip;

pub use error::{MelpError, Result};
pub use nalgebra;
