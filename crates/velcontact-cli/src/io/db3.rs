//! Reading rosbag2's sqlite3 storage (`.db3`), the default of ROS 2 up to
//! Iron and common in Humble logs.
//!
//! A `.db3` file holds a `topics` table (`id`, `name`, `type`,
//! `serialization_format`) and a `messages` table (`topic_id`,
//! `timestamp` in ns, `data` as serialized, CDR for ROS 2). Messages are
//! read in timestamp order, as `ros2 bag play` does, through the same
//! per-message decoding as the MCAP scan; the message types come from the
//! `topics` table, so a file without the `message_definitions` table (bags
//! before Iron) reads the same.

use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

use anyhow::{Context, Result, bail};
use mcap::records::MessageHeader;
use mcap::{Channel, Schema};
use rusqlite::{Connection, OpenFlags};

use super::mcap_scan::state::ScanState;
use super::mcap_scan::{Msg, Scan, Topics};

/// The first bytes of every SQLite database file.
pub const SQLITE_MAGIC: &[u8] = b"SQLite format 3\0";

/// How a `.db3` file's message blobs are stored.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Blobs {
    /// As serialized.
    Plain,
    /// Each blob compressed with zstd (rosbag2's `message` compression
    /// mode).
    Zstd,
}

/// Reads the sqlite3 bag file at `path` (named `name` in messages), calling
/// `f` for every decoded message of the named topics in timestamp order.
/// A message that does not decode, or whose blob does not decompress, is
/// counted in [`Scan::skipped`]; a file that is not a rosbag2 database is an
/// error naming it.
pub fn scan_db3(
    path: &Path,
    name: &str,
    topics: &Topics<'_>,
    blobs: Blobs,
    mut f: impl FnMut(Msg<'_>, u64) -> Result<()>,
) -> Result<Scan> {
    let db = Connection::open_with_flags(
        path,
        OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_NO_MUTEX,
    )
    .with_context(|| format!("{name}: opening the sqlite3 bag file"))?;
    let not_a_bag = |e: rusqlite::Error| {
        anyhow::anyhow!(
            "{name}: not a rosbag2 sqlite3 file (expected tables `topics` and `messages`): {e}"
        )
    };
    // The topics, each as a channel of the scan (ids renumbered densely:
    // sqlite's are 64-bit, the scan's 16-bit).
    let mut by_topic_id: HashMap<i64, u16> = HashMap::new();
    let mut channels: Vec<Arc<Channel<'static>>> = Vec::new();
    {
        let mut stmt = db
            .prepare("SELECT id, name, type, serialization_format FROM topics ORDER BY id")
            .map_err(not_a_bag)?;
        let rows = stmt
            .query_map([], |r| {
                Ok((
                    r.get::<_, i64>(0)?,
                    r.get::<_, String>(1)?,
                    r.get::<_, String>(2)?,
                    r.get::<_, String>(3)?,
                ))
            })
            .map_err(not_a_bag)?;
        for row in rows {
            let (id, topic, ty, format) = row.map_err(not_a_bag)?;
            let Ok(cid) = u16::try_from(channels.len()) else {
                bail!("{name}: more than 65536 topics");
            };
            by_topic_id.insert(id, cid);
            channels.push(Arc::new(Channel {
                id: cid,
                topic,
                schema: Some(Arc::new(Schema {
                    id: cid + 1,
                    name: ty,
                    encoding: "ros2msg".into(),
                    data: Vec::new().into(),
                })),
                message_encoding: format,
                metadata: Default::default(),
            }));
        }
    }
    let mut s = ScanState::new(name, topics);
    // A message that cannot be handed on: counted, and its reason noted.
    let skip = |s: &mut ScanState<'_, '_>, topic: Option<&str>, why: String| {
        s.index += 1;
        let on = topic.map(|t| format!("topic {t}, ")).unwrap_or_default();
        s.out
            .skipped
            .push(format!("{name}: {on}message {}: {why}", s.index));
    };
    let mut stmt = db
        .prepare("SELECT topic_id, timestamp, data FROM messages ORDER BY timestamp, id")
        .map_err(not_a_bag)?;
    let mut rows = stmt.query([]).map_err(not_a_bag)?;
    let mut inflated = Vec::new();
    // Messages whose topic is not in `topics`, counted once at the end.
    let mut orphans = 0u64;
    let mut orphan_topics: Vec<i64> = Vec::new();
    loop {
        let row = match rows.next() {
            Ok(Some(r)) => r,
            Ok(None) => break,
            Err(e) => {
                s.out.skipped.push(format!(
                    "{name}: reading stopped after message {}: {e}",
                    s.index
                ));
                break;
            }
        };
        let (topic_id, stamp): (i64, i64) = match (row.get(0), row.get(1)) {
            (Ok(a), Ok(b)) => (a, b),
            (Err(e), _) | (_, Err(e)) => {
                skip(&mut s, None, format!("unreadable row: {e}"));
                continue;
            }
        };
        let Some(&cid) = by_topic_id.get(&topic_id) else {
            orphans += 1;
            if !orphan_topics.contains(&topic_id) {
                orphan_topics.push(topic_id);
            }
            continue;
        };
        let data = match row.get_ref(2).map(|v| v.as_blob()) {
            Ok(Ok(b)) => b,
            _ => {
                let topic = Some(channels[cid as usize].topic.as_str());
                skip(&mut s, topic, "its data is not a blob".into());
                continue;
            }
        };
        let data = match blobs {
            Blobs::Plain => data,
            Blobs::Zstd => {
                inflated.clear();
                match zstd::stream::copy_decode(data, &mut inflated) {
                    Ok(()) => &inflated[..],
                    Err(e) => {
                        let topic = Some(channels[cid as usize].topic.as_str());
                        skip(&mut s, topic, format!("does not decompress (zstd): {e}"));
                        continue;
                    }
                }
            }
        };
        let t = u64::try_from(stamp).unwrap_or(0);
        let header = MessageHeader {
            channel_id: cid,
            sequence: 0,
            log_time: t,
            publish_time: t,
        };
        s.raw_message(
            &header,
            data,
            |id| channels.get(id as usize).cloned(),
            &mut f,
        )?;
    }
    if orphans > 0 {
        s.out.skipped.push(format!(
            "{name}: {orphans} messages on topic ids {orphan_topics:?}, which the topics table lacks"
        ));
    }
    Ok(s.finish())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bag(path: &Path, n: usize) {
        let db = Connection::open(path).unwrap();
        db.execute_batch(
            "CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL,
                serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL);
             CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL,
                timestamp INTEGER NOT NULL, data BLOB NOT NULL);
             INSERT INTO topics VALUES(1, '/contact', 'std_msgs/msg/Bool', 'cdr', '');",
        )
        .unwrap();
        db.execute_batch("BEGIN").unwrap();
        for i in 0..n {
            // A CDR Bool, and one message on a topic id the table lacks.
            db.execute(
                "INSERT INTO messages(topic_id, timestamp, data) VALUES(?1, ?2, ?3)",
                rusqlite::params![if i == 3 { 7 } else { 1 }, i as i64, vec![0u8, 1, 0, 0, 1]],
            )
            .unwrap();
        }
        db.execute_batch("COMMIT").unwrap();
    }

    fn topics() -> Topics<'static> {
        Topics {
            joint: "/joint_states",
            contact: Some("/contact"),
            ..Default::default()
        }
    }

    #[test]
    fn reads_messages_in_time_order_and_counts_orphans() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("b.db3");
        bag(&p, 10);
        let mut flags = Vec::new();
        let scan = scan_db3(&p, "b.db3", &topics(), Blobs::Plain, |m, _| {
            if let Msg::Contact(t, b) = m {
                flags.push((t, b));
            }
            Ok(())
        })
        .unwrap();
        assert_eq!(flags.len(), 9);
        assert!(flags.windows(2).all(|w| w[0].0 < w[1].0 && w[0].1));
        assert_eq!(scan.topics["/contact"].count, 9);
        assert_eq!(scan.skipped.len(), 1, "{:?}", scan.skipped);
        assert!(scan.skipped[0].contains("topic ids [7]"));
    }

    #[test]
    fn a_database_that_is_not_a_bag_is_an_error_naming_it() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("other.db3");
        Connection::open(&p)
            .unwrap()
            .execute_batch("CREATE TABLE t(x)")
            .unwrap();
        let e = scan_db3(&p, "other.db3", &topics(), Blobs::Plain, |_, _| Ok(())).unwrap_err();
        assert!(format!("{e:#}").contains("other.db3: not a rosbag2 sqlite3 file"));
    }

    #[test]
    fn a_cut_database_never_panics() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("b.db3");
        bag(&p, 2000);
        let bytes = std::fs::read(&p).unwrap();
        for cut in [100, 4096, bytes.len() / 2, bytes.len() - 1000] {
            let q = dir.path().join(format!("cut{cut}.db3"));
            std::fs::write(&q, &bytes[..cut]).unwrap();
            // An error or what could be read, never a panic.
            let _ = scan_db3(&q, "cut.db3", &topics(), Blobs::Plain, |_, _| Ok(()));
        }
    }
}
