//! The MCAP scan over any bytes (the corpus holds the bundled log and
//! small logs with zstd, lz4 and uncompressed chunks, and none): a value or
//! an error, never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use velcontact_cli::commands::log::{self, Topics};

fuzz_target!(|data: &[u8]| {
    let topics = Topics {
        joint: "/joint_states",
        contact: Some("/contact"),
        odom: Some("/odom"),
        pose: Some("/pose"),
        twist: Some("/twist"),
    };
    let _ = log::scan_bytes(data, "fuzz", &topics, |_, _| Ok(()));
});
