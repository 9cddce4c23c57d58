//! Reading ROS 2 robot logs from MCAP files: one scan for intact and for
//! cut or corrupt files, chunks decompressed and decoded in parallel, the
//! messages decoded by [`super::ros`].
//!
//! The `mcap` crate's own reader would do the framing, decompression and
//! CRC checks of an intact file, but on one thread, at about half the
//! scan's rate on two cores (`docs/BENCHMARKS.md`), and its streaming
//! reader panics on some cut files; so the scan, which parses records with
//! the crate's own types, is the one path.

use std::borrow::Cow;
use std::collections::{BTreeMap, HashMap};
use std::path::Path;
use std::sync::Arc;

use anyhow::{Context, Result, bail};
use mcap::Channel;
use mcap::read::{ChannelAccumulator, Options, RawMessageStream};
use mcap::records::{self, Record};
use rayon::prelude::*;

pub use super::ros::{
    BaseSample, Decoded, JointState, Role, decode_joint_state_cdr, decode_odometry_cdr,
    decode_payload, decode_point_stamped_cdr,
};
use super::ros::{Kind, decode_base, decode_bool, decode_joint};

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

/// A top-level record of the data section that the scan uses.
enum Top<'a> {
    Schema(records::SchemaHeader, Cow<'a, [u8]>),
    Channel(records::Channel),
    Message(records::MessageHeader, Cow<'a, [u8]>),
    /// A chunk, and whether it is whole (the last one of a truncated file
    /// is not: its data are a prefix).
    Chunk(records::ChunkHeader, Cow<'a, [u8]>, bool),
}

/// One record framed at the start of a buffer: op code, little-endian
/// length, body.
enum Framed<'b> {
    /// Its op code and body.
    Whole(u8, &'b [u8]),
    /// Cut short by the end of the buffer: its op code, the length it
    /// claims and the part of its body that is there; `None` when even its
    /// op code and length are cut.
    Cut(Option<(u8, u64, &'b [u8])>),
}

/// Frames the record at the start of `rest` (not empty).
fn frame(rest: &[u8]) -> Framed<'_> {
    let Some(len) = rest
        .get(1..9)
        .and_then(|b| <[u8; 8]>::try_from(b).ok())
        .map(u64::from_le_bytes)
    else {
        return Framed::Cut(None);
    };
    let body = usize::try_from(len)
        .ok()
        .and_then(|n| rest.get(9..9usize.checked_add(n)?));
    match body {
        Some(body) => Framed::Whole(rest[0], body),
        None => Framed::Cut(Some((rest[0], len, &rest[9..]))),
    }
}

/// The records of `buf` as op code and body, borrowed from it, unparsed
/// (the scan parses only the kinds it uses: a message index, say, would be
/// parsed into a list only to be dropped); `None` for a record cut short,
/// which ends them.
fn records(buf: &[u8]) -> impl Iterator<Item = Option<(u8, &[u8])>> + '_ {
    let mut pos = 0usize;
    std::iter::from_fn(move || {
        if pos >= buf.len() {
            return None;
        }
        match frame(&buf[pos..]) {
            Framed::Whole(op, body) => {
                pos += 9 + body.len();
                Some(Some((op, body)))
            }
            Framed::Cut(_) => {
                pos = buf.len();
                Some(None)
            }
        }
    })
}

/// Parses a record of one of the kinds the scan uses (`None` for others).
fn parse_used(op: u8, body: &[u8]) -> Option<mcap::McapResult<Record<'_>>> {
    use mcap::records::op;
    matches!(
        op,
        op::SCHEMA | op::CHANNEL | op::MESSAGE | op::CHUNK | op::DATA_END
    )
    .then(|| mcap::read::parse_record(op, body))
}

/// The data section's records in file order, borrowed from `body` (the
/// file after its magic bytes), up to the data end record (the summary
/// after it repeats schemas and channels); with why reading stopped before
/// it, if it did. A file cut inside a chunk keeps that chunk's prefix, whose
/// whole records are read.
fn top_level(body: &[u8]) -> (Vec<Top<'_>>, Option<String>) {
    let mut out = Vec::new();
    let mut pos = 0usize;
    while pos < body.len() {
        // Byte offsets in messages count the file's magic bytes.
        let at = pos + mcap::MAGIC.len();
        let (op, rec) = match frame(&body[pos..]) {
            Framed::Whole(op, rec) => (op, rec),
            Framed::Cut(None) => {
                let why = format!("the file ends inside a record's header, at byte {at}");
                return (out, Some(why));
            }
            Framed::Cut(Some((op, len, part))) => {
                // A chunk's header and the start of its data are kept.
                if op == mcap::records::op::CHUNK {
                    if let Some((header, data)) = partial_chunk(part) {
                        out.push(Top::Chunk(header, Cow::Borrowed(data), false));
                    }
                }
                let why = format!(
                    "the file ends inside a record of {len} bytes at byte {at} (truncated)"
                );
                return (out, Some(why));
            }
        };
        pos += 9 + rec.len();
        let Some(record) = parse_used(op, rec) else {
            continue;
        };
        match record {
            Ok(Record::Schema { header, data }) => out.push(Top::Schema(header, data)),
            Ok(Record::Channel(c)) => out.push(Top::Channel(c)),
            Ok(Record::Message { header, data }) => out.push(Top::Message(header, data)),
            Ok(Record::Chunk { header, data }) => out.push(Top::Chunk(header, data, true)),
            Ok(Record::DataEnd(_)) => break,
            Ok(_) => {}
            Err(e) => {
                return (
                    out,
                    Some(format!("the record at byte {at} does not parse: {e}")),
                );
            }
        }
    }
    (out, None)
}

/// The header of a chunk record cut short (parsed as `mcap` parses it), and
/// the part of its compressed data that is there (`None` when not even the
/// header is).
fn partial_chunk(body: &[u8]) -> Option<(records::ChunkHeader, &[u8])> {
    use binrw::BinReaderExt;
    let mut c = std::io::Cursor::new(body);
    let header: records::ChunkHeader = c.read_le().ok()?;
    let data = &body[usize::try_from(c.position()).ok()?..];
    let n = usize::try_from(header.compressed_size).unwrap_or(usize::MAX);
    Some((header, &data[..data.len().min(n)]))
}

/// A chunk's records, decompressed (into `buf`, reused between chunks) and
/// checked against its size and CRC. The output is never allowed past the
/// size the header gives, so a corrupt header cannot make it allocate more
/// than the data inflates to.
///
/// For a chunk cut short (`whole` false), the data decompressed before the
/// cut are returned, unchecked.
fn chunk_data<'b>(
    header: &records::ChunkHeader,
    data: &'b [u8],
    whole: bool,
    buf: &'b mut Vec<u8>,
) -> Result<&'b [u8]> {
    use std::io::Read;
    let size = header.uncompressed_size;
    buf.clear();
    let mut inflate = |r: &mut dyn Read| -> Result<()> {
        buf.reserve(size.min(64 * data.len() as u64 + 4096) as usize);
        // On an error, what was read before it stays in `buf`.
        let read = r.take(size.saturating_add(1)).read_to_end(buf);
        if whole {
            read?;
        }
        Ok(())
    };
    let out: &[u8] = match header.compression.as_str() {
        "" => data,
        "zstd" => {
            match zstd::stream::read::Decoder::with_buffer(data) {
                Ok(mut d) => inflate(&mut d)?,
                Err(e) if whole => return Err(e.into()),
                Err(_) => {}
            }
            buf
        }
        "lz4" => {
            match lz4::Decoder::new(data) {
                Ok(mut d) => inflate(&mut d)?,
                Err(e) if whole => return Err(e.into()),
                Err(_) => {}
            }
            buf
        }
        c => bail!("compression '{c}' (expected zstd, lz4 or none)"),
    };
    if !whole {
        return Ok(out);
    }
    if out.len() as u64 != size {
        bail!(
            "the chunk holds {} bytes uncompressed, its header says {size}",
            out.len()
        );
    }
    if header.uncompressed_crc != 0 {
        let crc = crc32fast::hash(out);
        if crc != header.uncompressed_crc {
            bail!(
                "chunk CRC {crc:#010x}, its header says {:#010x}",
                header.uncompressed_crc
            );
        }
    }
    Ok(out)
}

/// Which of the named topics `topic` is.
fn kind_of(topic: &str, topics: &Topics<'_>) -> Kind {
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
struct ChanKind {
    kind: Kind,
    encoding: String,
}

impl ChanKind {
    /// For a channel on `topic` in `encoding`.
    fn new(topic: &str, encoding: &str, topics: &Topics<'_>) -> Self {
        Self {
            kind: kind_of(topic, topics),
            encoding: encoding.to_string(),
        }
    }
}

/// A chunk's records in order, its messages decoded where their channel
/// was known to the decoder.
#[derive(Default)]
struct ChunkOut {
    items: Vec<Item>,
    /// The joint names of its joint states, one list per change.
    names: Vec<Vec<String>>,
    /// The positions and velocities of its joint states.
    vals: Vec<f64>,
}

enum Item {
    Schema(records::SchemaHeader, Vec<u8>),
    Channel(records::Channel),
    Msg(records::MessageHeader, Body),
    /// The chunk cannot be read past here (corrupt data, a bad CRC).
    Broken(String),
}

enum Body {
    Joint {
        stamp_ns: i64,
        /// Index in [`ChunkOut::names`].
        names: usize,
        position: std::ops::Range<usize>,
        velocity: std::ops::Range<usize>,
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
fn decode_chunk(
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
                                Body::Joint {
                                    stamp_ns: js.stamp_ns,
                                    names: out.names.len() - 1,
                                    position: p0..p1,
                                    velocity: p1..out.vals.len(),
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

/// A message's payload: its bytes, or what a chunk's decoder made of them.
enum Payload<'p> {
    Raw(&'p [u8]),
    Decoded(&'p Body, &'p ChunkOut, usize),
}

/// A channel as the scan has met it, with its counts.
struct ChanState {
    kind: Kind,
    topic: String,
    schema: String,
    encoding: String,
    count: u64,
    first: u64,
    last: u64,
}

/// The state of a scan between messages.
struct ScanState<'n, 't> {
    name: &'n str,
    topics: &'t Topics<'t>,
    out: Scan,
    /// The channels with messages, in the order of their first message.
    chans: Vec<ChanState>,
    by_id: HashMap<u16, usize>,
    /// The channel of the last message: most messages are on the channel
    /// of the one before.
    last: Option<(u16, usize)>,
    index: u64,
    js: JointState,
    /// The chunk number and names list last copied into `js.name`.
    names_from: Option<(usize, usize)>,
}

impl<'n, 't> ScanState<'n, 't> {
    fn new(name: &'n str, topics: &'t Topics<'t>) -> Self {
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
    fn finish(mut self) -> Scan {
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
        self.out
    }

    /// Counts the message, and hands it to `f` if it is on a named topic
    /// and decodes.
    fn message<'a>(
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
fn stamped(mut b: BaseSample, t: u64) -> BaseSample {
    if b.t_ns == 0 {
        b.t_ns = t as i64;
    }
    b
}

/// The scan over the top-level records: chunks decoded in parallel, a
/// window at a time, then their records taken in order.
fn scan_chunked(
    bytes: &[u8],
    name: &str,
    topics: &Topics<'_>,
    tops: &[Top<'_>],
    fault: Option<String>,
    mut f: impl FnMut(Msg<'_>, u64) -> Result<()>,
) -> Result<Scan> {
    // The channels a chunk's decoder knows: those of the summary section
    // (writers put channel records inside the chunks, so the top level may
    // have none), of the top level, and those met in the chunks of earlier
    // windows. The scan itself links messages to channels in file order,
    // as the streaming reader does; a message decoded under a channel not
    // yet in force there is dropped as on an unknown channel.
    let chan_kind = |c: &records::Channel| ChanKind::new(&c.topic, &c.message_encoding, topics);
    let mut known: HashMap<u16, ChanKind> = HashMap::new();
    if let Ok(Some(summary)) = mcap::read::Summary::read(bytes) {
        for (id, c) in &summary.channels {
            known.insert(*id, ChanKind::new(&c.topic, &c.message_encoding, topics));
        }
    }
    for t in tops {
        if let Top::Channel(c) = t {
            known.insert(c.id, chan_kind(c));
        }
    }
    let chunks: Vec<(&records::ChunkHeader, &[u8], bool)> = tops
        .iter()
        .filter_map(|t| match t {
            Top::Chunk(h, d, whole) => Some((h, &d[..], *whole)),
            _ => None,
        })
        .collect();
    // A few chunks per thread per window: enough to balance, few enough
    // that decoded messages do not pile up in memory.
    let window = 4 * rayon::current_num_threads().max(1);
    let mut acc = ChannelAccumulator::default();
    let mut s = ScanState::new(name, topics);
    let mut decoded: Vec<ChunkOut> = (0..window).map(|_| ChunkOut::default()).collect();
    let (mut next_chunk, mut first_decoded, mut in_window) = (0, 0, 0);
    // Why reading stopped: a schema or channel that does not link (where
    // the streaming reader stops too), else the fault in the file if any.
    let mut fail: Option<String> = None;
    'tops: for top in tops {
        match top {
            Top::Schema(h, d) => {
                if let Err(e) = acc.add_schema(h.clone(), Cow::Borrowed(&d[..])) {
                    fail = Some(e.to_string());
                    break;
                }
            }
            Top::Channel(c) => {
                if let Err(e) = acc.add_channel(c.clone()) {
                    fail = Some(e.to_string());
                    break;
                }
            }
            Top::Message(h, d) => s.message(h, Payload::Raw(d), |id| acc.get(id), &mut f)?,
            Top::Chunk(..) => {
                if next_chunk >= first_decoded + in_window {
                    first_decoded = next_chunk;
                    let end = (next_chunk + window).min(chunks.len());
                    in_window = end - next_chunk;
                    decoded[..in_window]
                        .par_iter_mut()
                        .zip(&chunks[next_chunk..end])
                        .for_each_init(Vec::new, |buf, (out, (h, d, whole))| {
                            decode_chunk(h, d, *whole, &known, topics, out, buf)
                        });
                }
                let number = next_chunk;
                let chunk = &decoded[number - first_decoded];
                next_chunk += 1;
                for item in &chunk.items {
                    match item {
                        Item::Schema(h, d) => {
                            if let Err(e) = acc.add_schema(h.clone(), Cow::Owned(d.clone())) {
                                fail = Some(e.to_string());
                                break 'tops;
                            }
                        }
                        Item::Channel(c) => {
                            if let Err(e) = acc.add_channel(c.clone()) {
                                fail = Some(e.to_string());
                                break 'tops;
                            }
                            known.insert(c.id, chan_kind(c));
                        }
                        Item::Msg(h, Body::Raw(d)) => {
                            s.message(h, Payload::Raw(d), |id| acc.get(id), &mut f)?;
                        }
                        Item::Msg(h, body) => s.message(
                            h,
                            Payload::Decoded(body, chunk, number),
                            |id| acc.get(id),
                            &mut f,
                        )?,
                        Item::Broken(e) => {
                            s.out.skipped.push(format!(
                                "{name}: chunk {} skipped from after message {} on: {e}",
                                number + 1,
                                s.index
                            ));
                        }
                    }
                }
            }
        }
    }
    if let Some(why) = fail.or(fault) {
        s.out.skipped.push(format!(
            "{name}: reading stopped after message {}: {why}",
            s.index
        ));
    }
    Ok(s.finish())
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

#[cfg(test)]
mod tests {
    use super::*;

    fn cdr_joint_state(names: &[&str], pos: &[f64], vel: &[f64]) -> Vec<u8> {
        let mut b = vec![0u8, 1, 0, 0];
        let mut body: Vec<u8> = Vec::new();
        let align = |body: &mut Vec<u8>, a: usize| {
            while body.len() % a != 0 {
                body.push(0);
            }
        };
        let u32le = |body: &mut Vec<u8>, v: u32| {
            align(body, 4);
            body.extend_from_slice(&v.to_le_bytes());
        };
        u32le(&mut body, 12);
        u32le(&mut body, 500_000_000);
        u32le(&mut body, 5);
        body.extend_from_slice(b"base\0");
        u32le(&mut body, names.len() as u32);
        for n in names {
            u32le(&mut body, n.len() as u32 + 1);
            body.extend_from_slice(n.as_bytes());
            body.push(0);
        }
        for seq in [pos, vel, &[]] {
            u32le(&mut body, seq.len() as u32);
            for v in seq {
                align(&mut body, 8);
                body.extend_from_slice(&v.to_le_bytes());
            }
        }
        b.extend(body);
        b
    }

    #[test]
    fn decodes_cdr_joint_states_and_rejects_short_ones() {
        let data = cdr_joint_state(&["a", "bc"], &[0.5, -1.0], &[2.0, 3.0]);
        let mut js = JointState::default();
        decode_joint_state_cdr(&data, &mut js).unwrap();
        assert_eq!(js.name, ["a", "bc"]);
        assert_eq!(js.position, [0.5, -1.0]);
        assert_eq!(js.velocity, [2.0, 3.0]);
        assert_eq!(js.stamp_ns, 12_500_000_000);
        for cut in [3, 10, data.len() - 9] {
            assert!(decode_joint_state_cdr(&data[..cut], &mut js).is_err());
        }
    }

    /// A log of 300 joint states (names swapped at message 100, one cut
    /// short at 200), contact flags and an unnamed topic, written with
    /// `opts`.
    fn log_with(opts: mcap::WriteOptions) -> Vec<u8> {
        let mut w = opts
            .create(std::io::Cursor::new(Vec::new()))
            .expect("writer");
        let js = w
            .add_schema("sensor_msgs/msg/JointState", "ros2msg", b"")
            .unwrap();
        let b = w.add_schema("std_msgs/msg/Bool", "ros2msg", b"").unwrap();
        let none = BTreeMap::new();
        let joint = w.add_channel(js, "/joint_states", "cdr", &none).unwrap();
        let contact = w.add_channel(b, "/contact", "cdr", &none).unwrap();
        let other = w.add_channel(0, "/camera", "cdr", &none).unwrap();
        let mut put = |ch: u16, seq: u32, t: u64, data: &[u8]| {
            let header = records::MessageHeader {
                channel_id: ch,
                sequence: seq,
                log_time: t,
                publish_time: t,
            };
            w.write_to_known_channel(&header, data).unwrap();
        };
        for k in 0..300u32 {
            let t = 1_000_000 * (k as u64 + 1);
            let names: &[&str] = if k < 100 { &["a", "b"] } else { &["b", "a"] };
            let mut data = cdr_joint_state(names, &[k as f64, 0.5], &[1.0, -(k as f64)]);
            if k == 200 {
                data.truncate(30);
            }
            put(joint, k, t, &data);
            if k % 3 == 0 {
                put(contact, k, t, &[0, 1, 0, 0, (k % 2) as u8]);
            }
            if k % 7 == 0 {
                put(other, k, t, &[0, 1, 0, 0, 9, 9, 9, 9]);
            }
        }
        w.finish().unwrap();
        w.into_inner().into_inner()
    }

    /// The topics the test logs name.
    const TOPICS: Topics<'static> = Topics {
        joint: "/joint_states",
        contact: Some("/contact"),
        odom: None,
        pose: None,
        twist: None,
    };

    /// Writer options with `compression` and small chunks (several per log).
    fn small_chunks(compression: Option<mcap::Compression>) -> mcap::WriteOptions {
        mcap::WriteOptions::new()
            .compression(compression)
            .chunk_size(Some(2048))
    }

    /// The test log written six ways: 2 kB chunks compressed with zstd, lz4
    /// or not at all, zstd chunks without a summary, no chunks, and the
    /// writer's defaults.
    fn log_variants() -> [Vec<u8>; 6] {
        use mcap::{Compression, WriteOptions};
        [
            small_chunks(Some(Compression::Zstd)),
            small_chunks(Some(Compression::Lz4)),
            small_chunks(None),
            small_chunks(Some(Compression::Zstd)).emit_summary_records(false),
            WriteOptions::new().use_chunks(false),
            WriteOptions::new(),
        ]
        .map(log_with)
    }

    /// What a scan reports: every message handed over, the skipped notes,
    /// the topics and the start.
    fn events(bytes: &[u8], chunked: bool) -> (Vec<String>, Vec<String>, Vec<String>) {
        let mut ev = Vec::new();
        let f = |m: Msg<'_>, index: u64| {
            ev.push(match m {
                Msg::Joint(j) => format!(
                    "{index} joint {} {} {:?} {:?} {:?}",
                    j.stamp_ns, j.names_changed, j.name, j.position, j.velocity
                ),
                Msg::Contact(t, b) => format!("{index} contact {t} {b}"),
                Msg::Base(b) => format!("{index} base {}", b.t_ns),
            });
            Ok(())
        };
        let scan = if chunked {
            let (tops, fault) = top_level(&bytes[8..]);
            scan_chunked(bytes, "x", &TOPICS, &tops, fault, f).unwrap()
        } else {
            scan_stream(bytes, "x", &TOPICS, f).unwrap()
        };
        let mut meta: Vec<String> = scan
            .topics
            .iter()
            .map(|(t, s)| {
                format!(
                    "{t} {} {} {} {} {}",
                    s.schema, s.encoding, s.count, s.first, s.last
                )
            })
            .collect();
        meta.push(format!("start {:?}", scan.start_ns));
        (ev, scan.skipped, meta)
    }

    /// The chunked scan hands over the same messages, notes and counts as
    /// the streaming reader: chunks compressed with zstd, lz4 or not at
    /// all, channels defined inside the chunks with or without a summary
    /// that repeats them, and no chunks at all.
    #[test]
    fn chunked_scan_matches_the_streaming_reader() {
        let logs = log_variants();
        for (k, bytes) in logs.iter().enumerate() {
            let (tops, fault) = top_level(&bytes[8..]);
            assert!(fault.is_none());
            let chunks = tops.iter().filter(|t| matches!(t, Top::Chunk(..))).count();
            if k < 4 {
                assert!(chunks > 10, "log {k}: {chunks} chunks");
            }
            let (a, b) = (events(bytes, true), events(bytes, false));
            assert_eq!(a, b, "log {k}");
            // 299 joint states, 100 flags; one joint state undecodable.
            assert_eq!(a.0.len(), 399, "log {k}");
            assert_eq!(a.1.len(), 1, "log {k}: {:?}", a.1);
            assert!(a.1[0].contains("undecodable"), "{:?}", a.1);
        }
    }

    /// A chunk whose data is corrupt, or whose CRC does not match, is
    /// skipped with a note naming it; the chunks after it are read.
    #[test]
    fn a_corrupt_chunk_is_skipped_and_the_rest_read() {
        let bytes = log_with(small_chunks(Some(mcap::Compression::Zstd)));
        // The chunk records' offsets in the file.
        let mut offsets = Vec::new();
        let mut pos = 8;
        for r in records(&bytes[8..]) {
            let (op, body) = r.unwrap();
            if op == mcap::records::op::CHUNK {
                offsets.push(pos);
            }
            if op == mcap::records::op::DATA_END {
                break;
            }
            pos += 9 + body.len();
        }
        let (clean, ..) = events(&bytes, true);
        // The joint states and flags the third chunk holds.
        let summary = mcap::read::Summary::read(&bytes).unwrap().unwrap();
        let known: HashMap<u16, ChanKind> = summary
            .channels
            .iter()
            .map(|(id, c)| (*id, ChanKind::new(&c.topic, &c.message_encoding, &TOPICS)))
            .collect();
        let (tops, _) = top_level(&bytes[8..]);
        let Some(Top::Chunk(h, d, _)) = tops.iter().filter(|t| matches!(t, Top::Chunk(..))).nth(2)
        else {
            unreachable!()
        };
        let mut out = ChunkOut::default();
        decode_chunk(h, d, true, &known, &TOPICS, &mut out, &mut Vec::new());
        let in_third = out
            .items
            .iter()
            .filter(|i| matches!(i, Item::Msg(_, Body::Joint { .. } | Body::Contact(_))))
            .count();
        assert!(in_third > 5, "{in_third}");
        // Corrupt compressed data, then a wrong CRC (at offset 24 of the
        // chunk header).
        for (what, at, note) in [("data", 60, "chunk 3"), ("crc", 9 + 24, "CRC")] {
            let mut bad = bytes.clone();
            bad[offsets[2] + at] ^= 0x5a;
            let (ev, skipped, _) = events(&bad, true);
            assert_eq!(skipped.len(), 2, "{what}: {skipped:?}");
            let s = skipped
                .iter()
                .find(|s| s.contains("chunk 3 skipped"))
                .expect(what);
            assert!(s.contains(note), "{what}: {s}");
            // Everything but the third chunk's messages is handed over.
            assert_eq!(ev.len() + in_third, clean.len(), "{what}");
            // scan_bytes takes the chunked path for it too.
            let n = scan_bytes(&bad, "x", &TOPICS, |_, _| Ok(()))
                .unwrap()
                .skipped
                .len();
            assert_eq!(n, 2);
        }
    }

    /// Damaged logs never panic the scan: random bytes flipped, runs
    /// overwritten and cuts, on each of the test log's variants. Each
    /// yields a scan or an error.
    #[test]
    fn damaged_logs_never_panic() {
        let logs = log_variants();
        let mut rng = velcontact_core::rng::SplitMix64::new(11);
        let (mut ok, mut err) = (0, 0);
        for bytes in &logs {
            for k in 0..150 {
                let mut bad = bytes.clone();
                let at = (rng.uniform() * bad.len() as f64) as usize % bad.len();
                match k % 3 {
                    0 => bad[at] ^= 1 << (k % 8),
                    1 => {
                        let end = (at + 16).min(bad.len());
                        bad[at..end].fill(0xff);
                    }
                    _ => bad.truncate(at),
                }
                match scan_bytes(&bad, "x", &TOPICS, |_, _| Ok(())) {
                    Ok(_) => ok += 1,
                    Err(_) => err += 1,
                }
            }
        }
        assert!(ok > 100, "{ok} scans, {err} errors");
    }

    /// A log cut anywhere is read up to the cut, whole records of a cut
    /// chunk included, as the streaming reader reads it (where that reader
    /// does not panic), with a note that reading stopped.
    #[test]
    fn a_truncated_log_is_read_up_to_the_cut() {
        let bytes = log_with(small_chunks(Some(mcap::Compression::Zstd)));
        // Where the data end record starts: cuts after it lose only the
        // summary.
        let mut data_end = 8;
        for r in records(&bytes[8..]) {
            let (op, body) = r.unwrap();
            if op == mcap::records::op::DATA_END {
                break;
            }
            data_end += 9 + body.len();
        }
        let (mut compared, mut partial) = (0, 0);
        for k in 1..40 {
            let cut = &bytes[..bytes.len() * k / 40];
            let (ev, skipped, _) = events(cut, true);
            let stopped = skipped.iter().any(|s| s.contains("reading stopped"));
            assert_eq!(stopped, cut.len() < data_end + 9, "cut {k}: {skipped:?}");
            let reference = std::panic::catch_unwind(|| events(cut, false));
            if let Ok((want, ..)) = reference {
                assert_eq!(ev, want, "cut {k}");
                compared += 1;
            }
            // Messages from the chunk the cut falls in.
            let (tops, _) = top_level(&cut[8..]);
            partial += usize::from(tops.iter().any(|t| matches!(t, Top::Chunk(_, _, false))));
        }
        assert!(compared > 20 && partial > 10, "{compared} {partial}");
    }
}
