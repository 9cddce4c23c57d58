#![allow(dead_code)] // each test crate uses some of these
//! Rewriting the bundled log for tests: its messages read in file order,
//! and written back in any order with any edits.

use std::path::{Path, PathBuf};

/// The bundled example's file `name`.
pub fn example(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../examples/arm")
        .join(name)
}

/// One message of a log: its topic, log time (ns) and payload.
#[derive(Clone)]
pub struct Message {
    pub topic: String,
    pub log_time: u64,
    pub data: Vec<u8>,
}

/// The channels (topic, schema name, schema encoding, schema data, message
/// encoding) and the messages of the MCAP at `path`, in file order.
#[allow(clippy::type_complexity)]
pub fn read(path: &Path) -> (Vec<(String, String, String, Vec<u8>, String)>, Vec<Message>) {
    let bytes = std::fs::read(path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let channels = summary
        .channels
        .values()
        .map(|ch| {
            let s = ch.schema.as_ref().unwrap();
            (
                ch.topic.clone(),
                s.name.clone(),
                s.encoding.clone(),
                s.data.to_vec(),
                ch.message_encoding.clone(),
            )
        })
        .collect();
    let messages = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            Message {
                topic: m.channel.topic.clone(),
                log_time: m.log_time,
                data: m.data.to_vec(),
            }
        })
        .collect();
    (channels, messages)
}

/// Writes `messages` in the given order on `channels` to `path`.
#[allow(clippy::type_complexity)]
pub fn write(
    path: &Path,
    channels: &[(String, String, String, Vec<u8>, String)],
    messages: &[Message],
) {
    let mut w = mcap::Writer::new(std::io::BufWriter::new(
        std::fs::File::create(path).unwrap(),
    ))
    .unwrap();
    let mut ids = std::collections::HashMap::new();
    for (topic, sname, senc, sdata, menc) in channels {
        let sid = w.add_schema(sname, senc, sdata).unwrap();
        let cid = w
            .add_channel(sid, topic, menc, &Default::default())
            .unwrap();
        ids.insert(topic.clone(), cid);
    }
    for (seq, m) in messages.iter().enumerate() {
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: ids[&m.topic],
                sequence: seq as u32,
                log_time: m.log_time,
                publish_time: m.log_time,
            },
            &m.data,
        )
        .unwrap();
    }
    w.finish().unwrap();
}

/// A `sensor_msgs/msg/JointState` CDR payload's header stamp seconds moved
/// by `ds`.
pub fn shift_joint_state_seconds(data: &mut [u8], ds: i32) {
    let sec = i32::from_le_bytes(data[4..8].try_into().unwrap()) + ds;
    data[4..8].copy_from_slice(&sec.to_le_bytes());
}

/// ROS 2 CDR (little endian) of a `sensor_msgs/msg/JointState` with an
/// empty frame id and no efforts; alignment counts from after the 4-byte
/// encapsulation header.
pub fn encode_joint_state(stamp_ns: i64, names: &[String], pos: &[f64], vel: &[f64]) -> Vec<u8> {
    let mut b = vec![0u8, 1, 0, 0];
    let align = |b: &mut Vec<u8>, n: usize| {
        while !(b.len() - 4).is_multiple_of(n) {
            b.push(0);
        }
    };
    let string = |b: &mut Vec<u8>, s: &str| {
        align(b, 4);
        b.extend_from_slice(&(s.len() as u32 + 1).to_le_bytes());
        b.extend_from_slice(s.as_bytes());
        b.push(0);
    };
    let floats = |b: &mut Vec<u8>, xs: &[f64]| {
        align(b, 4);
        b.extend_from_slice(&(xs.len() as u32).to_le_bytes());
        if !xs.is_empty() {
            align(b, 8);
        }
        for x in xs {
            b.extend_from_slice(&x.to_le_bytes());
        }
    };
    b.extend_from_slice(&(stamp_ns.div_euclid(1_000_000_000) as i32).to_le_bytes());
    b.extend_from_slice(&(stamp_ns.rem_euclid(1_000_000_000) as u32).to_le_bytes());
    string(&mut b, "");
    align(&mut b, 4);
    b.extend_from_slice(&(names.len() as u32).to_le_bytes());
    for n in names {
        string(&mut b, n);
    }
    floats(&mut b, pos);
    floats(&mut b, vel);
    floats(&mut b, &[]);
    b
}
