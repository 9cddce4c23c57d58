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

fn example(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../examples/arm")
        .join(name)
}

fn localize(input: &std::path::Path, extra: &[&str]) -> std::process::Output {
    bin()
        .arg("localize")
        .arg(input)
        .arg("--urdf")
        .arg(example("arm.urdf"))
        .args(["--link", "fore", "--contact-topic", "/contact"])
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn localize_writes_a_csv_row_per_step_and_an_mcap() {
    let dir = std::env::temp_dir().join(format!("velcontact-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (csv, mcap) = (dir.join("out.csv"), dir.join("out.mcap"));
    let out = localize(
        &example("arm.mcap"),
        &["--csv", csv.to_str().unwrap(), "-o", mcap.to_str().unwrap()],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "t,link,in_contact,x,y,z,wx,wy,wz,n_candidates,flag,p,alt_x,alt_y,alt_z,alt_p"
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 500, "one row per joint state");
    let estimates = rows.iter().filter(|r| r[3] != "nan").count();
    assert!(estimates > 250, "{estimates}");
    // Outside contact: NaN.
    assert!(rows.iter().filter(|r| r[2] == "0").all(|r| r[3] == "nan"));
    assert!(std::fs::metadata(&mcap).unwrap().len() > 100);
    assert!(!dir.join("out.csv.tmp").exists());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn localize_reports_truncated_empty_and_mismatched_input() {
    let dir = std::env::temp_dir().join(format!("velcontact-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bytes = std::fs::read(example("arm.mcap")).unwrap();
    // Truncated: what could be read, and exit code 3.
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let csv = dir.join("cut.csv");
    let out = localize(&cut, &["--csv", csv.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(err.contains("cut.mcap") && err.contains("skipped"), "{err}");
    assert!(std::fs::read_to_string(&csv).unwrap().lines().count() > 10);
    // Empty file: an error naming it.
    let empty = dir.join("empty.mcap");
    std::fs::write(&empty, b"").unwrap();
    let out = localize(&empty, &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("empty.mcap") && err.contains("empty file"),
        "{err}"
    );
    // Garbage: not an MCAP.
    let junk = dir.join("junk.mcap");
    std::fs::write(&junk, b"not an mcap file at all").unwrap();
    let out = localize(&junk, &[]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("junk.mcap"));
    // A wrong joint topic: the error lists what the log has.
    let out = localize(&example("arm.mcap"), &["--joint-topic", "/nope"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("/nope") && err.contains("/joint_states"),
        "{err}"
    );
    // A URDF with a joint the log lacks: the error names it.
    let urdf = std::fs::read_to_string(example("arm.urdf"))
        .unwrap()
        .replace("elbow", "knee");
    let bad = dir.join("renamed.urdf");
    std::fs::write(&bad, urdf).unwrap();
    let out = bin()
        .arg("localize")
        .arg(example("arm.mcap"))
        .arg("--urdf")
        .arg(&bad)
        .args(["--link", "fore"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("\"knee\""), "{err}");
    // Bad arguments: exit code 2.
    let out = localize(&example("arm.mcap"), &["--window", "5:1"]);
    assert_eq!(out.status.code(), Some(2));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn info_lists_topics_and_joints() {
    let out = bin().arg("info").arg(example("arm.mcap")).output().unwrap();
    let s = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success());
    assert!(
        s.contains("sensor_msgs/msg/JointState") && s.contains("shoulder, elbow, gripper"),
        "{s}"
    );
}

#[test]
fn config_file_several_inputs_in_parallel_and_the_position_method() {
    let dir = std::env::temp_dir().join(format!("velcontact-cfg-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::copy(example("arm.urdf"), dir.join("arm.urdf")).unwrap();
    for n in ["a", "b"] {
        std::fs::copy(example("arm.mcap"), dir.join(format!("{n}.mcap"))).unwrap();
    }
    // Two links at once from the config; the URDF path is relative to it.
    std::fs::write(
        dir.join("run.toml"),
        "urdf = \"arm.urdf\"\ncontact_topic = \"/contact\"\nmethod = \"position\"\n\
         [[link]]\nname = \"fore\"\nspacing = 0.002\n[[link]]\nname = \"upper\"\n",
    )
    .unwrap();
    let out = bin()
        .arg("localize")
        .args([dir.join("a.mcap"), dir.join("b.mcap")])
        .arg("--config")
        .arg(dir.join("run.toml"))
        .arg("--csv")
        .arg(dir.join("{stem}.csv"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let a = std::fs::read_to_string(dir.join("a.csv")).unwrap();
    let b = std::fs::read_to_string(dir.join("b.csv")).unwrap();
    assert_eq!(a, b, "same input, same output, whichever worker ran it");
    // One row per step and link.
    assert_eq!(a.lines().count(), 1 + 2 * 500);
    let fore: Vec<&str> = a.lines().filter(|l| l.contains(",fore,1,")).collect();
    let with_estimate = fore.iter().filter(|l| !l.contains(",nan,")).count();
    assert!(with_estimate > 250, "{with_estimate}");
    // The position method's estimates (finite motion over one step) agree
    // with the velocity method's to well under a millimetre on most steps.
    let vel = localize(&example("arm.mcap"), &[]);
    let vel = String::from_utf8_lossy(&vel.stdout).into_owned();
    let parse = |l: &str| -> Option<(String, f64)> {
        let f: Vec<&str> = l.split(',').collect();
        (f[1] == "fore" && f[3] != "nan").then(|| (f[0].to_string(), f[3].parse().unwrap()))
    };
    let v: std::collections::BTreeMap<String, f64> =
        vel.lines().skip(1).filter_map(parse).collect();
    let close = a
        .lines()
        .skip(1)
        .filter_map(parse)
        .filter(|(t, x)| v.get(t).is_some_and(|y| (x - y).abs() < 5e-4))
        .count();
    assert!(close > 200, "{close}");
    // A bad config key is an error naming it.
    std::fs::write(dir.join("bad.toml"), "urdf = \"arm.urdf\"\nlinks = 3\n").unwrap();
    let out = bin()
        .arg("localize")
        .arg(dir.join("a.mcap"))
        .arg("--config")
        .arg(dir.join("bad.toml"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("bad.toml") && err.contains("links"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_urdf_whose_collision_mesh_is_missing_is_a_clear_error() {
    let dir = std::env::temp_dir().join(format!("velcontact-mesh-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let urdf = std::fs::read_to_string(example("arm.urdf"))
        .unwrap()
        .replacen(
            "<geometry><box size=\"0.2 0.02 0.02\"/></geometry>",
            "<geometry><mesh filename=\"meshes/fore_link.stl\"/></geometry>",
            1,
        );
    assert!(urdf.contains("fore_link.stl"));
    std::fs::write(dir.join("arm.urdf"), urdf).unwrap();
    let out = bin()
        .arg("localize")
        .arg(example("arm.mcap"))
        .arg("--urdf")
        .arg(dir.join("arm.urdf"))
        .args(["--link", "fore"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("fore_link.stl") && err.contains("fore"),
        "{err}"
    );
    assert!(out.stdout.is_empty(), "no half output on standard output");
    std::fs::remove_dir_all(&dir).ok();
}

/// A contact topic of another type is an error that names the topic, the
/// type expected and the type found (it used to be decoded from each
/// payload's first byte, and the run ended with no contacts and exit 0).
#[test]
fn localize_checks_the_type_of_every_topic_it_decodes() {
    let out = bin()
        .arg("localize")
        .arg(example("arm.mcap"))
        .arg("--urdf")
        .arg(example("arm.urdf"))
        .args(["--link", "fore", "--contact-topic", "/joint_states"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("'/joint_states'")
            && err.contains("expected std_msgs/msg/Bool")
            && err.contains("found sensor_msgs/msg/JointState"),
        "{err}"
    );
}

#[test]
fn usage_mistakes_exit_2_before_any_output() {
    let log = example("arm.mcap");
    let urdf = example("arm.urdf");
    let cases: [&[&str]; 4] = [
        &["--urdf", urdf.to_str().unwrap()],
        &["--link", "fore"],
        &[
            "--urdf",
            urdf.to_str().unwrap(),
            "--link",
            "fore",
            "--link",
            "fore",
        ],
        &[
            "--urdf",
            urdf.to_str().unwrap(),
            "--link",
            "fore",
            "--floating-base",
        ],
    ];
    for extra in cases {
        let out = bin()
            .arg("localize")
            .arg(&log)
            .args(extra)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{extra:?}");
        assert!(
            out.stdout.is_empty(),
            "{extra:?}: nothing printed before the error"
        );
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains("--urdf") || err.contains("--link") || err.contains("--floating-base"),
            "{err}"
        );
    }
}

#[test]
fn an_absurd_spacing_is_an_error_not_an_abort() {
    let out = localize(&example("arm.mcap"), &["--spacing", "1e-6"]);
    assert_eq!(out.status.code(), Some(1), "no abort (134)");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("spacing 0.000001") && err.contains("samples would need"),
        "{err}"
    );
    assert!(out.stdout.is_empty());
}
