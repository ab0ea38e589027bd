//! The one error type of the core. Every public entry point validates its
//! inputs and returns a [`MelpError`] naming the offending argument; a panic in
//! this crate is a bug.

use thiserror::Error;

/// An invalid input to a public function of the core.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum MelpError {
    /// A scalar argument outside its domain (non-finite, non-positive, ...).
    #[error("{name} must be {requirement}, got {value}")]
    InvalidValue {
        name: &'static str,
        requirement: &'static str,
        value: f64,
    },
    /// An array argument holding a NaN or an infinity.
    #[error("{name} must be finite, found {value} at index {index}")]
    NonFinite {
        name: &'static str,
        index: usize,
        value: f64,
    },
    /// An array argument of the wrong size or shape.
    #[error("{name} has shape {found}, expected {expected}")]
    Shape {
        name: &'static str,
        expected: String,
        found: String,
    },
    /// Any other invalid argument, with a sentence saying why.
    #[error("{name}: {message}")]
    Invalid { name: &'static str, message: String },
    /// A file that could not be read, written or parsed.
    #[error("{path}: {message}")]
    Io { path: String, message: String },
}

pub type Result<T> = std::result::Result<T, MelpError>;

/// `Ok(value)` when `value` is finite and strictly positive.
pub fn positive(name: &'static str, value: f64) -> Result<f64> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(MelpError::InvalidValue {
            name,
            requirement: "finite and > 0",
            value,
        })
    }
}

/// `Ok(())` when every element of `values` is finite.
pub fn finite(name: &'static str, values: &[f64]) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(index) => Err(MelpError::NonFinite {
            name,
            index,
            value: values[index],
        }),
    }
}

/// `Ok(())` when `values` has `expected` elements.
pub fn length(name: &'static str, values_len: usize, expected: usize) -> Result<()> {
    if values_len == expected {
        Ok(())
    } else {
        Err(MelpError::Shape {
            name,
            expected: format!("({expected},)"),
            found: format!("({values_len},)"),
        })
    }
}
