//! The `velcontact` command: [`velcontact_cli::cli::run`] on the process's
//! arguments (its docs list the exit codes).

use std::process::ExitCode;

fn main() -> ExitCode {
    ExitCode::from(velcontact_cli::cli::run(std::env::args_os()))
}
