//! Progress and cancellation of a long run, shared between the caller and the workers.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use crate::error::{RegenError, Result};

/// Shared between the caller and the workers of a long run: work items done, and a stop
/// request the workers honour between items (a movement, a case, a command).
#[derive(Debug, Default)]
pub struct RunControl {
    pub movements_done: AtomicUsize,
    pub cancel: AtomicBool,
}

impl RunControl {
    /// `Err(Cancelled)` once a stop was asked for.
    pub fn check(control: Option<&RunControl>) -> Result<()> {
        if control.is_some_and(|c| c.cancel.load(Ordering::Relaxed)) {
            Err(RegenError::Cancelled)
        } else {
            Ok(())
        }
    }

    /// Count one finished item.
    pub fn done(control: Option<&RunControl>) {
        if let Some(c) = control {
            c.movements_done.fetch_add(1, Ordering::Relaxed);
        }
    }
}
