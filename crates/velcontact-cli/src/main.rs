//! The `velcontact` command.
//!
//! Exit codes: `0` done; `1` error (the message names the file, link or
//! argument); `2` bad arguments (from the argument parser).

mod commands;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Proprioceptive contact localization for robots.
#[derive(Parser)]
#[command(name = "velcontact", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the bundled example end to end: the paper's five-bar (Table I),
    /// motors swept through a trajectory, the loop closed from motor
    /// encoders alone, the foot's pose and twist checked against the closed
    /// form; then a contact on the distal link localized from joint states.
    Demo(commands::demo::Args),
    /// Summarize a URDF: joints in `q` order with limits, links with their
    /// collision geometry, and optionally a link's pose and twist at a state.
    Inspect(commands::inspect::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Demo(a) => commands::demo::run(&a),
        Command::Inspect(a) => commands::inspect::run(&a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("velcontact: error: {e:#}");
            ExitCode::from(1)
        }
    }
}
