//! The scan's state between messages: channels met with their counts,
//! and each message counted, decoded if on a named topic, and handed on.

use std::collections::HashMap;
use std::sync::Arc;

use anyhow::Result;
use mcap::Channel;
use mcap::records;

use super::chunk::{Body, ChunkOut, kind_of};
use super::{Msg, Scan, TopicStats, Topics};
use crate::io::ros::{BaseSample, JointState, Kind, decode_base, decode_bool, decode_joint};

/// A message's payload: its bytes, or what a chunk's decoder made of them.
pub(super) enum Payload<'p> {
    Raw(&'p [u8]),
    Decoded(&'p Body, &'p ChunkOut, usize),
}

/// A channel as the scan has met it, with its counts.
pub(super) struct ChanState {
    pub(super) kind: Kind,
    pub(super) topic: String,
    pub(super) schema: String,
    pub(super) encoding: String,
    pub(super) count: u64,
    pub(super) first: u64,
    pub(super) last: u64,
}

/// The state of a scan between messages.
pub(crate) struct ScanState<'n, 't> {
    pub(super) name: &'n str,
    pub(super) topics: &'t Topics<'t>,
    pub(crate) out: Scan,
    /// The channels with messages, in the order of their first message.
    pub(super) chans: Vec<ChanState>,
    pub(super) by_id: HashMap<u16, usize>,
    /// The channel of the last message: most messages are on the channel
    /// of the one before.
    pub(super) last: Option<(u16, usize)>,
    pub(crate) index: u64,
    pub(super) js: JointState,
    /// The chunk number and names list last copied into `js.name`.
    pub(super) names_from: Option<(usize, usize)>,
}

impl<'n, 't> ScanState<'n, 't> {
    pub(crate) fn new(name: &'n str, topics: &'t Topics<'t>) -> Self {
        Self {
            name,
            topics,
            out: Scan::default(),
            chans: Vec::new(),
            by_id: HashMap::new(),
            last: None,
            index: 0,
            js: JointState::default(),
            names_from: None,
        }
    }

    /// The scan's results: the channels' counts gathered per topic (the
    /// schema and encoding of its first channel).
    pub(crate) fn finish(mut self) -> Scan {
        for c in self.chans {
            let st = self
                .out
                .topics
                .entry(c.topic)
                .or_insert_with(|| TopicStats {
                    schema: c.schema,
                    encoding: c.encoding,
                    first: c.first,
                    last: c.last,
                    ..Default::default()
                });
            st.count += c.count;
            st.first = st.first.min(c.first);
            st.last = st.last.max(c.last);
        }
        self.out.messages = self.index;
        self.out
    }

    /// [`ScanState::message`] for a message's bytes as stored (a log
    /// format other than MCAP hands its messages over this way).
    pub(crate) fn raw_message<'a>(
        &mut self,
        header: &records::MessageHeader,
        data: &[u8],
        channel: impl FnOnce(u16) -> Option<Arc<Channel<'a>>>,
        f: &mut impl FnMut(Msg<'_>, u64) -> Result<()>,
    ) -> Result<()> {
        self.message(header, Payload::Raw(data), channel, f)
    }

    /// Counts the message, and hands it to `f` if it is on a named topic
    /// and decodes.
    pub(super) fn message<'a>(
        &mut self,
        header: &records::MessageHeader,
        payload: Payload<'_>,
        channel: impl FnOnce(u16) -> Option<Arc<Channel<'a>>>,
        f: &mut impl FnMut(Msg<'_>, u64) -> Result<()>,
    ) -> Result<()> {
        let name = self.name;
        self.index += 1;
        let index = self.index;
        let id = header.channel_id;
        let t = header.log_time;
        let out = &mut self.out;
        out.start_ns = Some(out.start_ns.map_or(t, |s| s.min(t)));
        let ci = match self.last {
            Some((last, ci)) if last == id => ci,
            _ => {
                let ci = match self.by_id.get(&id) {
                    Some(&ci) => ci,
                    None => {
                        let Some(ch) = channel(id) else {
                            out.skipped
                                .push(format!("{name}: message {index} on unknown channel {id}"));
                            return Ok(());
                        };
                        self.chans.push(ChanState {
                            kind: kind_of(&ch.topic, self.topics),
                            topic: ch.topic.clone(),
                            schema: ch
                                .schema
                                .as_ref()
                                .map(|s| s.name.clone())
                                .unwrap_or_default(),
                            encoding: ch.message_encoding.clone(),
                            count: 0,
                            first: t,
                            last: t,
                        });
                        self.by_id.insert(id, self.chans.len() - 1);
                        self.chans.len() - 1
                    }
                };
                self.last = Some((id, ci));
                ci
            }
        };
        let st = &mut self.chans[ci];
        st.count += 1;
        st.first = st.first.min(t);
        st.last = st.last.max(t);
        let (kind, topic, encoding) = (&st.kind, &st.topic, &st.encoding);
        if *kind == Kind::Other {
            return Ok(());
        }
        let js = &mut self.js;
        let decoded: Result<Msg<'_>> = match payload {
            Payload::Raw(data) => match kind {
                Kind::Joint => {
                    self.names_from = None;
                    decode_joint(encoding, data, js).map(|()| {
                        if js.stamp_ns == 0 {
                            js.stamp_ns = t as i64;
                        }
                        Msg::Joint(&*js)
                    })
                }
                Kind::Contact => decode_bool(encoding, data).map(|b| Msg::Contact(t as i64, b)),
                _ => decode_base(*kind, encoding, data).map(|b| Msg::Base(stamped(b, t))),
            },
            Payload::Decoded(body, chunk, number) => match (kind, body) {
                (
                    Kind::Joint,
                    Body::Joint {
                        stamp_ns,
                        names,
                        position,
                        velocity,
                        effort,
                    },
                ) => {
                    js.stamp_ns = if *stamp_ns == 0 { t as i64 } else { *stamp_ns };
                    js.names_changed = false;
                    if self.names_from != Some((number, *names)) {
                        let new = &chunk.names[*names];
                        if js.name != *new {
                            js.name.clone_from(new);
                            js.names_changed = true;
                        }
                        self.names_from = Some((number, *names));
                    }
                    js.position.clear();
                    js.position.extend_from_slice(&chunk.vals[position.clone()]);
                    js.velocity.clear();
                    js.velocity.extend_from_slice(&chunk.vals[velocity.clone()]);
                    js.effort.clear();
                    js.effort.extend_from_slice(&chunk.vals[effort.clone()]);
                    Ok(Msg::Joint(&*js))
                }
                (Kind::Contact, Body::Contact(b)) => Ok(Msg::Contact(t as i64, *b)),
                (Kind::Odom | Kind::Pose | Kind::Twist, Body::Base(b)) => {
                    Ok(Msg::Base(stamped(*b, t)))
                }
                (_, Body::Undecodable(e)) => Err(anyhow::anyhow!("{e}")),
                _ => Err(anyhow::anyhow!(
                    "decoded as another channel than the one in force"
                )),
            },
        };
        match decoded {
            Ok(m) => f(m, index)?,
            Err(e) => out.skipped.push(format!(
                "{name}: topic {topic}, message {index}: undecodable ({}): {e}",
                st.schema
            )),
        }
        Ok(())
    }
}

/// `b` with the log time `t` (ns) for a zero header stamp.
pub(super) fn stamped(mut b: BaseSample, t: u64) -> BaseSample {
    if b.t_ns == 0 {
        b.t_ns = t as i64;
    }
    b
}
