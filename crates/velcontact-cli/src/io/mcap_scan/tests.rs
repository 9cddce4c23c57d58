use super::*;
use framing::records as framed_records;

fn cdr_joint_state(names: &[&str], pos: &[f64], vel: &[f64]) -> Vec<u8> {
    let mut b = vec![0u8, 1, 0, 0];
    let mut body: Vec<u8> = Vec::new();
    let align = |body: &mut Vec<u8>, a: usize| {
        while !body.len().is_multiple_of(a) {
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

/// A message handed over, as text.
fn event(m: Msg<'_>, index: u64) -> String {
    match m {
        Msg::Joint(j) => format!(
            "{index} joint {} {} {:?} {:?} {:?}",
            j.stamp_ns, j.names_changed, j.name, j.position, j.velocity
        ),
        Msg::Contact(t, b) => format!("{index} contact {t} {b}"),
        Msg::Base(b) => format!("{index} base {}", b.t_ns),
    }
}

/// Messages handed over, notes, and topics with the start, as text.
type Events = (Vec<String>, Vec<String>, Vec<String>);

/// What a scan reports: every message handed over, the skipped notes,
/// the topics and the start.
fn events(bytes: &[u8], chunked: bool) -> Events {
    let mut ev = Vec::new();
    let f = |m: Msg<'_>, index: u64| {
        ev.push(event(m, index));
        Ok(())
    };
    let scan = if chunked {
        let (tops, fault) = top_level(&bytes[8..]);
        scan_chunked(bytes, "x", &TOPICS, &tops, fault, f).unwrap()
    } else {
        scan_stream(bytes, "x", &TOPICS, f).unwrap()
    };
    (ev, scan.skipped.clone(), meta_of(&scan))
}

/// [`events`] of `scan_bytes` in memory, or of `scan_file` over the bytes
/// written to `file`; an error as its message.
fn scan_events(
    bytes: &[u8],
    file: Option<&std::path::Path>,
) -> std::result::Result<Events, String> {
    let mut ev = Vec::new();
    let f = |m: Msg<'_>, index: u64| {
        ev.push(event(m, index));
        Ok(())
    };
    let scan = match file {
        None => scan_bytes(bytes, "x", &TOPICS, f),
        Some(path) => {
            std::fs::write(path, bytes).unwrap();
            scan_file(path, "x", &TOPICS, f)
        }
    }
    .map_err(|e| format!("{e:#}"))?;
    Ok((ev, scan.skipped.clone(), meta_of(&scan)))
}

/// A scan's topics and start, as text.
fn meta_of(scan: &Scan) -> Vec<String> {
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
    meta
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
    for r in framed_records(&bytes[8..]) {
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

/// `bytes` damaged the `k`-th way of three, at a random place: a bit
/// flipped, 16 bytes overwritten, or cut there.
fn damaged(bytes: &[u8], k: usize, rng: &mut velcontact_core::rng::SplitMix64) -> Vec<u8> {
    let mut bad = bytes.to_vec();
    let at = (rng.uniform() * bad.len() as f64) as usize % bad.len();
    match k % 3 {
        0 => bad[at] ^= 1 << (k % 8),
        1 => {
            let end = (at + 16).min(bad.len());
            bad[at..end].fill(0xff);
        }
        _ => bad.truncate(at),
    }
    bad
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
            let bad = damaged(bytes, k, &mut rng);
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
    for r in framed_records(&bytes[8..]) {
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

/// The scan of a file read as it goes hands over what the scan of its
/// bytes in memory does, notes and errors included: the log's variants,
/// then each damaged (bytes flipped, runs overwritten, cut anywhere).
#[test]
fn the_file_scan_is_the_memory_scan() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("log.mcap");
    let mut rng = velcontact_core::rng::SplitMix64::new(5);
    let (mut same, mut errors) = (0, 0);
    for bytes in log_variants() {
        let mut cases = vec![bytes.clone(), Vec::new(), bytes[..5].to_vec()];
        for k in 0..60 {
            cases.push(damaged(&bytes, k, &mut rng));
        }
        for bad in &cases {
            let (mem, file) = (scan_events(bad, None), scan_events(bad, Some(&path)));
            assert_eq!(mem, file, "{} bytes", bad.len());
            same += 1;
            errors += usize::from(mem.is_err());
        }
    }
    assert!(same > 300 && errors > 5, "{same} cases, {errors} errors");
}
