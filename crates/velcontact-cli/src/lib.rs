//! The `velcontact` command's library: reading ROS 2 MCAP logs, localizing
//! the contacts in them and writing the results (CSV, and MCAP that
//! Foxglove and ROS tools open). The binary is a thin layer over
//! [`commands`]; benchmarks and tests call the same code.

pub mod commands;
