//! MCAP record framing: the data section's top-level records, borrowed
//! from the file, up to the first fault, and a chunk's records
//! decompressed and checked against its size and CRC. Records are parsed
//! with the `mcap` crate's own types; the framing here is what lets a cut
//! or corrupt file be read up to the damage.

use std::borrow::Cow;

use anyhow::{Result, bail};
use mcap::records::{self, Record};

/// A top-level record of the data section that the scan uses.
pub(super) enum Top<'a> {
    Schema(records::SchemaHeader, Cow<'a, [u8]>),
    Channel(records::Channel),
    Message(records::MessageHeader, Cow<'a, [u8]>),
    /// A chunk, and whether it is whole (the last one of a truncated file
    /// is not: its data are a prefix).
    Chunk(records::ChunkHeader, Cow<'a, [u8]>, bool),
}

/// One record framed at the start of a buffer: op code, little-endian
/// length, body.
pub(super) enum Framed<'b> {
    /// Its op code and body.
    Whole(u8, &'b [u8]),
    /// Cut short by the end of the buffer: its op code, the length it
    /// claims and the part of its body that is there; `None` when even its
    /// op code and length are cut.
    Cut(Option<(u8, u64, &'b [u8])>),
}

/// Frames the record at the start of `rest` (not empty).
pub(super) fn frame(rest: &[u8]) -> Framed<'_> {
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
pub(super) fn records(buf: &[u8]) -> impl Iterator<Item = Option<(u8, &[u8])>> + '_ {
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
pub(super) fn parse_used(op: u8, body: &[u8]) -> Option<mcap::McapResult<Record<'_>>> {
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
pub(super) fn top_level(body: &[u8]) -> (Vec<Top<'_>>, Option<String>) {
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
                if op == mcap::records::op::CHUNK
                    && let Some((header, data)) = partial_chunk(part)
                {
                    out.push(Top::Chunk(header, Cow::Borrowed(data), false));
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
pub(super) fn partial_chunk(body: &[u8]) -> Option<(records::ChunkHeader, &[u8])> {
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
pub(super) fn chunk_data<'b>(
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
