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
