//! The state of a Python object shared across threads: a `Mutex` that is
//! never waited for while holding the GIL.
//!
//! A thread that held an object's mutex and then needed the GIL (to return
//! from a computation that had released it, or because converting an
//! argument ran Python code and the interpreter switched threads) would
//! deadlock against a thread that held the GIL and waited for the mutex.
//! So: arguments are converted before locking, results are turned into
//! Python objects after unlocking, the closure given here runs no Python
//! code, and a contended lock is waited for with the GIL released.

use std::sync::{Mutex, TryLockError};

use pyo3::prelude::*;

/// Runs `f` on the state behind `m`: at once when the mutex is free (the
/// GIL stays held, for the short getters), else waiting for it with the GIL
/// released.
pub fn with<T: Send, R: Send>(
    py: Python<'_>,
    m: &Mutex<T>,
    f: impl FnOnce(&mut T) -> R + Send,
) -> R {
    match m.try_lock() {
        Ok(mut g) => f(&mut g),
        Err(TryLockError::Poisoned(p)) => f(&mut p.into_inner()),
        Err(TryLockError::WouldBlock) => {
            py.detach(|| f(&mut m.lock().unwrap_or_else(|e| e.into_inner())))
        }
    }
}

/// Runs `f` on the state behind `m` with the GIL released throughout (a
/// long computation: other Python threads run meanwhile).
pub fn with_released<T: Send, R: Send>(
    py: Python<'_>,
    m: &Mutex<T>,
    f: impl FnOnce(&mut T) -> R + Send,
) -> R {
    py.detach(|| f(&mut m.lock().unwrap_or_else(|e| e.into_inner())))
}
