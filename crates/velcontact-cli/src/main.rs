//! The `velcontact` command.
//!
//! Exit codes: `0` done (also when a reader closes the pipe the output
//! goes to, as `| head` does); `1` error (the message names the file,
//! topic, link or argument); `2` bad arguments (from the argument parser,
//! or an argument that cannot be used as given: a missing `--link`, an
//! output that is a directory or the same file as an input); `3` done, but
//! some input was skipped (a corrupt or truncated file, an undecodable
//! message, non-finite values), as listed on standard error.

use velcontact_cli::commands;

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
    /// form; then a contact on the distal link localized from joint states;
    /// then the bundled MCAP example log localized, beside its ground truth.
    Demo(commands::demo::Args),
    /// Summarize a URDF: joints in `q` order with limits, links with their
    /// collision geometry, and optionally a link's pose and twist at a state.
    Inspect(commands::inspect::Args),
    /// Localize contacts in MCAP logs recorded by ROS 2
    /// (`sensor_msgs/msg/JointState`, `std_msgs/msg/Bool` contact flags).
    Localize(Box<commands::localize::Args>),
    /// Topics, types, counts, time range and joint names of an MCAP log.
    Info(commands::info::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Demo(a) => commands::demo::run(&a).map(|()| false),
        Command::Inspect(a) => commands::inspect::run(&a).map(|()| false),
        Command::Localize(a) => commands::localize::run(&a),
        Command::Info(a) => commands::info::run(&a),
    };
    match result {
        Ok(false) => ExitCode::SUCCESS,
        Ok(true) => ExitCode::from(3),
        Err(e) if commands::is_broken_pipe(&e) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("velcontact: error: {}", commands::report(&e));
            ExitCode::from(if commands::is_usage(&e) { 2 } else { 1 })
        }
    }
}
