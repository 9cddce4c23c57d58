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
    // From a folder far from the source tree: the demo carries its files,
    // as a `cargo install`ed binary must.
    let out = bin()
        .args(["demo", "--steps", "100"])
        .current_dir(std::env::temp_dir())
        .output()
        .unwrap();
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
    assert!(
        stdout.contains("the bundled example log examples/arm/arm.mcap")
            && stdout.contains("ok: the contacts in the example log agree with MuJoCo's"),
        "{stdout}"
    );
    // The errors the table shows are explained: the impacts, marked.
    assert!(
        stdout.contains("(impact)") && stdout.contains("ms of one of the 3 impacts"),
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
    let stderr = String::from_utf8_lossy(&out.stderr);
    // The fixture's meshes are not shipped: the summary is printed, the
    // meshes are listed as unusable, and the exit code says so.
    assert_eq!(out.status.code(), Some(3), "{stdout}{stderr}");
    assert!(
        stderr.contains("17 of 17 collision meshes cannot be loaded")
            && stderr.contains("solo_foot.stl"),
        "{stderr}"
    );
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
    // A pipe (a log is read twice): an error that says to save it first.
    let out = bin()
        .args(["localize", "/dev/stdin", "--urdf"])
        .arg(example("arm.urdf"))
        .args(["--link", "fore"])
        .stdin(std::process::Stdio::piped())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("/dev/stdin") && err.contains("save it to a file"),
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
    // What detection the log allows: its efforts (none here) and its
    // Bool topics, with the flag that uses them.
    assert!(s.contains("efforts: none"), "{s}");
    assert!(
        s.contains(
            "contact flags: /contact (std_msgs/msg/Bool; use with --contact-topic /contact)"
        ),
        "{s}"
    );
}

/// The native binary cannot run the fleet (Ray is Python): its help says
/// how to install and run it, and exits 0; a run exits 2 saying the same.
#[test]
fn the_native_fleet_explains_where_it_runs() {
    let out = bin().args(["fleet", "--help"]).output().unwrap();
    let s = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{s}");
    assert!(
        s.contains("pip install '.[ray]'") && s.contains("python -m velcontact.fleet"),
        "{s}"
    );
    let out = bin().args(["fleet", "logs/*.mcap"]).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("pip install '.[ray]'"), "{err}");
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
    // `inspect` loads every mesh too: a URDF it passes gives every link a
    // surface.
    let out = bin()
        .arg("inspect")
        .arg(dir.join("arm.urdf"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(
        err.contains("1 of 1 collision meshes")
            && err.contains("link 'fore'")
            && err.contains("fore_link.stl"),
        "{err}"
    );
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

mod common;

/// The CSV of `input` written to standard output.
fn csv_of(input: &std::path::Path) -> (i32, String, String) {
    let out = localize(input, &[]);
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn messages_out_of_order_are_sorted_by_stamp_not_dropped() {
    let dir = std::env::temp_dir().join(format!("velcontact-order-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (channels, messages) = common::read(&example("arm.mcap"));
    let (code, reference, _) = csv_of(&example("arm.mcap"));
    assert_eq!(code, 0);
    // Shuffled (a fixed permutation) and reversed file order, as several
    // publishers or a bag recorded on another clock give.
    let mut shuffled = messages.clone();
    let n = shuffled.len();
    for i in (1..n).rev() {
        shuffled.swap(i, (i * 7919 + 13) % (i + 1));
    }
    let mut reversed = messages.clone();
    reversed.reverse();
    for (label, msgs) in [("shuffled", &shuffled), ("reversed", &reversed)] {
        let path = dir.join(format!("{label}.mcap"));
        common::write(&path, &channels, msgs);
        let (code, csv, err) = csv_of(&path);
        assert_eq!(code, 0, "{label}: {err}");
        assert_eq!(csv, reference, "{label}: the same rows as the log in order");
    }
    // A true duplicate (the same joint state twice) is the only loss.
    let mut dup = messages.clone();
    let k = dup.iter().position(|m| m.topic == "/joint_states").unwrap();
    dup.insert(k + 1, dup[k].clone());
    let path = dir.join("dup.mcap");
    common::write(&path, &channels, &dup);
    let (code, csv, err) = csv_of(&path);
    assert_eq!(code, 3, "{err}");
    assert_eq!(csv, reference);
    assert!(
        err.contains("1 skipped") && err.contains("duplicate stamp"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn when_nothing_survives_the_error_says_why() {
    let dir = std::env::temp_dir().join(format!("velcontact-why-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (channels, messages) = common::read(&example("arm.mcap"));
    // Every joint state with a velocity array one short of its names.
    let bad: Vec<common::Message> = messages
        .iter()
        .map(|m| {
            let mut m = m.clone();
            if m.topic == "/joint_states" {
                m.data = drop_last_velocity(&m.data);
            }
            m
        })
        .collect();
    let path = dir.join("short.mcap");
    common::write(&path, &channels, &bad);
    let (code, _, err) = csv_of(&path);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("no usable messages")
            && err.contains("500 x array lengths differ from the names")
            && err.contains("topic /joint_states, message "),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// A JointState CDR payload with its velocity array one element shorter
/// than its names: decoded with the crate's own decoder, re-encoded here.
fn drop_last_velocity(data: &[u8]) -> Vec<u8> {
    let mut js = velcontact_cli::commands::log::JointState::default();
    velcontact_cli::commands::log::decode_joint_state_cdr(data, &mut js).unwrap();
    let v = &js.velocity[..js.velocity.len() - 1];
    common::encode_joint_state(js.stamp_ns, &js.name, &js.position, v)
}

/// An ASCII STL of an axis-aligned box from `lo` to `hi`.
fn box_stl(lo: [f64; 3], hi: [f64; 3]) -> String {
    let c = |i: usize| [lo[0], hi[0]][i & 1];
    let d = |i: usize| [lo[1], hi[1]][(i >> 1) & 1];
    let e = |i: usize| [lo[2], hi[2]][(i >> 2) & 1];
    let v = |i: usize| format!("vertex {} {} {}", c(i), d(i), e(i));
    // Twelve triangles, outward (counter-clockwise seen from outside).
    let faces = [
        [0, 2, 1],
        [1, 2, 3],
        [4, 5, 6],
        [5, 7, 6],
        [0, 1, 4],
        [1, 5, 4],
        [2, 6, 3],
        [3, 6, 7],
        [0, 4, 2],
        [2, 4, 6],
        [1, 3, 5],
        [3, 7, 5],
    ];
    let mut s = String::from("solid box\n");
    for f in faces {
        s += &format!(
            "facet normal 0 0 0\nouter loop\n{}\n{}\n{}\nendloop\nendfacet\n",
            v(f[0]),
            v(f[1]),
            v(f[2])
        );
    }
    s + "endsolid box\n"
}

#[test]
fn package_paths_come_from_package_dir_and_the_config() {
    let dir = std::env::temp_dir().join(format!("velcontact-pkg-{}", std::process::id()));
    let meshes = dir.join("share").join("armpkg").join("meshes");
    std::fs::create_dir_all(&meshes).unwrap();
    std::fs::write(
        meshes.join("fore.stl"),
        box_stl([0.0, -0.01, -0.01], [0.2, 0.01, 0.01]),
    )
    .unwrap();
    let urdf = std::fs::read_to_string(example("arm.urdf"))
        .unwrap()
        .replacen(
            "<geometry><box size=\"0.2 0.02 0.02\"/></geometry>",
            "<geometry><mesh filename=\"package://armpkg/meshes/fore.stl\"/></geometry>",
            1,
        );
    std::fs::write(dir.join("arm.urdf"), &urdf).unwrap();
    // The command with `extra` arguments, and `AMENT_PREFIX_PATH` if given
    // (no package path from the environment otherwise).
    let run_with = |extra: &[&str], ament: Option<String>| {
        let mut cmd = bin();
        cmd.arg("localize")
            .arg(example("arm.mcap"))
            .args(["--link", "fore", "--contact-topic", "/contact"])
            .args(extra)
            .env_remove("ROS_PACKAGE_PATH")
            .env_remove("VELCONTACT_PACKAGE_PATH")
            .env_remove("AMENT_PREFIX_PATH");
        if let Some(a) = ament {
            cmd.env("AMENT_PREFIX_PATH", a);
        }
        cmd.output().unwrap()
    };
    let run = |extra: &[&str]| run_with(extra, None);
    let urdf_arg = dir.join("arm.urdf");
    let u = urdf_arg.to_str().unwrap();
    let out = run(&["--urdf", u]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("armpkg") && err.contains("--package-dir"),
        "{err}"
    );
    let share = dir.join("share");
    let out = run(&["--urdf", u, "--package-dir", share.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // The same from the config, relative to it.
    std::fs::write(
        dir.join("run.toml"),
        "urdf = \"arm.urdf\"\npackage_dirs = [\"share\"]\n",
    )
    .unwrap();
    let cfg = dir.join("run.toml");
    let out = run(&["--config", cfg.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // ROS 2's install prefixes: `<prefix>/share/<package>`.
    let out = run_with(
        &["--urdf", u],
        Some(format!("/nonexistent:{}", dir.display())),
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // A URDF inside its own package finds the package's meshes unaided.
    let in_pkg = dir.join("share").join("armpkg").join("urdf");
    std::fs::create_dir_all(&in_pkg).unwrap();
    std::fs::write(in_pkg.join("arm.urdf"), &urdf).unwrap();
    let u2 = in_pkg.join("arm.urdf");
    let out = run(&["--urdf", u2.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_window_outside_the_log_is_reported() {
    let out = localize(&example("arm.mcap"), &["--window", "50:60"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(
        err.contains("--window 50:60 s holds no joint state"),
        "{err}"
    );
}

#[test]
fn the_summary_says_why_a_logged_joint_is_not_read() {
    let urdf =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures/mimic_gripper.urdf");
    let model = velcontact_core::model::Model::from_urdf_file(&urdf, &Default::default()).unwrap();
    let names: Vec<String> = ["finger_2", "elbow_mount", "gripper"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    assert_eq!(
        velcontact_cli::pipeline::unused_joint_notes(&model, &names),
        [
            "finger_2 (mimic: its position computed from finger_1, its effort added to finger_1's)",
            "elbow_mount (a fixed joint of the model)",
            "gripper (not in the model)",
        ]
    );
}
