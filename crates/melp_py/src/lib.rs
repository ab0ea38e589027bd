//! `melp._core`: Python bindings of `slip_core` (SLIP, policy, ARS) and
//! `digit_control` (Digit's kinematics and phase controller). Each binding
//! only converts types (numpy arrays in and out), releases the GIL around
//! long work, and turns a core error into a `ValueError` that names the argument. A panic
//! in the core is caught and reported as a `ValueError` too; it never
//! unwinds into Python.

mod ars;
mod controller;
mod convert;
mod fields;
mod kinematics;
mod policy;
mod slip;

use pyo3::prelude::*;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    slip::register(m)?;
    policy::register(m)?;
    ars::register(m)?;
    kinematics::register(m)?;
    controller::register(m)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
