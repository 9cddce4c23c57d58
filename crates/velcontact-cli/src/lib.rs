//! The `velcontact` command's library: reading ROS 2 MCAP logs, localizing
//! the contacts in them and writing the results (CSV, and MCAP that
//! Foxglove and ROS tools open). The binary is a thin layer over
//! [`commands`]; benchmarks and tests call the same code.
//!
//! * [`cli`]: the command line, parsed and run (the binary's `main`, and
//!   the Python package's console script);
//! * [`commands`]: each subcommand's arguments and `run`;
//! * [`pipeline`]: settings resolved once, the decoded series, the run
//!   that localizes over it and hands every row to a [`pipeline::Sink`];
//! * [`io`]: the MCAP scan and its decoders, the outputs (CSV, MCAP), and
//!   output files that are never left half-written.

pub mod cli;
pub mod commands;
pub mod error;
pub mod io;
pub mod pipeline;
