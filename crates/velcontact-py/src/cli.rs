//! `velcontact._velcontact.run_cli`: the `velcontact` command run in
//! process, for the package's console script (`velcontact.cli.main`), so
//! that `pip install velcontact` gives the command without cargo.

use pyo3::prelude::*;

/// Runs the ``velcontact`` command with ``args`` (the program's name
/// first, as in ``sys.argv``) and returns its exit code: 0 done, 1 error,
/// 2 bad arguments, 3 done with input skipped. It writes to the process's
/// standard output and error directly; the GIL is released meanwhile.
#[pyfunction]
pub fn run_cli(py: Python<'_>, args: Vec<String>) -> u8 {
    py.detach(|| velcontact_cli::cli::run(args))
}
