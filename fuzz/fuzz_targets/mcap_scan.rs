//! The MCAP scan over any bytes (the corpus holds the bundled log and
//! small logs with zstd, lz4 and uncompressed chunks, and none): a value or
//! an error, never a panic; and the scan of the same bytes as a file, read
//! as it goes, gives the same messages, notes and errors as the scan in
//! memory.
#![no_main]

use libfuzzer_sys::fuzz_target;
use velcontact_cli::commands::log::{self, Msg, Topics};

/// Every message handed over (index and kind), the notes, or the error.
fn outcome<E: std::fmt::Display>(
    scan: impl FnOnce(&mut dyn FnMut(Msg<'_>, u64)) -> Result<log::Scan, E>,
) -> String {
    let mut seen = Vec::new();
    let r = scan(&mut |m, i| {
        seen.push(match m {
            Msg::Joint(j) => format!("{i} j {} {:?} {:?}", j.stamp_ns, j.name, j.position),
            Msg::Contact(t, b) => format!("{i} c {t} {b}"),
            Msg::Base(b) => format!("{i} b {}", b.t_ns),
        })
    });
    match r {
        Ok(s) => format!("{seen:?} {:?} {:?}", s.skipped, s.start_ns),
        Err(e) => format!("error {e:#}"),
    }
}

fuzz_target!(|data: &[u8]| {
    let topics = Topics {
        joint: "/joint_states",
        contact: Some("/contact"),
        odom: Some("/odom"),
        pose: Some("/pose"),
        twist: Some("/twist"),
    };
    let mem = outcome(|f| log::scan_bytes(data, "fuzz", &topics, |m, i| Ok(f(m, i))));
    let path = std::env::temp_dir().join(format!("velcontact-fuzz-{}.mcap", std::process::id()));
    std::fs::write(&path, data).expect("a temporary file");
    let file = outcome(|f| log::scan_file(&path, "fuzz", &topics, |m, i| Ok(f(m, i))));
    assert_eq!(mem, file);
});
