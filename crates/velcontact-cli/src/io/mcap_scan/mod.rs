//! Reading ROS 2 robot logs from MCAP files: one scan for intact and for
//! cut or corrupt files, chunks decompressed and decoded in parallel, the
//! messages decoded by [`super::ros`].
//!
//! The `mcap` crate's own reader would do the framing, decompression and
//! CRC checks of an intact file, but on one thread, slower than this scan
//! on more than one (figures in `docs/BENCHMARKS.md`), and its streaming
//! reader panics on some cut files; so the scan, which parses records with
//! the crate's own types, is the one path.

use std::borrow::Cow;
use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use anyhow::{Context, Result, bail};
use mcap::read::{ChannelAccumulator, Options, RawMessageStream};
use mcap::records;
use rayon::prelude::*;

pub use crate::io::ros::{
    BaseSample, Decoded, JointState, Role, decode_joint_state_cdr, decode_odometry_cdr,
    decode_payload, decode_point_stamped_cdr,
};

mod chunk;
mod file;
mod framing;
pub(crate) mod state;
#[cfg(test)]
mod tests;

pub use file::scan_file;

use chunk::{Body, ChanKind, ChunkOut, Item, decode_chunk};
use framing::{Top, top_level};
use state::{Payload, ScanState};

/// Per-topic counts of a log.
#[derive(Clone, Debug, Default)]
pub struct TopicStats {
    /// Schema name.
    pub schema: String,
    /// Message encoding.
    pub encoding: String,
    /// Messages.
    pub count: u64,
    /// First and last log time (ns).
    pub first: u64,
    /// Last log time (ns).
    pub last: u64,
}

/// Every `geometry_msgs/msg/PointStamped` on `topic` of the MCAP `bytes`.
pub fn read_points(bytes: &[u8], topic: &str) -> Result<Vec<(i64, String, [f64; 3])>> {
    let mut stream = RawMessageStream::new_with_options(bytes, Options::IgnoreEndMagic.into())?;
    let mut out = Vec::new();
    while let Some(m) = stream.next() {
        let m = m?;
        if stream
            .get_channel(m.header.channel_id)
            .is_some_and(|c| c.topic == topic)
        {
            out.push(decode_point_stamped_cdr(&m.data)?);
        }
    }
    Ok(out)
}

/// Topic names to decode.
#[derive(Clone, Copy, Debug, Default)]
pub struct Topics<'a> {
    /// `sensor_msgs/msg/JointState`.
    pub joint: &'a str,
    /// `std_msgs/msg/Bool` contact flags.
    pub contact: Option<&'a str>,
    /// `nav_msgs/msg/Odometry` of the floating base.
    pub odom: Option<&'a str>,
    /// `geometry_msgs/msg/PoseStamped` of the floating base.
    pub pose: Option<&'a str>,
    /// `geometry_msgs/msg/TwistStamped` of the floating base (body frame).
    pub twist: Option<&'a str>,
}

/// One decoded message.
pub enum Msg<'m> {
    /// A joint state (reused between calls).
    Joint(&'m JointState),
    /// A contact flag at a time (ns).
    Contact(i64, bool),
    /// A base state.
    Base(BaseSample),
}

/// What a scan found besides the decoded messages.
#[derive(Debug, Default)]
pub struct Scan {
    /// Every topic.
    pub topics: BTreeMap<String, TopicStats>,
    /// First log time (ns), the origin of `--window`.
    pub start_ns: Option<u64>,
    /// Messages or records skipped, with the reason.
    pub skipped: Vec<String>,
    /// Messages met, on every topic (decoded or not).
    pub messages: u64,
}

/// Reads the MCAP file at `path` from memory, calling `f` for every decoded
/// message of the named topics, in log order. A corrupt or truncated file
/// yields what could be read, the reason in [`Scan::skipped`]; an error from
/// `f` stops the scan and is returned.
pub fn scan(
    path: &Path,
    topics: &Topics<'_>,
    f: impl FnMut(Msg<'_>, u64) -> Result<()>,
) -> Result<Scan> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    scan_bytes(&bytes, &path.display().to_string(), topics, f)
}

/// [`scan`] over bytes already in memory; `name` names them in messages.
///
/// Chunks are decompressed and decoded in parallel (on rayon's pool), a
/// window of them at a time, and their messages handed to `f` in order.
/// A chunk whose data does not decompress to its stated size and CRC is
/// skipped whole, one whose records stop parsing is read up to there; each
/// leaves a note in [`Scan::skipped`], and the scan goes on with the next
/// chunk. A file cut short (or with a top-level record that does not
/// parse) is read up to the fault, the whole records of a cut chunk
/// included, and the note says where reading stopped.
pub fn scan_bytes(
    bytes: &[u8],
    name: &str,
    topics: &Topics<'_>,
    f: impl FnMut(Msg<'_>, u64) -> Result<()>,
) -> Result<Scan> {
    if bytes.is_empty() {
        bail!("{name}: empty file, not an MCAP log");
    }
    let Some(body) = bytes.strip_prefix(mcap::MAGIC) else {
        bail!("{name}: not an MCAP file (it does not start with the MCAP magic bytes)");
    };
    let (tops, fault) = top_level(body);
    scan_chunked(bytes, name, topics, &tops, fault, f)
}

/// The scan over the top-level records of bytes in memory: [`Scanner`]
/// over `tops`, cut into batches of a window of chunks each.
fn scan_chunked(
    bytes: &[u8],
    name: &str,
    topics: &Topics<'_>,
    tops: &[Top<'_>],
    fault: Option<String>,
    f: impl FnMut(Msg<'_>, u64) -> Result<()>,
) -> Result<Scan> {
    let summary = mcap::read::Summary::read(bytes).ok().flatten();
    let mut sc = Scanner::new(name, topics, summary.as_ref(), f);
    let mut rest = tops;
    while !rest.is_empty() {
        // Up to the record before the chunk after the window's last.
        let mut chunks = 0;
        let end = rest
            .iter()
            .position(|t| {
                chunks += usize::from(matches!(t, Top::Chunk(..)));
                chunks > sc.window
            })
            .unwrap_or(rest.len());
        if !sc.batch(&rest[..end])? {
            break;
        }
        rest = &rest[end..];
    }
    Ok(sc.finish(fault))
}

/// The scan's state over batches of top-level records in file order:
/// each batch's chunks (at most [`Scanner::window`]) decoded in parallel,
/// then its records taken in order. The memory it holds is one batch.
struct Scanner<'t, F> {
    name: &'t str,
    topics: &'t Topics<'t>,
    /// The channels a chunk's decoder knows: those of the summary section
    /// (writers put channel records inside the chunks, so the top level
    /// may have none), of the top level so far, and those met in the
    /// chunks of earlier batches. The scan itself links messages to
    /// channels in file order, as the streaming reader does; a message
    /// decoded under a channel not yet in force there is dropped as on an
    /// unknown channel.
    known: HashMap<u16, ChanKind>,
    acc: ChannelAccumulator<'static>,
    s: ScanState<'t, 't>,
    decoded: Vec<ChunkOut>,
    /// Chunks per batch: a few per thread, enough to balance, few enough
    /// that decoded messages do not pile up in memory.
    window: usize,
    /// Chunks handed over so far.
    chunk_number: usize,
    /// Why reading stopped: a schema or channel that does not link (where
    /// the streaming reader stops too).
    fail: Option<String>,
    f: F,
}

impl<'t, F: FnMut(Msg<'_>, u64) -> Result<()>> Scanner<'t, F> {
    fn new(
        name: &'t str,
        topics: &'t Topics<'t>,
        summary: Option<&mcap::read::Summary>,
        f: F,
    ) -> Self {
        let mut known = HashMap::new();
        if let Some(summary) = summary {
            for (id, c) in &summary.channels {
                known.insert(*id, ChanKind::new(&c.topic, &c.message_encoding, topics));
            }
        }
        let window = 4 * rayon::current_num_threads().max(1);
        Self {
            name,
            topics,
            known,
            acc: ChannelAccumulator::default(),
            s: ScanState::new(name, topics),
            decoded: (0..window).map(|_| ChunkOut::default()).collect(),
            window,
            chunk_number: 0,
            fail: None,
            f,
        }
    }

    /// Takes the records of one batch (at most `window` chunks); returns
    /// whether to go on (false once a schema or channel fails to link).
    fn batch(&mut self, tops: &[Top<'_>]) -> Result<bool> {
        let topics = self.topics;
        for t in tops {
            if let Top::Channel(c) = t {
                self.known
                    .insert(c.id, ChanKind::new(&c.topic, &c.message_encoding, topics));
            }
        }
        let chunks: Vec<(&records::ChunkHeader, &[u8], bool)> = tops
            .iter()
            .filter_map(|t| match t {
                Top::Chunk(h, d, whole) => Some((h, &d[..], *whole)),
                _ => None,
            })
            .collect();
        // A batch may hold one chunk more than the window: the part of a
        // chunk that a cut file ends in.
        if self.decoded.len() < chunks.len() {
            self.decoded.resize_with(chunks.len(), ChunkOut::default);
        }
        let known = &self.known;
        self.decoded[..chunks.len()]
            .par_iter_mut()
            .zip(&chunks)
            .for_each_init(Vec::new, |buf, (out, (h, d, whole))| {
                decode_chunk(h, d, *whole, known, topics, out, buf)
            });
        let mut in_batch = 0;
        for top in tops {
            match top {
                Top::Schema(h, d) => {
                    let r = self.acc.add_schema(h.clone(), Cow::Owned(d.to_vec()));
                    if !linked(&mut self.fail, r) {
                        return Ok(false);
                    }
                }
                Top::Channel(c) => {
                    let r = self.acc.add_channel(c.clone());
                    if !linked(&mut self.fail, r) {
                        return Ok(false);
                    }
                }
                Top::Message(h, d) => {
                    let acc = &self.acc;
                    self.s
                        .message(h, Payload::Raw(d), |id| acc.get(id), &mut self.f)?
                }
                Top::Chunk(..) => {
                    let number = self.chunk_number;
                    self.chunk_number += 1;
                    let chunk = &self.decoded[in_batch];
                    in_batch += 1;
                    for item in &chunk.items {
                        match item {
                            Item::Schema(h, d) => {
                                let r = self.acc.add_schema(h.clone(), Cow::Owned(d.clone()));
                                if !linked(&mut self.fail, r) {
                                    return Ok(false);
                                }
                            }
                            Item::Channel(c) => {
                                let r = self.acc.add_channel(c.clone());
                                if !linked(&mut self.fail, r) {
                                    return Ok(false);
                                }
                                self.known.insert(
                                    c.id,
                                    ChanKind::new(&c.topic, &c.message_encoding, topics),
                                );
                            }
                            Item::Msg(h, Body::Raw(d)) => {
                                let acc = &self.acc;
                                self.s.message(
                                    h,
                                    Payload::Raw(d),
                                    |id| acc.get(id),
                                    &mut self.f,
                                )?;
                            }
                            Item::Msg(h, body) => {
                                let acc = &self.acc;
                                self.s.message(
                                    h,
                                    Payload::Decoded(body, chunk, number),
                                    |id| acc.get(id),
                                    &mut self.f,
                                )?
                            }
                            Item::Broken(e) => {
                                self.s.out.skipped.push(format!(
                                    "{}: chunk {} skipped from after message {} on: {e}",
                                    self.name,
                                    number + 1,
                                    self.s.index
                                ));
                            }
                        }
                    }
                }
            }
        }
        Ok(true)
    }

    /// The scan's result; `fault` is why the file's records stopped, if
    /// they did before their end.
    fn finish(mut self, fault: Option<String>) -> Scan {
        if let Some(why) = self.fail.take().or(fault) {
            self.s.out.skipped.push(format!(
                "{}: reading stopped after message {}: {why}",
                self.name, self.s.index
            ));
        }
        self.s.finish()
    }
}

/// Whether a schema or channel record linked; one that did not stops the
/// scan there (its reason in `fail`), as it stops the streaming reader.
fn linked<T>(fail: &mut Option<String>, r: mcap::McapResult<T>) -> bool {
    match r {
        Ok(_) => true,
        Err(e) => {
            *fail = Some(e.to_string());
            false
        }
    }
}

/// The scan through the `mcap` crate's streaming reader: the reference the
/// tests hold [`scan_chunked`] to. (It is not used on user files: it
/// panics on some truncated ones.)
#[cfg(test)]
fn scan_stream(
    bytes: &[u8],
    name: &str,
    topics: &Topics<'_>,
    mut f: impl FnMut(Msg<'_>, u64) -> Result<()>,
) -> Result<Scan> {
    let mut stream = RawMessageStream::new_with_options(bytes, Options::IgnoreEndMagic.into())
        .with_context(|| format!("{name}: not an MCAP file"))?;
    let mut s = ScanState::new(name, topics);
    loop {
        let msg = match stream.next() {
            None => break,
            Some(Ok(m)) => m,
            Some(Err(e)) => {
                s.out.skipped.push(format!(
                    "{name}: reading stopped after message {}: {e}",
                    s.index
                ));
                break;
            }
        };
        s.message(
            &msg.header,
            Payload::Raw(&msg.data),
            |id| stream.get_channel(id),
            &mut f,
        )?;
    }
    Ok(s.finish())
}
