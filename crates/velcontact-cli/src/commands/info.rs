//! `velcontact info`: what an MCAP log holds.

use std::path::PathBuf;

use anyhow::Result;

use crate::io::mcap_scan as log;

/// Arguments of `velcontact info`.
#[derive(clap::Args)]
pub struct Args {
    /// The log: an MCAP file, a rosbag2 folder or a `.db3` file.
    pub input: PathBuf,
    /// Joint-state topic whose joint names to list.
    #[arg(long, default_value = "/joint_states")]
    pub joint_topic: String,
}

/// Prints topics, types, counts, the time range and the joint names; returns
/// whether something was skipped (exit code 3).
pub fn run(args: &Args) -> Result<bool> {
    let mut first: Option<log::JointState> = None;
    let topics = log::Topics {
        joint: &args.joint_topic,
        ..Default::default()
    };
    let log = crate::io::log::scan_log(&args.input, &topics, |m, _| {
        if let (log::Msg::Joint(js), None) = (m, &first) {
            first = Some(js.clone());
        }
        Ok(())
    })?;
    println!("{}", args.input.display());
    let start = log.start_ns.unwrap_or(0);
    let end = log.topics.values().map(|s| s.last).max().unwrap_or(start);
    println!("duration: {:.3} s", (end - start) as f64 * 1e-9);
    println!(
        "{:<32} {:<36} {:>8} {:>10}  time range (s from start)",
        "topic", "type", "encoding", "messages"
    );
    for (topic, s) in &log.topics {
        println!(
            "{topic:<32} {:<36} {:>8} {:>10}  {:.3} .. {:.3}",
            s.schema,
            s.encoding,
            s.count,
            (s.first - start) as f64 * 1e-9,
            (s.last - start) as f64 * 1e-9
        );
    }
    if let Some(js) = &first {
        println!("joints on {}: {}", args.joint_topic, js.name.join(", "));
        println!(
            "velocities: {}",
            if js.velocity.is_empty() {
                "none (estimated by `localize`)"
            } else {
                "present"
            }
        );
        let finite = !js.effort.is_empty() && js.effort.iter().all(|e| e.is_finite());
        println!(
            "efforts: {}",
            if finite {
                "present (`localize --link auto` can detect contacts by them)"
            } else if js.effort.is_empty() {
                "none (detect by contact flags: --contact-topic or --window)"
            } else {
                "not finite for every joint (detect by contact flags: --contact-topic or --window)"
            }
        );
    }
    let flags = crate::pipeline::steps::flag_topics(&log);
    if flags.is_empty() {
        println!("contact flags: no std_msgs/msg/Bool topic");
    } else {
        for t in flags {
            println!("contact flags: {t} (std_msgs/msg/Bool; use with --contact-topic {t})");
        }
    }
    for s in &log.skipped {
        println!("skipped: {s}");
    }
    Ok(!log.skipped.is_empty())
}
