//! Subcommands, and the log reading and writing they share.
pub mod demo;
pub mod info;
pub mod inspect;
pub mod localize;
pub mod log;
pub mod output;
