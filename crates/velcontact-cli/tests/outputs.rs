//! `velcontact localize`'s outputs never destroy data: every case of the
//! output-path matrix (the input itself, two outputs on one file, a
//! directory, a symbolic link, a FIFO, a character device, `-`, a closed
//! pipe) and a run killed by SIGINT, SIGTERM and SIGKILL.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

mod common;

use common::example;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_velcontact"))
}

fn localize_cmd(input: &Path, extra: &[&str]) -> Command {
    let mut c = bin();
    c.arg("localize")
        .arg(input)
        .arg("--urdf")
        .arg(example("arm.urdf"))
        .args(["--link", "fore", "--contact-topic", "/contact"])
        .args(extra);
    c
}

fn localize(input: &Path, extra: &[&str]) -> Output {
    localize_cmd(input, extra).output().unwrap()
}

/// A fresh directory for one test.
fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("velcontact-out-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn temps(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".tmp"))
        .collect()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn an_output_onto_an_input_or_another_output_is_refused() {
    let d = scratch("same");
    let input = d.join("in.mcap");
    std::fs::copy(example("arm.mcap"), &input).unwrap();
    let before = std::fs::read(&input).unwrap();
    let i = input.to_str().unwrap();
    for extra in [vec!["-o", i], vec!["--csv", i]] {
        let o = localize(&input, &extra);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {}", stderr(&o));
        assert!(stderr(&o).contains("is the input"), "{}", stderr(&o));
        assert!(o.stdout.is_empty());
    }
    // Through another name of the same file (a hard link).
    let alias = d.join("alias.mcap");
    std::fs::hard_link(&input, &alias).unwrap();
    let o = localize(&input, &["-o", alias.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    // The URDF is an input too.
    let urdf = example("arm.urdf");
    let o = localize(&input, &["--csv", urdf.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert_eq!(
        std::fs::read(&input).unwrap(),
        before,
        "the log is untouched"
    );
    // Two outputs on one file.
    let x = d.join("x");
    let o = localize(
        &input,
        &["--csv", x.to_str().unwrap(), "-o", x.to_str().unwrap()],
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("both write"), "{}", stderr(&o));
    assert!(!x.exists());
    // MCAP to standard output while the CSV goes there too.
    let o = localize(&input, &["-o", "-"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(temps(&d).is_empty());
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn a_directory_is_refused_and_dash_is_standard_output() {
    let d = scratch("dir");
    let o = localize(&example("arm.mcap"), &["-o", d.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("is a directory"), "{}", stderr(&o));
    assert!(o.stdout.is_empty(), "no CSV went to standard output");
    assert!(temps(&d).is_empty() && temps(d.parent().unwrap()).is_empty());
    // `--csv -`: standard output, and no file named `-`.
    let o = localize_cmd(&example("arm.mcap"), &["--csv", "-"])
        .current_dir(&d)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).starts_with("t,link,"));
    assert!(!d.join("-").exists());
    // `-o -`: the MCAP streamed to standard output, the same bytes as a file.
    let (csv, file) = (d.join("a.csv"), d.join("a.mcap"));
    let o = localize(
        &example("arm.mcap"),
        &["--csv", csv.to_str().unwrap(), "-o", "-"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let o2 = localize(
        &example("arm.mcap"),
        &["--csv", csv.to_str().unwrap(), "-o", file.to_str().unwrap()],
    );
    assert!(o2.status.success(), "{}", stderr(&o2));
    assert_eq!(o.stdout, std::fs::read(&file).unwrap());
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn a_symbolic_link_keeps_its_link_and_a_fifo_its_node() {
    let d = scratch("nodes");
    let real = d.join("real.csv");
    std::fs::write(&real, "old\n").unwrap();
    let link = d.join("link.csv");
    std::os::unix::fs::symlink("real.csv", &link).unwrap();
    let o = localize(&example("arm.mcap"), &["--csv", link.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink()
    );
    assert!(
        std::fs::read_to_string(&real)
            .unwrap()
            .starts_with("t,link,")
    );
    // A FIFO is written in place: its reader gets the whole CSV.
    let fifo = d.join("f.csv");
    let made = Command::new("mkfifo").arg(&fifo).status().unwrap();
    assert!(made.success());
    let reader = {
        let fifo = fifo.clone();
        std::thread::spawn(move || {
            let mut s = String::new();
            std::fs::File::open(&fifo)
                .unwrap()
                .read_to_string(&mut s)
                .unwrap();
            s
        })
    };
    let o = localize(&example("arm.mcap"), &["--csv", fifo.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let got = reader.join().unwrap();
    assert_eq!(got.lines().count(), 501, "the header and a row per step");
    assert!(
        std::fs::symlink_metadata(&fifo)
            .unwrap()
            .file_type()
            .is_fifo_like()
    );
    // A character device is written in place too: /dev/null stays a device,
    // and /dev/full's ENOSPC names it.
    let o = localize(&example("arm.mcap"), &["--csv", "/dev/null"]);
    assert!(o.status.success(), "{}", stderr(&o));
    if Path::new("/dev/full").exists() {
        let o = localize(&example("arm.mcap"), &["--csv", "/dev/full"]);
        assert_eq!(o.status.code(), Some(1));
        assert!(stderr(&o).contains("/dev/full"), "{}", stderr(&o));
    }
    assert!(temps(&d).is_empty());
    std::fs::remove_dir_all(&d).ok();
}

/// `is_fifo` lives in a Unix extension trait; one name for the check.
trait FifoLike {
    fn is_fifo_like(&self) -> bool;
}

impl FifoLike for std::fs::FileType {
    fn is_fifo_like(&self) -> bool {
        use std::os::unix::fs::FileTypeExt;
        self.is_fifo()
    }
}

#[test]
fn a_closed_pipe_ends_quietly() {
    let mut child = localize_cmd(&example("arm.mcap"), &[])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Read one line, then close the pipe, as `| head -1` does.
    let mut out = child.stdout.take().unwrap();
    let mut first = [0u8; 16];
    out.read_exact(&mut first).unwrap();
    drop(out);
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(!stderr(&o).contains("error"), "{}", stderr(&o));
}

/// The bundled log repeated `n` times back to back (each copy one second
/// later, header stamps shifted too): a run long enough to be killed.
fn long_log(path: &Path, n: u32) {
    let (channels, messages) = common::read(&example("arm.mcap"));
    let mut all = Vec::with_capacity(messages.len() * n as usize);
    for r in 0..n {
        for m in &messages {
            let mut m = m.clone();
            if m.topic == "/joint_states" {
                common::shift_joint_state_seconds(&mut m.data, r as i32);
            }
            m.log_time += u64::from(r) * 1_000_000_000;
            all.push(m);
        }
    }
    common::write(path, &channels, &all);
}

#[test]
fn a_killed_run_leaves_the_target_untouched_and_no_temporary_file() {
    let d = scratch("kill");
    let input = d.join("long.mcap");
    long_log(&input, 200);
    let out = d.join("out.csv");
    for sig in ["INT", "TERM", "KILL"] {
        std::fs::write(&out, "keep me\n").unwrap();
        let mut child = localize_cmd(&input, &["--csv", out.to_str().unwrap()])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        // Wait until the temporary file exists, then signal.
        let t0 = Instant::now();
        while temps(&d).is_empty() {
            assert!(t0.elapsed() < Duration::from_secs(60), "no temporary file");
            assert!(
                child.try_wait().unwrap().is_none(),
                "finished before the signal"
            );
            std::thread::sleep(Duration::from_millis(5));
        }
        let killed = Command::new("kill")
            .arg(format!("-{sig}"))
            .arg(child.id().to_string())
            .status()
            .unwrap();
        assert!(killed.success());
        let status = child.wait().unwrap();
        assert!(!status.success(), "{sig}: {status:?}");
        assert_eq!(std::fs::read_to_string(&out).unwrap(), "keep me\n", "{sig}");
        if sig == "KILL" {
            // Nothing runs on SIGKILL; the next run to the same target
            // removes what it left.
            assert_eq!(temps(&d).len(), 1);
            let o = localize(&example("arm.mcap"), &["--csv", out.to_str().unwrap()]);
            assert!(o.status.success(), "{}", stderr(&o));
            assert!(
                stderr(&o).contains("left by an interrupted run"),
                "{}",
                stderr(&o)
            );
        } else {
            use std::os::unix::process::ExitStatusExt;
            let code = status.code().or(status.signal().map(|s| 128 + s));
            assert_eq!(code, Some(if sig == "INT" { 130 } else { 143 }), "{sig}");
        }
        assert!(temps(&d).is_empty(), "{sig}: {:?}", temps(&d));
    }
    std::fs::remove_dir_all(&d).ok();
}
