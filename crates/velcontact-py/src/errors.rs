//! The one place where core errors become Python exceptions.
//!
//! The exception classes live in `velcontact/errors.py` (so they can inherit
//! from both `VelcontactError` and a builtin such as `ValueError` or
//! `FileNotFoundError`). Each class is imported once, on its first raise,
//! and cached (a `PyOnceLock` per class, the same caching as
//! `pyo3::import_exception!`, but a failed import falls back to
//! `ValueError` instead of panicking).

use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::PyType;
use velcontact_core::Error;

/// The classes of `velcontact.errors` raised from here, in the order of
/// [`CLASSES`].
const NAMES: [&str; 10] = [
    "VelcontactError",
    "UrdfError",
    "UnknownLinkError",
    "UnknownJointError",
    "ShapeError",
    "NonFiniteError",
    "InvalidInputError",
    "MeshNotFoundError",
    "ConvergenceError",
    "TooLargeError",
];

/// Each class of [`NAMES`], once imported.
static CLASSES: [PyOnceLock<Py<PyType>>; NAMES.len()] = [const { PyOnceLock::new() }; NAMES.len()];

fn class<'py>(py: Python<'py>, name: &str) -> PyResult<&'py Bound<'py, PyType>> {
    let i = NAMES.iter().position(|n| *n == name).unwrap_or(0);
    CLASSES[i].import(py, "velcontact.errors", NAMES[i])
}

/// Converts a core error into the matching `velcontact.errors` exception.
pub fn to_py(err: Error) -> PyErr {
    let msg = err.to_string();
    with_message(&err, msg)
}

/// The exception [`to_py`] raises for `err`, with the message `msg` (the
/// error with its context, where it came through the command's pipeline).
pub fn with_message(err: &Error, msg: String) -> PyErr {
    Python::attach(|py| {
        let name = match err {
            Error::Io { source, .. } if source.kind() == std::io::ErrorKind::NotFound => {
                return PyFileNotFoundError::new_err(msg);
            }
            Error::Io { .. } => return PyOSError::new_err(msg),
            Error::Urdf { .. } => "UrdfError",
            Error::UnknownLink { .. } => "UnknownLinkError",
            Error::UnknownJoint { .. } => "UnknownJointError",
            Error::Dimension { .. } => "ShapeError",
            Error::NonFinite { .. } => "NonFiniteError",
            Error::InvalidArgument { .. } => "InvalidInputError",
            Error::MeshNotFound { .. } => "MeshNotFoundError",
            Error::NoConvergence { .. } => "ConvergenceError",
            Error::TooLarge { .. } => "TooLargeError",
            _ => "VelcontactError",
        };
        match class(py, name) {
            Ok(ty) => PyErr::from_type(ty.clone(), msg),
            Err(_) => PyValueError::new_err(msg),
        }
    })
}

/// A `ShapeError` raised by the bindings themselves.
pub fn shape(what: &str, expected: &str, got: String) -> PyErr {
    to_py(Error::Dimension {
        what: what.to_string(),
        expected: expected.to_string(),
        got,
    })
}

/// An `InvalidInputError` raised by the bindings themselves.
pub fn invalid(what: &str, expected: &str, got: String) -> PyErr {
    to_py(Error::InvalidArgument {
        what: what.to_string(),
        expected: expected.to_string(),
        got,
    })
}

/// Extension to map `Result<T, Error>` into `PyResult<T>`.
pub trait IntoPy<T> {
    /// Maps the error with [`to_py`].
    fn py(self) -> PyResult<T>;
}

impl<T> IntoPy<T> for Result<T, Error> {
    fn py(self) -> PyResult<T> {
        self.map_err(to_py)
    }
}
