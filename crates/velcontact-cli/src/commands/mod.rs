//! Subcommands.
pub mod demo;
pub mod info;
pub mod inspect;
pub mod localize;
pub mod log;
