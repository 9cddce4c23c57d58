//! Decoding one chunk's messages, off the scan's thread: chunks are
//! decompressed and decoded in parallel, then handed over in order.

use std::collections::HashMap;

use mcap::records::{self, Record};

use super::Topics;
use super::framing::{chunk_data, parse_used, records};
use crate::io::ros::{BaseSample, JointState, Kind, decode_base, decode_bool, decode_joint};

/// Which of the named topics `topic` is.
pub(super) fn kind_of(topic: &str, topics: &Topics<'_>) -> Kind {
    if topic == topics.joint {
        Kind::Joint
    } else if Some(topic) == topics.contact {
        Kind::Contact
    } else if Some(topic) == topics.odom {
        Kind::Odom
    } else if Some(topic) == topics.pose {
        Kind::Pose
    } else if Some(topic) == topics.twist {
        Kind::Twist
    } else {
        Kind::Other
    }
}

/// How a chunk's decoder reads a channel's messages.
#[derive(Clone)]
pub(super) struct ChanKind {
    pub(super) kind: Kind,
    pub(super) encoding: String,
}

impl ChanKind {
    /// For a channel on `topic` in `encoding`.
    pub(super) fn new(topic: &str, encoding: &str, topics: &Topics<'_>) -> Self {
        Self {
            kind: kind_of(topic, topics),
            encoding: encoding.to_string(),
        }
    }
}

/// A chunk's records in order, its messages decoded where their channel
/// was known to the decoder.
#[derive(Default)]
pub(super) struct ChunkOut {
    pub(super) items: Vec<Item>,
    /// The joint names of its joint states, one list per change.
    pub(super) names: Vec<Vec<String>>,
    /// The positions and velocities of its joint states.
    pub(super) vals: Vec<f64>,
}

pub(super) enum Item {
    Schema(records::SchemaHeader, Vec<u8>),
    Channel(records::Channel),
    Msg(records::MessageHeader, Body),
    /// The chunk cannot be read past here (corrupt data, a bad CRC).
    Broken(String),
}

pub(super) enum Body {
    Joint {
        stamp_ns: i64,
        /// Index in [`ChunkOut::names`].
        names: usize,
        position: std::ops::Range<usize>,
        velocity: std::ops::Range<usize>,
        effort: std::ops::Range<usize>,
    },
    Contact(bool),
    Base(BaseSample),
    Other,
    Undecodable(String),
    /// On a channel the decoder did not know: decoded in order instead.
    Raw(Vec<u8>),
}

/// Decodes one chunk into `out` (cleared first; its buffers and the
/// decompression buffer `buf` are reused between chunks): `known` are the
/// channels of the top level; those defined inside the chunk come first.
pub(super) fn decode_chunk(
    header: &records::ChunkHeader,
    data: &[u8],
    whole: bool,
    known: &HashMap<u16, ChanKind>,
    topics: &Topics<'_>,
    out: &mut ChunkOut,
    buf: &mut Vec<u8>,
) {
    out.items.clear();
    out.names.clear();
    out.vals.clear();
    let data = match chunk_data(header, data, whole, buf) {
        Ok(d) => d,
        Err(e) => {
            out.items.push(Item::Broken(format!("{e:#}")));
            return;
        }
    };
    let mut local: HashMap<u16, ChanKind> = HashMap::new();
    let mut js = JointState::default();
    // Whether `js.name` may differ from the last list pushed (after a
    // message that failed half-way through its names).
    let mut stale = true;
    for record in records(data) {
        let Some((op, body)) = record else {
            // (In a chunk cut short, the last record is expected to be.)
            if whole {
                out.items
                    .push(Item::Broken("a record runs past the chunk's end".into()));
            }
            break;
        };
        let record = match parse_used(op, body) {
            None => continue,
            Some(Ok(r)) => r,
            Some(Err(e)) => {
                out.items.push(Item::Broken(e.to_string()));
                break;
            }
        };
        match record {
            Record::Schema { header, data } => {
                out.items.push(Item::Schema(header, data.into_owned()));
            }
            Record::Channel(c) => {
                local.insert(c.id, ChanKind::new(&c.topic, &c.message_encoding, topics));
                out.items.push(Item::Channel(c));
            }
            Record::Message { header, data } => {
                let id = header.channel_id;
                let body = match local.get(&id).or_else(|| known.get(&id)) {
                    None => Body::Raw(data.into_owned()),
                    Some(ck) => match ck.kind {
                        Kind::Other => Body::Other,
                        Kind::Joint => match decode_joint(&ck.encoding, &data, &mut js) {
                            Ok(()) => {
                                if js.names_changed || stale || out.names.is_empty() {
                                    out.names.push(js.name.clone());
                                    stale = false;
                                }
                                let p0 = out.vals.len();
                                out.vals.extend_from_slice(&js.position);
                                let p1 = out.vals.len();
                                out.vals.extend_from_slice(&js.velocity);
                                let p2 = out.vals.len();
                                out.vals.extend_from_slice(&js.effort);
                                Body::Joint {
                                    stamp_ns: js.stamp_ns,
                                    names: out.names.len() - 1,
                                    position: p0..p1,
                                    velocity: p1..p2,
                                    effort: p2..out.vals.len(),
                                }
                            }
                            Err(e) => {
                                stale = true;
                                Body::Undecodable(e.to_string())
                            }
                        },
                        Kind::Contact => match decode_bool(&ck.encoding, &data) {
                            Ok(b) => Body::Contact(b),
                            Err(e) => Body::Undecodable(e.to_string()),
                        },
                        kind => match decode_base(kind, &ck.encoding, &data) {
                            Ok(b) => Body::Base(b),
                            Err(e) => Body::Undecodable(e.to_string()),
                        },
                    },
                };
                out.items.push(Item::Msg(header, body));
            }
            _ => {}
        }
    }
}
