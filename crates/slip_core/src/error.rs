//! The one error type of the core. Every public entry point validates its
//! inputs and returns a [`MelpError`] naming the offending argument; a panic in
//! this crate is a bug.
//!
//! Also here: [`at_most`], the check every size derived from input goes
//! through before anything is allocated, and [`Interrupt`], the flag that
//! stops a long computation early (the Python bindings raise it on Ctrl-C).

use std::sync::atomic::{AtomicBool, Ordering};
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
    /// A size derived from an argument above its documented bound.
    #[error("{name}: {what} = {value} exceeds the bound of {limit}")]
    TooLarge {
        name: &'static str,
        what: &'static str,
        value: f64,
        limit: usize,
    },
    /// The caller raised the [`Interrupt`] of a long computation.
    #[error("interrupted")]
    Interrupted,
}

pub type Result<T> = std::result::Result<T, MelpError>;

impl MelpError {
    /// The argument the error is about (`None` for files and interrupts).
    pub fn name(&self) -> Option<&'static str> {
        match self {
            MelpError::InvalidValue { name, .. }
            | MelpError::NonFinite { name, .. }
            | MelpError::Shape { name, .. }
            | MelpError::Invalid { name, .. }
            | MelpError::TooLarge { name, .. } => Some(name),
            MelpError::Io { .. } | MelpError::Interrupted => None,
        }
    }
}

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

/// `Ok(())` when the size `value` (what the argument `name` asks for,
/// described by `what`) is at most `limit`. Sizes are passed as `f64` so
/// that a product or quotient that does not fit a `usize` is still checked.
pub fn at_most(name: &'static str, what: &'static str, value: f64, limit: usize) -> Result<()> {
    if value <= limit as f64 {
        Ok(())
    } else {
        Err(MelpError::TooLarge {
            name,
            what,
            value,
            limit,
        })
    }
}

/// A flag that asks a long computation to stop: checked between the items of
/// a batch and between the evaluations of a search, never inside one
/// bounded step. Raised from any thread.
#[derive(Debug, Default)]
pub struct Interrupt(AtomicBool);

impl Interrupt {
    /// Asks the computation holding this flag to stop.
    pub fn raise(&self) {
        self.0.store(true, Ordering::Relaxed);
    }

    /// `Err(MelpError::Interrupted)` once the flag is raised.
    pub fn check(&self) -> Result<()> {
        if self.0.load(Ordering::Relaxed) {
            Err(MelpError::Interrupted)
        } else {
            Ok(())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_above_the_bound_are_errors_naming_the_argument_and_bound() {
        assert!(at_most("dt", "samples", 10.0, 10).is_ok());
        let error = at_most("dt", "samples", 5e12, 1_000_000).unwrap_err();
        let message = error.to_string();
        assert!(
            message.contains("dt") && message.contains("1000000"),
            "{message}"
        );
        assert!(at_most("dt", "samples", f64::NAN, 10).is_err());
        assert!(at_most("dt", "samples", f64::INFINITY, 10).is_err());
    }

    #[test]
    fn an_interrupt_is_an_error_once_raised() {
        let interrupt = Interrupt::default();
        assert!(interrupt.check().is_ok());
        interrupt.raise();
        assert_eq!(interrupt.check(), Err(MelpError::Interrupted));
    }
}
