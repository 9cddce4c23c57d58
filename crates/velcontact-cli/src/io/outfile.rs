//! Output files that never destroy data.
//!
//! * `-` is standard output.
//! * A regular file (or a path that does not exist yet) is written to a
//!   unique temporary file in the target's own directory and renamed onto
//!   the target only when every byte is written and synced, so a reader sees
//!   either the old file or the whole new one. A symbolic link is followed:
//!   the file it points to is replaced, the link stays.
//! * Anything else that can be written (a FIFO, a character device such as
//!   `/dev/stdout`, a process substitution's `/dev/fd/N`) is written
//!   directly, since renaming onto it would replace the node itself.
//! * A directory, or a file that is also an input or another output, is
//!   refused before anything is opened ([`UsageError`], exit 2).
//!
//! Temporary files are named `.<name>.velcontact-<pid>-<random>.tmp`. They
//! are removed on error, on drop, and on SIGINT, SIGTERM and SIGHUP (the
//! handler removes every live one, then exits with 128 + the signal); one
//! left by a SIGKILL is removed by the next run that writes the same target,
//! once no process of that pid is alive.

use std::ffi::OsString;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, Once};

use anyhow::{Context, Result};

use crate::error::UsageError;

/// Temporary files being written, for the signal handler to remove.
static LIVE: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());
static HANDLER: Once = Once::new();

/// Where an output goes, resolved before anything is written.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Target {
    /// Standard output (`-`, or no path given).
    Stdout,
    /// A node that is not a regular file (FIFO, character device), written
    /// in place.
    Direct(PathBuf),
    /// A regular file, new or replaced through a temporary file; the path
    /// has its directory's symbolic links resolved, and the link itself if
    /// the argument was one.
    Replace(PathBuf),
}

impl Target {
    /// Resolves the argument `arg` of option `flag` (for the messages).
    pub fn resolve(arg: &Path, flag: &str) -> Result<Target> {
        if arg.as_os_str() == "-" {
            return Ok(Target::Stdout);
        }
        let usage = |what: String| anyhow::Error::new(UsageError(what));
        let shown = arg.display();
        match std::fs::metadata(arg) {
            Ok(m) if m.is_dir() => Err(usage(format!(
                "{flag} {shown}: is a directory; expected a file path (or - for standard output)"
            ))),
            Ok(m) if m.is_file() => {
                let real = std::fs::canonicalize(arg)
                    .with_context(|| format!("{flag} {shown}: resolving the path"))?;
                Ok(Target::Replace(real))
            }
            Ok(_) => Ok(Target::Direct(arg.to_path_buf())),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                // A dangling symbolic link: write what it points to.
                let target = match std::fs::read_link(arg) {
                    Ok(t) if t.is_absolute() => t,
                    Ok(t) => arg.parent().unwrap_or(Path::new(".")).join(t),
                    Err(_) => arg.to_path_buf(),
                };
                let name = target.file_name().ok_or_else(|| {
                    usage(format!(
                        "{flag} {shown}: expected a file path, got no file name"
                    ))
                })?;
                let dir = match target.parent() {
                    Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
                    _ => PathBuf::from("."),
                };
                let dir = std::fs::canonicalize(&dir).map_err(|e| {
                    usage(format!(
                        "{flag} {shown}: the directory {} cannot be used ({e})",
                        dir.display()
                    ))
                })?;
                if !dir.is_dir() {
                    return Err(usage(format!(
                        "{flag} {shown}: {} is not a directory",
                        dir.display()
                    )));
                }
                Ok(Target::Replace(dir.join(name)))
            }
            Err(e) => Err(anyhow::Error::new(e).context(format!("{flag} {shown}"))),
        }
    }

    /// Opens the target for writing. For [`Target::Replace`] the writer goes
    /// to a fresh temporary file, which [`Pending::commit`] renames.
    pub fn open(&self) -> Result<(OutWriter, Pending)> {
        match self {
            Target::Stdout => Ok((OutWriter::Stdout(std::io::stdout()), Pending::none())),
            Target::Direct(p) => {
                let f = std::fs::OpenOptions::new()
                    .write(true)
                    .open(p)
                    .with_context(|| format!("opening {}", p.display()))?;
                Ok((
                    OutWriter::File(BufWriter::with_capacity(1 << 20, f), p.clone(), false),
                    Pending::none(),
                ))
            }
            Target::Replace(p) => {
                install_handler();
                remove_stale(p);
                let (dir, name) = split(p);
                let mut prefix = OsString::from(".");
                prefix.push(&name);
                prefix.push(format!(".velcontact-{}-", std::process::id()));
                let tmp = tempfile::Builder::new()
                    .prefix(&prefix)
                    .suffix(".tmp")
                    .tempfile_in(&dir)
                    .with_context(|| format!("creating a temporary file in {}", dir.display()))?;
                let (file, path) = tmp
                    .keep()
                    .map_err(|e| anyhow::anyhow!("keeping a temporary file: {}", e.error))?;
                // The temporary file is created 0600; give the output the
                // mode of the file it replaces, or the usual 0644.
                #[cfg(unix)]
                {
                    use std::os::unix::fs::PermissionsExt;
                    let mode = std::fs::metadata(p)
                        .map(|m| m.permissions().mode() & 0o7777)
                        .unwrap_or(0o644);
                    let _ = file.set_permissions(std::fs::Permissions::from_mode(mode));
                }
                let pending = Pending::new(path, p.clone());
                Ok((
                    OutWriter::File(BufWriter::with_capacity(1 << 20, file), p.clone(), true),
                    pending,
                ))
            }
        }
    }

    /// What the messages call it.
    pub fn shown(&self) -> String {
        match self {
            Target::Stdout => "standard output".into(),
            Target::Direct(p) | Target::Replace(p) => p.display().to_string(),
        }
    }
}

/// `dir` and file name of a resolved target.
fn split(p: &Path) -> (PathBuf, OsString) {
    let dir = p
        .parent()
        .map_or_else(|| PathBuf::from("."), Path::to_path_buf);
    let name = p.file_name().map(OsString::from).unwrap_or_default();
    (dir, name)
}

/// The identity of a file on disk, for the same-file checks: device and
/// inode where there are such, else the canonical path.
#[derive(Clone, Debug, PartialEq, Eq)]
enum Identity {
    #[cfg(unix)]
    Inode(u64, u64),
    Path(PathBuf),
}

fn identity(p: &Path) -> Option<Identity> {
    let m = std::fs::metadata(p).ok()?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        let _ = &m;
        Some(Identity::Inode(m.dev(), m.ino()))
    }
    #[cfg(not(unix))]
    {
        let _ = m;
        std::fs::canonicalize(p).ok().map(Identity::Path)
    }
}

/// Refuses an output that is one of `inputs` or the same as another output
/// ([`UsageError`]): writing it would destroy the input, or interleave two
/// formats in one file. `outputs` pairs each option with its target.
pub fn check_distinct(inputs: &[&Path], outputs: &[(&str, &Target)]) -> Result<()> {
    let usage = |what: String| Err(anyhow::Error::new(UsageError(what)));
    let ins: Vec<(&Path, Identity)> = inputs
        .iter()
        .filter_map(|p| identity(p).map(|i| (*p, i)))
        .collect();
    let key = |t: &Target| -> Option<Identity> {
        match t {
            Target::Stdout => Some(Identity::Path(PathBuf::from("-"))),
            Target::Direct(p) | Target::Replace(p) => {
                identity(p).or_else(|| Some(Identity::Path(p.clone())))
            }
        }
    };
    for (i, (flag, t)) in outputs.iter().enumerate() {
        let Some(k) = key(t) else { continue };
        if let Some((p, _)) = ins.iter().find(|(_, id)| *id == k) {
            return usage(format!(
                "{flag} {}: is the input {}; writing it would destroy the input",
                t.shown(),
                p.display()
            ));
        }
        for (flag2, t2) in &outputs[..i] {
            if key(t2).as_ref() == Some(&k) {
                return usage(format!(
                    "{flag} and {flag2}: both write {}; give each output its own file",
                    t.shown()
                ));
            }
        }
    }
    Ok(())
}

/// The writer of an output: standard output, or a file (buffered).
pub enum OutWriter {
    /// Standard output.
    Stdout(std::io::Stdout),
    /// A file, its target for messages, and whether to sync it on finish
    /// (a regular file about to be renamed into place).
    File(BufWriter<File>, PathBuf, bool),
}

impl OutWriter {
    /// Flushes, and syncs a file that will be renamed into place, so the
    /// rename never exposes a file whose data is not on disk.
    pub fn finish(self) -> Result<()> {
        match self {
            OutWriter::Stdout(mut s) => s.flush().context("writing standard output"),
            OutWriter::File(w, target, sync) => {
                let f = w
                    .into_inner()
                    .map_err(|e| anyhow::anyhow!("writing {}: {}", target.display(), e.error()))?;
                if sync {
                    f.sync_all()
                        .with_context(|| format!("writing {}", target.display()))?;
                }
                Ok(())
            }
        }
    }
}

impl Write for OutWriter {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        match self {
            OutWriter::Stdout(s) => s.write(buf),
            OutWriter::File(w, ..) => w.write(buf),
        }
    }
    fn write_all(&mut self, buf: &[u8]) -> std::io::Result<()> {
        match self {
            OutWriter::Stdout(s) => s.write_all(buf),
            OutWriter::File(w, ..) => w.write_all(buf),
        }
    }
    fn flush(&mut self) -> std::io::Result<()> {
        match self {
            OutWriter::Stdout(s) => s.flush(),
            OutWriter::File(w, ..) => w.flush(),
        }
    }
}

impl std::io::Seek for OutWriter {
    /// Files seek (the MCAP writer patches its chunk headers in place);
    /// standard output does not: wrap it in `mcap::write::NoSeek`.
    fn seek(&mut self, pos: std::io::SeekFrom) -> std::io::Result<u64> {
        match self {
            OutWriter::Stdout(_) => Err(std::io::Error::new(
                std::io::ErrorKind::Unsupported,
                "standard output cannot seek",
            )),
            OutWriter::File(w, ..) => w.seek(pos),
        }
    }
}

/// A temporary file waiting to be renamed onto its target; removed when
/// dropped uncommitted.
#[derive(Debug)]
pub struct Pending {
    tmp: Option<(PathBuf, PathBuf)>,
}

impl Pending {
    fn none() -> Self {
        Self { tmp: None }
    }

    fn new(tmp: PathBuf, target: PathBuf) -> Self {
        LIVE.lock()
            .unwrap_or_else(|e| e.into_inner())
            .push(tmp.clone());
        Self {
            tmp: Some((tmp, target)),
        }
    }

    /// Renames the temporary file onto the target (call after
    /// [`OutWriter::finish`]).
    pub fn commit(mut self) -> Result<()> {
        if let Some((tmp, target)) = self.tmp.take() {
            let r = std::fs::rename(&tmp, &target)
                .with_context(|| format!("writing {}", target.display()));
            forget(&tmp);
            if r.is_err() {
                let _ = std::fs::remove_file(&tmp);
            }
            r?;
        }
        Ok(())
    }
}

impl Drop for Pending {
    fn drop(&mut self) {
        if let Some((tmp, _)) = self.tmp.take() {
            let _ = std::fs::remove_file(&tmp);
            forget(&tmp);
        }
    }
}

fn forget(tmp: &Path) {
    LIVE.lock()
        .unwrap_or_else(|e| e.into_inner())
        .retain(|p| p != tmp);
}

/// Removes the temporary files of `target` that a killed run left: named
/// for a process that is no longer alive (checked in `/proc`; where there
/// is no `/proc`, nothing is removed).
fn remove_stale(target: &Path) {
    if !Path::new("/proc/self").exists() {
        return;
    }
    let (dir, name) = split(target);
    let mut prefix = OsString::from(".");
    prefix.push(&name);
    prefix.push(".velcontact-");
    let prefix = prefix.to_string_lossy().into_owned();
    let Ok(entries) = std::fs::read_dir(&dir) else {
        return;
    };
    let mut removed = 0;
    for e in entries.flatten() {
        let file = e.file_name().to_string_lossy().into_owned();
        let Some(rest) = file.strip_prefix(&prefix) else {
            continue;
        };
        if !file.ends_with(".tmp") {
            continue;
        }
        let Some(pid) = rest.split('-').next().and_then(|s| s.parse::<u32>().ok()) else {
            continue;
        };
        if pid != std::process::id()
            && !Path::new("/proc").join(pid.to_string()).exists()
            && std::fs::remove_file(e.path()).is_ok()
        {
            removed += 1;
        }
    }
    if removed > 0 {
        eprintln!(
            "velcontact: removed {removed} temporary file(s) of {} left by an interrupted run",
            target.display()
        );
    }
}

/// On SIGINT, SIGTERM or SIGHUP: remove every live temporary file, then
/// exit with 128 + the signal, as a shell reports a process killed by it.
fn install_handler() {
    HANDLER.call_once(|| {
        #[cfg(unix)]
        {
            use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
            if let Ok(mut signals) = signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGHUP])
            {
                std::thread::spawn(move || {
                    if let Some(sig) = signals.forever().next() {
                        let live = LIVE.lock().unwrap_or_else(|e| e.into_inner());
                        for p in live.iter() {
                            let _ = std::fs::remove_file(p);
                        }
                        std::process::exit(128 + sig);
                    }
                });
            }
        }
    });
}
