//! A robot log as users have it: an MCAP file, a rosbag2 folder (the
//! folder `ros2 bag record` writes, with its `metadata.yaml` and one or more
//! storage files), or one `.db3` file of rosbag2's sqlite3 storage. The
//! format is told by the file's first bytes, not its name; a ROS 1 `.bag`
//! is refused with the command that converts it.

use std::io::Read;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use yaml_rust2::{Yaml, YamlLoader};

use super::db3::{Blobs, SQLITE_MAGIC, scan_db3};
use super::mcap_scan::{Msg, Scan, Topics, scan_bytes, scan_file as scan_mcap_file};

/// The first bytes of a ROS 1 bag.
const ROS1_MAGIC: &[u8] = b"#ROSBAG V2.0";
/// The first bytes of a zstd frame.
const ZSTD_MAGIC: &[u8] = &[0x28, 0xb5, 0x2f, 0xfd];

/// Reads the log at `path` (a file or a rosbag2 folder), calling `f` for
/// every decoded message of the named topics, file after file in the
/// bag's order. The message numbers given to `f` run on across the files
/// (those in [`Scan::skipped`] count within the file they name).
pub fn scan_log(
    path: &Path,
    topics: &Topics<'_>,
    mut f: impl FnMut(Msg<'_>, u64) -> Result<()>,
) -> Result<Scan> {
    let meta = std::fs::metadata(path).with_context(|| format!("reading {}", path.display()))?;
    if meta.is_dir() {
        let files = rosbag2_files(path)?;
        let mut total = Scan::default();
        let mut offset = 0u64;
        for (file, compression) in &files {
            let scan = scan_file(file, compression, topics, &mut |m, i| f(m, offset + i))?;
            offset += scan.messages;
            merge(&mut total, scan);
        }
        return Ok(total);
    }
    scan_file(path, &Compression::None, topics, &mut f)
}

/// How a bag's files are compressed (its `metadata.yaml`).
#[derive(Clone, Debug, PartialEq, Eq)]
enum Compression {
    None,
    /// Each file compressed whole with zstd.
    File,
    /// Each message compressed with zstd.
    Message,
}

/// One log file, its format told by its first bytes.
fn scan_file(
    path: &Path,
    compression: &Compression,
    topics: &Topics<'_>,
    f: &mut dyn FnMut(Msg<'_>, u64) -> Result<()>,
) -> Result<Scan> {
    let name = path.display().to_string();
    let mut head = [0u8; 16];
    let n = std::fs::File::open(path)
        .and_then(|mut file| read_up_to(&mut file, &mut head))
        .with_context(|| format!("reading {name}"))?;
    let head = &head[..n];
    if head.starts_with(ROS1_MAGIC) {
        bail!(
            "{name}: a ROS 1 bag; velcontact reads ROS 2 logs (MCAP, rosbag2). Convert it with \
             `pip install rosbags` and `rosbags-convert --src {name} --dst {}`, then pass the \
             folder it writes",
            converted_name(path).display()
        );
    }
    if head.starts_with(SQLITE_MAGIC) {
        let blobs = if *compression == Compression::Message {
            Blobs::Zstd
        } else {
            Blobs::Plain
        };
        return scan_db3(path, &name, topics, blobs, f);
    }
    if !head.starts_with(ZSTD_MAGIC) {
        // An MCAP file, read as the scan goes: it holds a window of
        // chunks, not the file.
        return scan_mcap_file(path, &name, topics, f);
    }
    {
        // A file compressed whole (rosbag2's `file` mode): inflated in
        // memory, then read as what it holds.
        let bytes = std::fs::read(path).with_context(|| format!("reading {name}"))?;
        let inflated = zstd::stream::decode_all(&bytes[..])
            .with_context(|| format!("{name}: does not decompress (zstd)"))?;
        drop(bytes);
        if inflated.starts_with(SQLITE_MAGIC) {
            // sqlite reads files, not memory.
            let mut tmp = tempfile::Builder::new()
                .prefix(".velcontact-db3-")
                .suffix(".db3")
                .tempfile()
                .with_context(|| format!("{name}: a temporary file for the inflated database"))?;
            std::io::Write::write_all(&mut tmp, &inflated)
                .and_then(|()| std::io::Write::flush(&mut tmp))
                .with_context(|| format!("{name}: writing the inflated database"))?;
            return scan_db3(tmp.path(), &name, topics, Blobs::Plain, f);
        }
        scan_bytes(&inflated, &name, topics, f)
    }
}

/// Reads into `buf` until it is full or the file ends; returns how much.
pub(crate) fn read_up_to(r: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..])? {
            0 => break,
            k => n += k,
        }
    }
    Ok(n)
}

/// Where `rosbags-convert` would be told to write a ROS 1 bag's conversion.
fn converted_name(path: &Path) -> PathBuf {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "bag".into());
    path.with_file_name(format!("{stem}-ros2"))
}

/// The storage files of the rosbag2 folder `dir`, in its `metadata.yaml`'s
/// order, with their compression.
fn rosbag2_files(dir: &Path) -> Result<Vec<(PathBuf, Compression)>> {
    let meta_path = dir.join("metadata.yaml");
    if !meta_path.is_file() {
        bail!(
            "{}: a folder, but not a rosbag2 bag (it has no metadata.yaml); pass a bag folder, \
             or the log files themselves",
            dir.display()
        );
    }
    let shown = meta_path.display().to_string();
    let text = std::fs::read_to_string(&meta_path).with_context(|| format!("reading {shown}"))?;
    let docs = YamlLoader::load_from_str(&text)
        .map_err(|e| anyhow::anyhow!("{shown}: not valid YAML: {e}"))?;
    let info = docs
        .first()
        .map(|d| &d["rosbag2_bagfile_information"])
        .filter(|i| !i.is_badvalue())
        .with_context(|| format!("{shown}: no `rosbag2_bagfile_information` mapping"))?;
    let storage = info["storage_identifier"].as_str().unwrap_or("");
    if !matches!(storage, "sqlite3" | "mcap" | "") {
        bail!(
            "{shown}: storage_identifier '{storage}' (expected sqlite3 or mcap, the storages of \
             ROS 2)"
        );
    }
    let format = info["compression_format"].as_str().unwrap_or("");
    let mode = info["compression_mode"].as_str().unwrap_or("");
    let compression = match (format, mode.to_ascii_lowercase().as_str()) {
        (_, "" | "none") => Compression::None,
        ("zstd", "file") => Compression::File,
        ("zstd", "message") => Compression::Message,
        (f, m) => {
            bail!("{shown}: compression '{f}' in mode '{m}' (expected zstd by file or by message)")
        }
    };
    let Yaml::Array(paths) = &info["relative_file_paths"] else {
        bail!("{shown}: no `relative_file_paths` list");
    };
    let mut files = Vec::with_capacity(paths.len());
    for (i, p) in paths.iter().enumerate() {
        let Some(rel) = p.as_str() else {
            bail!("{shown}: relative_file_paths[{i}] is not a string");
        };
        let file = dir.join(rel);
        if !file.is_file() {
            bail!(
                "{shown}: relative_file_paths[{i}] names {}, which does not exist",
                file.display()
            );
        }
        files.push((file, compression.clone()));
    }
    if files.is_empty() {
        bail!("{shown}: relative_file_paths is empty (a bag with no files)");
    }
    Ok(files)
}

/// Adds the counts of `b` to `a`.
fn merge(a: &mut Scan, b: Scan) {
    for (topic, st) in b.topics {
        match a.topics.get_mut(&topic) {
            None => {
                a.topics.insert(topic, st);
            }
            Some(t) => {
                t.count += st.count;
                t.first = t.first.min(st.first);
                t.last = t.last.max(st.last);
            }
        }
    }
    a.start_ns = match (a.start_ns, b.start_ns) {
        (Some(x), Some(y)) => Some(x.min(y)),
        (x, y) => x.or(y),
    };
    a.skipped.extend(b.skipped);
    a.messages += b.messages;
}
