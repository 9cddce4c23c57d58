//! The real `velcontact` binary on real files.

use std::path::PathBuf;
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_velcontact"))
}

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/fixtures")
        .join(name)
}

#[test]
fn demo_runs_and_agrees_with_the_closed_form() {
    let out = bin().args(["demo", "--steps", "100"]).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("ok: kinematics agree with the closed form"),
        "{stdout}"
    );
}

#[test]
fn inspect_prints_joints_and_a_link_state() {
    let out = bin()
        .arg("inspect")
        .arg(fixture("solo12.urdf"))
        .args([
            "--link",
            "FL_FOOT",
            "--q",
            "0,0.5,-1,0,0,0,0,0,0,0,0,0",
            "--qd",
            "0,1,0,0,0,0,0,0,0,0,0,0",
        ])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}");
    assert!(
        stdout.contains("nq = 12")
            && stdout.contains("FL_HAA")
            && stdout.contains("body twist [v; w] of 'FL_FOOT'"),
        "{stdout}"
    );
}

#[test]
fn errors_name_the_problem_and_exit_1_or_2() {
    let out = bin()
        .arg("inspect")
        .arg(fixture("solo12.urdf"))
        .args(["--link", "FL_FOT"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(out.stdout.is_empty(), "nothing printed before the error");
    assert!(String::from_utf8_lossy(&out.stderr).contains("did you mean 'FL_FOOT'"));
    let out = bin().args(["inspect", "/no/such.urdf"]).output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/no/such.urdf"));
    let out = bin()
        .arg("inspect")
        .arg(fixture("solo12.urdf"))
        .args(["--link", "FL_FOOT", "--q", "1,2"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("q: expected length 12, got length 2"));
    let out = bin().args(["demo", "--steps", "x"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
}
