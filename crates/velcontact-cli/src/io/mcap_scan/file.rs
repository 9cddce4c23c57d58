//! The scan of an MCAP file read as it goes: the top-level records come
//! off the disk a batch at a time (a window of chunks, see
//! [`super::Scanner`]), so the memory the scan holds is one batch, not the
//! file. Records the scan does not use (indexes, attachments, metadata)
//! are skipped over, not read. The same faults stop it, with the same
//! notes, as [`super::framing::top_level`] over the file in memory.

use std::borrow::Cow;
use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::Path;

use anyhow::{Context, Result, bail};
use mcap::records::{Record, op};

use super::framing::{Top, parse_used, partial_chunk};
use super::{Msg, Scan, Scanner, Topics};
use crate::io::log::read_up_to;

/// Bytes of the reader's buffer: a few records of joint states at a time.
const BUF: usize = 1 << 20;

/// Scans the MCAP file at `path` (named `name` in messages) as
/// [`super::scan_bytes`] scans it in memory, reading it as it goes.
pub fn scan_file(
    path: &Path,
    name: &str,
    topics: &Topics<'_>,
    f: impl FnMut(Msg<'_>, u64) -> Result<()>,
) -> Result<Scan> {
    let file = File::open(path).with_context(|| format!("reading {name}"))?;
    let len = file
        .metadata()
        .with_context(|| format!("reading {name}"))?
        .len();
    let mut r = BufReader::with_capacity(BUF, file);
    if len == 0 {
        bail!("{name}: empty file, not an MCAP log");
    }
    let mut magic = [0u8; 8];
    let n = read_up_to(&mut r, &mut magic).with_context(|| format!("reading {name}"))?;
    if magic[..n] != mcap::MAGIC[..] {
        bail!("{name}: not an MCAP file (it does not start with the MCAP magic bytes)");
    }
    let summary = read_summary(r.get_mut(), len);
    r.seek(SeekFrom::Start(mcap::MAGIC.len() as u64))
        .with_context(|| format!("reading {name}"))?;
    let mut sc = Scanner::new(name, topics, summary.as_ref(), f);
    let mut reader = Records {
        r,
        pos: mcap::MAGIC.len() as u64,
        len,
        name,
    };
    let mut batch: Vec<Top<'static>> = Vec::new();
    let fault = loop {
        batch.clear();
        let mut chunks = 0;
        let mut end: Option<Option<String>> = None;
        while chunks < sc.window {
            match reader.next()? {
                Next::Top(t) => {
                    chunks += usize::from(matches!(t, Top::Chunk(..)));
                    batch.push(t);
                }
                Next::Skipped => {}
                Next::End(cut, fault) => {
                    batch.extend(cut);
                    end = Some(fault);
                    break;
                }
            }
        }
        if !sc.batch(&batch)? {
            break None;
        }
        if let Some(fault) = end {
            break fault;
        }
    };
    Ok(sc.finish(fault))
}

/// The summary section (for its channels), read through the `mcap`
/// crate's summary reader as [`mcap::read::Summary::read`] reads it from
/// memory; `None` when the file has none or it does not read.
fn read_summary(file: &mut File, len: u64) -> Option<mcap::read::Summary> {
    use mcap::sans_io::{SummaryReadEvent, SummaryReader, SummaryReaderOptions};
    let mut reader =
        SummaryReader::new_with_options(SummaryReaderOptions::default().with_file_size(len));
    while let Some(event) = reader.next_event() {
        match event.ok()? {
            SummaryReadEvent::ReadRequest(n) => {
                let read = file.read(reader.insert(n)).ok()?;
                reader.notify_read(read);
            }
            SummaryReadEvent::SeekRequest(to) => {
                let pos = file.seek(to).ok()?;
                reader.notify_seeked(pos);
            }
        }
    }
    reader.finish()
}

/// What the next record gave.
enum Next {
    /// A record the scan uses.
    Top(Top<'static>),
    /// A record it does not (skipped over).
    Skipped,
    /// The end of the records (the data end record, or the file's end):
    /// the part of a chunk cut by the file's end, if there is one, and why
    /// the records stopped early, if they did.
    End(Option<Top<'static>>, Option<String>),
}

/// The file's top-level records, one at a time.
struct Records<'n> {
    r: BufReader<File>,
    /// The offset of the next record in the file.
    pos: u64,
    len: u64,
    name: &'n str,
}

impl Records<'_> {
    fn next(&mut self) -> Result<Next> {
        let name = self.name;
        let io = |e: std::io::Error| anyhow::Error::new(e).context(format!("reading {name}"));
        let at = self.pos;
        let left = self.len - self.pos;
        if left == 0 {
            return Ok(Next::End(None, None));
        }
        if left < 9 {
            let why = format!("the file ends inside a record's header, at byte {at}");
            return Ok(Next::End(None, Some(why)));
        }
        let mut head = [0u8; 9];
        self.r.read_exact(&mut head).map_err(io)?;
        let op = head[0];
        let n = u64::from_le_bytes(head[1..9].try_into().expect("8 bytes"));
        let body_left = left - 9;
        if n > body_left {
            // Cut short: a chunk's header and the start of its data are
            // kept.
            let mut cut = None;
            if op == op::CHUNK {
                let part = self.read_partial_chunk(body_left).map_err(io)?;
                if let Some((header, data)) = partial_chunk(&part) {
                    cut = Some(Top::Chunk(header, Cow::Owned(data.to_vec()), false));
                }
            }
            self.pos = self.len;
            let why =
                format!("the file ends inside a record of {n} bytes at byte {at} (truncated)");
            return Ok(Next::End(cut, Some(why)));
        }
        self.pos += 9 + n;
        if !matches!(
            op,
            op::SCHEMA | op::CHANNEL | op::MESSAGE | op::CHUNK | op::DATA_END
        ) {
            self.r.seek_relative(n as i64).map_err(io)?;
            return Ok(Next::Skipped);
        }
        let mut body = vec![0u8; n as usize];
        self.r.read_exact(&mut body).map_err(io)?;
        let parsed = parse_used(op, &body).expect("a used kind");
        Ok(match parsed {
            Ok(Record::Schema { header, data }) => {
                Next::Top(Top::Schema(header, Cow::Owned(data.into_owned())))
            }
            Ok(Record::Channel(c)) => Next::Top(Top::Channel(c)),
            Ok(Record::Message { header, data }) => {
                Next::Top(Top::Message(header, Cow::Owned(data.into_owned())))
            }
            Ok(Record::Chunk { header, data }) => {
                Next::Top(Top::Chunk(header, Cow::Owned(data.into_owned()), true))
            }
            Ok(Record::DataEnd(_)) => Next::End(None, None),
            Ok(_) => Next::Skipped,
            Err(e) => Next::End(
                None,
                Some(format!("the record at byte {at} does not parse: {e}")),
            ),
        })
    }

    /// The part of a cut chunk record that is there (at most `left`
    /// bytes), read no further than its header says its data go, so a
    /// corrupt length cannot make it read the rest of a big file.
    fn read_partial_chunk(&mut self, left: u64) -> std::io::Result<Vec<u8>> {
        let mut part = vec![0u8; left.min(4096) as usize];
        self.r.read_exact(&mut part)?;
        if let Some((header, data)) = partial_chunk(&part) {
            let head = part.len() - data.len();
            let want = (head as u64)
                .saturating_add(header.compressed_size)
                .min(left);
            if want > part.len() as u64 {
                let more = want - part.len() as u64;
                (&mut self.r).take(more).read_to_end(&mut part)?;
            }
        }
        Ok(part)
    }
}
