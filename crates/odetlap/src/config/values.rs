//! The rules on single settings, shared by the methods' settings.

use crate::error::{Error, Result};

/// Checks a value step: finite and > 0 when given.
pub(crate) fn check_value_step(step: Option<f64>) -> Result<()> {
    match step {
        Some(q) if !(q.is_finite() && q > 0.0) => Err(Error::config(format!(
            "value step must be finite and > 0 (was {q})"
        ))),
        _ => Ok(()),
    }
}

/// `Ok` when `v` is finite and > 0, else the error naming `name`.
pub(crate) fn positive(name: &str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(Error::config(format!(
            "{name} must be finite and > 0 (was {v})"
        )))
    }
}
