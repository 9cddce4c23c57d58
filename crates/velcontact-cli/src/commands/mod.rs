//! Subcommands: each file holds its clap `Args` and its `run`; the work is
//! in [`crate::pipeline`] (settings, series, the run) and [`crate::io`]
//! (reading logs, writing outputs).
pub mod demo;
pub mod info;
pub mod inspect;
pub mod localize;

pub use crate::error::{UsageError, is_broken_pipe, is_usage, report};

/// The log readers, under their earlier path: see [`crate::io::mcap_scan`].
pub mod log {
    pub use crate::io::mcap_scan::*;
}

/// The MCAP output, under its earlier path: see [`crate::io::mcap_out`].
pub mod output {
    pub use crate::io::mcap_out::*;
}

/// Output files, under their earlier path: see [`crate::io::outfile`].
pub mod outfile {
    pub use crate::io::outfile::*;
}

/// CSV number formatting, under its earlier path: see [`crate::io::fixed`].
pub mod fixed {
    pub use crate::io::fixed::*;
}
