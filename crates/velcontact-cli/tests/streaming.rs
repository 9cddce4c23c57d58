//! The streaming path (`pipeline::file::process`: a survey, then the steps
//! in stamp order through bounded buffers) against the in-memory one
//! (`process_in_memory`: the whole series decoded, sorted, interpolated):
//! every row of every method the same to the bit, with the same skipped
//! messages, on the bundled log and on logs rewritten from it to be long,
//! out of order, with duplicates, without velocities, and with a floating
//! base whose samples come at their own rate and times.

mod common;

use std::path::{Path, PathBuf};

use common::{Message, example, read, shift_joint_state_seconds, write};
use velcontact_cli::commands::localize::parse_args;
use velcontact_cli::pipeline::file::{Emit, process, process_in_memory};
use velcontact_cli::pipeline::{Settings, prepare};

/// Every row a run gives, printed with `{:?}` (which writes each float's
/// shortest round-trip form, so equal text is equal bits), and its
/// outcome.
fn rows(path: &Path, argv: &[&str], streamed: bool) -> (Vec<String>, String) {
    let args =
        parse_args(std::iter::once(path.to_str().unwrap()).chain(argv.iter().copied())).unwrap();
    let s = Settings::resolve(&args).unwrap();
    let p = prepare(&s).unwrap();
    let mut out = Vec::new();
    let emit = |e: Emit<'_>| {
        out.push(match e {
            Emit::Track(row, pose, cands) => format!(
                "{row:?} {pose:?} {:?} {:?}",
                cands.points().collect::<Vec<_>>(),
                cands.normal_velocity().collect::<Vec<_>>()
            ),
            Emit::Estimate(t, input, c) => format!("{t} {input:?} {c:?}"),
        });
        Ok(())
    };
    let o = if streamed {
        process(&s, &p, path, None, emit)
    } else {
        process_in_memory(&s, &p, path, None, emit)
    };
    let summary = match o {
        Ok(o) => format!(
            "ok: {} steps, {} estimates, {} in contact, skipped {:?}, extra {:?}, notes {:?}",
            o.steps, o.estimates, o.in_contact, o.skipped, o.extra_names, o.notes
        ),
        Err(e) => format!("error: {e:#}"),
    };
    (out, summary)
}

/// Asserts the two paths agree on `path` with `argv`; returns the rows.
fn same(path: &Path, argv: &[&str]) -> Vec<String> {
    let (a, sa) = rows(path, argv, true);
    let (b, sb) = rows(path, argv, false);
    assert_eq!(sa, sb, "{} {argv:?}: outcomes", path.display());
    assert_eq!(a.len(), b.len(), "{} {argv:?}: row counts", path.display());
    for (k, (x, y)) in a.iter().zip(&b).enumerate() {
        assert_eq!(x, y, "{} {argv:?}: row {k}", path.display());
    }
    a
}

/// The bundled link with the contact topic: the tracker (the default for
/// its planar motion), and the particle filter.
const TRACKER: &[&str] = &["--link", "fore", "--contact-topic", "/contact"];
const PARTICLE: &[&str] = &[
    "--link",
    "fore",
    "--contact-topic",
    "/contact",
    "--filter",
    "particle",
];

fn dir(label: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("velcontact-stream-{label}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn arm() -> Vec<String> {
    vec![
        "--urdf".into(),
        example("arm.urdf").to_str().unwrap().to_string(),
    ]
}

/// `argv` after the arm's URDF.
fn with_arm<'a>(urdf: &'a [String], extra: &[&'a str]) -> Vec<&'a str> {
    urdf.iter()
        .map(String::as_str)
        .chain(extra.iter().copied())
        .collect()
}

/// The bundled log's messages cycled `n` times, each cycle `period_s`
/// seconds after the one before (stamps and log times moved).
fn cycled(messages: &[Message], n: usize, period_s: i32) -> Vec<Message> {
    let mut out = Vec::with_capacity(messages.len() * n);
    for c in 0..n {
        for m in messages {
            let mut m = m.clone();
            let ds = period_s * c as i32;
            m.log_time += ds as u64 * 1_000_000_000;
            if m.topic == "/joint_states" {
                shift_joint_state_seconds(&mut m.data, ds);
            }
            out.push(m);
        }
    }
    out
}

/// A fixed pseudo-random sequence (a linear congruential generator).
struct Lcg(u64);

impl Lcg {
    fn next(&mut self, n: usize) -> usize {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 33) % n as u64) as usize
    }
}

#[test]
fn the_bundled_log_streams_as_it_decodes_in_memory() {
    let urdf = arm();
    let log = example("arm.mcap");
    for extra in [
        TRACKER,
        PARTICLE,
        &[
            "--link",
            "fore",
            "--link",
            "upper",
            "--contact-topic",
            "/contact",
            "--method",
            "position",
        ],
        &["--link", "fore", "--contact-topic", "/contact", "--sampled"],
        &["--link", "fore", "--window", "0.2:0.5", "--window", "7:8"],
        &["--link", "auto", "--detect", "always"],
        &["--link", "auto", "--contact-topic", "/contact"],
    ] {
        let rows = same(&log, &with_arm(&urdf, extra));
        assert!(rows.len() >= 500, "{extra:?}: {} rows", rows.len());
    }
}

#[test]
fn a_long_log_out_of_order_with_duplicates_streams_as_in_memory() {
    let d = dir("order");
    let (channels, messages) = read(&example("arm.mcap"));
    let urdf = arm();
    // Thirty cycles: 15,000 steps over many batches and contacts.
    let long = cycled(&messages, 30, 1);
    let path = d.join("long.mcap");
    write(&path, &channels, &long);
    let tracker = same(&path, &with_arm(&urdf, TRACKER));
    assert_eq!(tracker.len(), 15_000);
    // Out of order: messages moved up to 40 places (as publishers on
    // several threads give), a few moved hundreds, and repeats.
    let mut rng = Lcg(7);
    let mut shuffled = cycled(&messages, 3, 1);
    let n = shuffled.len();
    for i in 0..n {
        let j = (i + rng.next(40)).min(n - 1);
        shuffled.swap(i, j);
    }
    for _ in 0..5 {
        let (i, j) = (rng.next(n), rng.next(n));
        let m = shuffled.remove(i);
        shuffled.insert(j, m);
    }
    for _ in 0..4 {
        let i = rng.next(n);
        let m = shuffled[i].clone();
        shuffled.insert((i + rng.next(30)).min(shuffled.len()), m);
    }
    let path = d.join("shuffled.mcap");
    write(&path, &channels, &shuffled);
    for extra in [
        TRACKER,
        PARTICLE,
        &["--link", "auto", "--contact-topic", "/contact"],
    ] {
        same(&path, &with_arm(&urdf, extra));
    }
    let (_, summary) = rows(&path, &with_arm(&urdf, TRACKER), true);
    assert!(summary.contains("duplicate stamp"), "{summary}");
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn joint_states_without_velocities_stream_as_in_memory() {
    let d = dir("novel");
    let (channels, messages) = read(&example("arm.mcap"));
    let urdf = arm();
    let strip = |m: &Message| {
        let mut m = m.clone();
        if m.topic == "/joint_states" {
            let mut js = velcontact_cli::commands::log::JointState::default();
            velcontact_cli::commands::log::decode_joint_state_cdr(&m.data, &mut js).unwrap();
            m.data = common::encode_joint_state(js.stamp_ns, &js.name, &js.position, &[]);
        }
        m
    };
    // All without velocities, and only one without (then every step is
    // differentiated, as in memory).
    let none: Vec<Message> = cycled(&messages, 2, 1).iter().map(strip).collect();
    let mut one = cycled(&messages, 2, 1);
    let k = one
        .iter()
        .rposition(|m| m.topic == "/joint_states")
        .unwrap();
    one[k] = strip(&one[k]);
    for (label, msgs) in [("none", none), ("one", one)] {
        let path = d.join(format!("{label}.mcap"));
        write(&path, &channels, &msgs);
        same(&path, &with_arm(&urdf, TRACKER));
        same(
            &path,
            &with_arm(
                &urdf,
                &[
                    "--link",
                    "fore",
                    "--contact-topic",
                    "/contact",
                    "--method",
                    "position",
                ],
            ),
        );
    }
    // A single joint state without velocities is an error on both paths.
    let single: Vec<Message> = messages
        .iter()
        .filter(|m| m.topic != "/joint_states")
        .cloned()
        .chain(
            messages
                .iter()
                .filter(|m| m.topic == "/joint_states")
                .take(1)
                .map(strip),
        )
        .collect();
    let path = d.join("single.mcap");
    write(&path, &channels, &single);
    let (_, summary) = rows(&path, &with_arm(&urdf, &["--link", "fore"]), true);
    assert!(summary.contains("one usable joint state"), "{summary}");
    same(&path, &with_arm(&urdf, &["--link", "fore"]));
    std::fs::remove_dir_all(&d).ok();
}

/// A JSON `nav_msgs/msg/Odometry` (or, `pose_only`, a
/// `geometry_msgs/msg/PoseStamped`) of a base that drifts and turns.
fn base_message(t_ns: i64, pose_only: bool) -> Vec<u8> {
    let s = t_ns as f64 * 1e-9;
    let (x, y, z) = (0.3 * s, 0.1 * (2.0 * s).sin(), 0.05 * s);
    let yaw = 0.4 * s;
    let (qz, qw) = ((yaw / 2.0).sin(), (yaw / 2.0).cos());
    let stamp = format!(
        r#"{{"stamp":{{"sec":{},"nanosec":{}}},"frame_id":"world"}}"#,
        t_ns.div_euclid(1_000_000_000),
        t_ns.rem_euclid(1_000_000_000)
    );
    let pose = format!(
        r#"{{"position":{{"x":{x},"y":{y},"z":{z}}},"orientation":{{"x":0.0,"y":0.0,"z":{qz},"w":{qw}}}}}"#
    );
    if pose_only {
        return format!(r#"{{"header":{stamp},"pose":{pose}}}"#).into_bytes();
    }
    let twist = format!(
        r#"{{"linear":{{"x":{},"y":{},"z":0.05}},"angular":{{"x":0.0,"y":0.0,"z":0.4}}}}"#,
        0.3 * yaw.cos(),
        -0.3 * yaw.sin()
    );
    format!(
        r#"{{"header":{stamp},"child_frame_id":"base","pose":{{"pose":{pose}}},"twist":{{"twist":{twist}}}}}"#
    )
    .into_bytes()
}

#[test]
fn a_floating_base_streams_as_in_memory() {
    let d = dir("base");
    let (mut channels, messages) = read(&example("arm.mcap"));
    let urdf = arm();
    let msgs = cycled(&messages, 2, 1);
    let t0 = msgs.iter().map(|m| m.log_time).min().unwrap() as i64;
    for (topic, schema, pose_only) in [
        ("/odom", "nav_msgs/msg/Odometry", false),
        ("/base_pose", "geometry_msgs/msg/PoseStamped", true),
    ] {
        channels.push((
            topic.into(),
            schema.into(),
            "jsonschema".into(),
            b"{}".to_vec(),
            "json".into(),
        ));
        let mut all = msgs.clone();
        // Every 3 ms, offset 0.7 ms, from 0.1 s after the start to 0.2 s
        // before the end (steps outside are skipped); in file order a few
        // samples late.
        let mut base = Vec::new();
        let mut t = t0 + 100_700_000;
        while t < t0 + 1_800_000_000 {
            base.push(Message {
                topic: topic.into(),
                log_time: t as u64,
                data: base_message(t, pose_only),
            });
            t += 3_000_000;
        }
        for i in (0..base.len().saturating_sub(3)).step_by(7) {
            base.swap(i, i + 3);
        }
        // Interleaved by log time, the swapped ones out of place.
        let mut k = 0;
        for b in base {
            while k < all.len() && all[k].log_time < b.log_time {
                k += 1;
            }
            all.insert(k, b);
        }
        let path = d.join(format!("{}.mcap", &topic[1..]));
        write(&path, &channels, &all);
        let flag = if pose_only {
            "--base-pose-topic"
        } else {
            "--base-odom-topic"
        };
        let base = ["--floating-base", flag, topic];
        let auto = ["--link", "auto", "--contact-topic", "/contact"];
        for method in [TRACKER, PARTICLE, &auto[..]] {
            let extra: Vec<&str> = method.iter().chain(&base).copied().collect();
            let rows = same(&path, &with_arm(&urdf, &extra));
            assert!(!rows.is_empty());
        }
        let (_, summary) = rows(
            &path,
            &with_arm(&urdf, &["--link", "fore", "--floating-base", flag, topic]),
            true,
        );
        assert!(
            summary.contains("outside the time range of the base"),
            "{summary}"
        );
        channels.pop();
    }
    std::fs::remove_dir_all(&d).ok();
}

/// The most joint states the stream held at once over `path`.
fn peak_held(path: &Path, argv: &[&str]) -> usize {
    use velcontact_cli::pipeline::ModelJoints;
    use velcontact_cli::pipeline::steps::StepSource;
    use velcontact_cli::pipeline::stream::{StreamSteps, survey};
    let args =
        parse_args(std::iter::once(path.to_str().unwrap()).chain(argv.iter().copied())).unwrap();
    let s = Settings::resolve(&args).unwrap();
    let p = prepare(&s).unwrap();
    let name = path.display().to_string();
    let joints = ModelJoints::of(&p.model);
    let sv = survey(path, &name, &s, &joints).unwrap();
    let mut steps = StreamSteps::new(path, &name, &s, &joints, sv);
    let mut n = 0usize;
    steps
        .run(&mut |_| {
            n += 1;
            Ok(())
        })
        .unwrap();
    assert!(n > 0);
    steps.peak_held()
}

#[test]
fn streams_that_go_quiet_do_not_hold_the_log() {
    let d = dir("quiet");
    let (mut channels, messages) = read(&example("arm.mcap"));
    let urdf = arm();
    // Contact flags published only when they change (a latched topic),
    // over 10,000 steps; in memory they are the same flags.
    let mut last = None;
    let latched: Vec<Message> = cycled(&messages, 20, 1)
        .into_iter()
        .filter(|m| {
            if m.topic != "/contact" {
                return true;
            }
            let changed = last != Some(m.data.clone());
            last = Some(m.data.clone());
            changed
        })
        .collect();
    let flags = latched.iter().filter(|m| m.topic == "/contact").count();
    assert!(flags < 1000, "{flags} flags");
    let path = d.join("latched.mcap");
    write(&path, &channels, &latched);
    let argv = with_arm(&urdf, TRACKER);
    same(&path, &argv);
    let held = peak_held(&path, &argv);
    assert!(held < 10, "{held} joint states held at once");
    // A base whose odometry stops at a third of the log: the steps after
    // it are outside the base samples at once, not held to the end.
    channels.push((
        "/odom".into(),
        "nav_msgs/msg/Odometry".into(),
        "jsonschema".into(),
        b"{}".to_vec(),
        "json".into(),
    ));
    let mut all = cycled(&messages, 6, 1);
    let t0 = all.iter().map(|m| m.log_time).min().unwrap();
    let mut odom: Vec<Message> = (0..1000)
        .map(|k| {
            let t = t0 + 2_000_000 * k;
            Message {
                topic: "/odom".into(),
                log_time: t,
                data: base_message(t as i64, false),
            }
        })
        .collect();
    all.append(&mut odom);
    all.sort_by_key(|m| m.log_time);
    let path = d.join("stops.mcap");
    write(&path, &channels, &all);
    let argv = with_arm(
        &urdf,
        &[
            "--link",
            "fore",
            "--contact-topic",
            "/contact",
            "--floating-base",
            "--base-odom-topic",
            "/odom",
        ],
    );
    same(&path, &argv);
    let held = peak_held(&path, &argv);
    assert!(held < 10, "{held} joint states held at once");
    std::fs::remove_dir_all(&d).ok();
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(24))]

    /// Any reordering within a window, repeats, dropped flags and a file
    /// cut anywhere: the stream gives what the series in memory gives
    /// (rows, skipped messages, or the same error).
    #[test]
    fn any_disorder_streams_as_in_memory(
        seed in 0u64..u64::MAX,
        window in 1usize..300,
        repeats in 0usize..6,
        drop_flags in 0usize..40,
        cut in proptest::option::of(0.3f64..1.0),
        particle in proptest::bool::ANY,
    ) {
        let d = dir(&format!("prop-{seed}"));
        let (channels, messages) = read(&example("arm.mcap"));
        let mut rng = Lcg(seed);
        let mut msgs = messages.clone();
        let n = msgs.len();
        for i in 0..n {
            let j = (i + rng.next(window)).min(n - 1);
            msgs.swap(i, j);
        }
        for _ in 0..repeats {
            let i = rng.next(msgs.len());
            let m = msgs[i].clone();
            msgs.insert((i + rng.next(window)).min(msgs.len()), m);
        }
        for _ in 0..drop_flags {
            if let Some(i) = (0..8).map(|_| rng.next(msgs.len())).find(|&i| msgs[i].topic == "/contact") {
                msgs.remove(i);
            }
        }
        let path = d.join("prop.mcap");
        write(&path, &channels, &msgs);
        if let Some(c) = cut {
            let bytes = std::fs::read(&path).unwrap();
            std::fs::write(&path, &bytes[..(bytes.len() as f64 * c) as usize]).unwrap();
        }
        let urdf = arm();
        let mut extra = vec!["--link", "fore", "--contact-topic", "/contact"];
        if particle {
            extra.extend(["--filter", "particle"]);
        }
        same(&path, &with_arm(&urdf, &extra));
        std::fs::remove_dir_all(&d).ok();
    }
}
