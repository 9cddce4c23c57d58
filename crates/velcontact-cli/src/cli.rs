//! The command line: parsing the arguments and running a subcommand, for
//! the binary and for the Python package's `velcontact` console script,
//! which runs the same code in process.
//!
//! Exit codes: `0` done (also when a reader closes the pipe the output
//! goes to, as `| head` does); `1` error (the message names the file,
//! topic, link or argument); `2` bad arguments (from the argument parser,
//! or an argument that cannot be used as given: a missing `--link`, an
//! output that is a directory or the same file as an input); `3` done, but
//! some input was skipped (a corrupt or truncated file, an undecodable
//! message, non-finite values), as listed on standard error.

use std::ffi::OsString;

use clap::{Parser, Subcommand};

use crate::commands;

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
    /// Localize contacts in ROS 2 logs (MCAP files, rosbag2 folders, .db3
    /// files): `sensor_msgs/msg/JointState`, `std_msgs/msg/Bool` contact
    /// flags.
    Localize(Box<commands::localize::Args>),
    /// Topics, types, counts, time range and joint names of a log.
    Info(commands::info::Args),
    /// Many logs on a Ray cluster: run by the Python package, since Ray
    /// runs in Python (install it from the checkout with `pip install
    /// '.[ray]'`, then its `velcontact fleet` or `python -m
    /// velcontact.fleet`); this binary prints how and exits 2.
    #[command(disable_help_flag = true)]
    Fleet {
        /// The fleet runner's arguments.
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
}

/// What the native binary says of `fleet`: Ray runs in Python, so the
/// Python package's console script runs it. The package is not on the
/// package index: it installs from the checkout.
const FLEET_HELP: &str = "runs many logs on a Ray cluster, in Python: from the velcontact \
checkout, `pip install '.[ray]'` (or `./scripts/setup.sh`, which installs it into .venv), \
then `velcontact fleet --help` from that environment, or `python -m velcontact.fleet --help`";

/// Parses `args` (the program's name first, as `std::env::args_os` gives
/// them) and runs the subcommand; returns the exit code. Help, the version
/// and argument errors are printed by the parser and give 0 or 2, without
/// ending the process, so that a host (the Python package) keeps control.
pub fn run<I, T>(args: I) -> u8
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    let cli = match Cli::try_parse_from(args) {
        Ok(c) => c,
        Err(e) => {
            // Printing to a closed pipe is not an error of ours.
            let _ = e.print();
            return if e.use_stderr() { 2 } else { 0 };
        }
    };
    let result = match cli.command {
        Command::Demo(a) => commands::demo::run(&a).map(|()| false),
        Command::Inspect(a) => commands::inspect::run(&a),
        Command::Localize(a) => commands::localize::run(&a),
        Command::Info(a) => commands::info::run(&a),
        Command::Fleet { args } if args.iter().any(|a| a == "--help" || a == "-h") => {
            println!("{FLEET_HELP}");
            Ok(false)
        }
        Command::Fleet { .. } => Err(commands::UsageError(format!("fleet: {FLEET_HELP}")).into()),
    };
    match result {
        Ok(false) => 0,
        Ok(true) => 3,
        Err(e) if commands::is_broken_pipe(&e) => 0,
        Err(e) => {
            eprintln!("velcontact: error: {}", commands::report(&e));
            if commands::is_usage(&e) { 2 } else { 1 }
        }
    }
}
