//! Errors, in two kinds that callers must never confuse:
//!
//! - [`InputError`]: the user's input is refused. It names the field (a dotted path such as
//!   `vehicle.wheels[3].mass_kg`) and says what is allowed, so the CLI, the page and the URL
//!   decoder can all show it verbatim next to that input. Retrying does not help; editing does.
//! - [`Fault`]: something inside went wrong (a broken invariant, a value that would not
//!   convert). It is a bug, not the user's doing; on the page a fresh worker may retry it.
//!
//! [`Error`] carries either across boundaries that must keep them apart (the wasm bindings
//! flatten it into a tagged JS object there).

use serde::{Deserialize, Serialize};
use std::fmt;

#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct InputError {
    pub field: String,
    pub message: String,
}

impl InputError {
    pub fn new(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            message: message.into(),
        }
    }

    /// Prefixes the field path, so nested validators can report `setup.road.speed_kmh`.
    pub fn within(mut self, parent: &str) -> Self {
        self.field = if self.field.is_empty() {
            parent.to_string()
        } else {
            format!("{parent}.{}", self.field)
        };
        self
    }
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.field, self.message)
    }
}

impl std::error::Error for InputError {}

/// An internal fault: a bug or a broken invariant, never a problem with the user's input.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Fault {
    pub message: String,
}

impl Fault {
    pub fn new(message: impl Into<String>) -> Self {
        Self {
            message: message.into(),
        }
    }
}

impl fmt::Display for Fault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "internal fault: {}", self.message)
    }
}

impl std::error::Error for Fault {}

/// Either kind of error, for code that can meet both.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Error {
    Input(InputError),
    Fault(Fault),
}

impl From<InputError> for Error {
    fn from(e: InputError) -> Self {
        Error::Input(e)
    }
}

impl From<Fault> for Error {
    fn from(e: Fault) -> Self {
        Error::Fault(e)
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Input(e) => e.fmt(f),
            Error::Fault(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for Error {}

/// Checks `lo <= value <= hi` and finiteness, naming the field and the unit in the message.
pub fn check_range(
    field: &str,
    value: f64,
    lo: f64,
    hi: f64,
    unit: &str,
) -> Result<(), InputError> {
    check_range_with(|| field.to_string(), value, (lo, hi), unit)
}

/// [`check_range`] for a field whose name is built only when the value is refused: a search
/// validates every allocation it rates, and formatting 24 names each time showed in profiles.
pub fn check_range_with(
    field: impl FnOnce() -> String,
    value: f64,
    (lo, hi): (f64, f64),
    unit: &str,
) -> Result<(), InputError> {
    if !value.is_finite() || value < lo || value > hi {
        return Err(InputError::new(
            field(),
            format!("must be a number from {lo} to {hi} {unit}, got {value}")
                .trim_end()
                .to_string(),
        ));
    }
    Ok(())
}

/// Checks `0 < value <= hi` and finiteness.
pub fn check_positive(field: &str, value: f64, hi: f64, unit: &str) -> Result<(), InputError> {
    if !value.is_finite() || value <= 0.0 || value > hi {
        return Err(InputError::new(
            field,
            format!("must be a positive number up to {hi} {unit}, got {value}"),
        ));
    }
    Ok(())
}
