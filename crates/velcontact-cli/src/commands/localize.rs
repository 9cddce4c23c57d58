//! `velcontact localize`: contacts in MCAP robot logs, from joint states
//! (and, for a floating base, its odometry).
//!
//! Per joint-state step and link: the link's body twist from kinematics
//! (eq. 5), Algorithm 1's candidate set with eq. 9 at first contact, a
//! contact tracker (or the particle filter of Sec. VI-B), then one CSV row
//! and, with `-o`, MCAP messages that Foxglove and ROS tools open.

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use nalgebra::{Isometry3, Point3, Vector3};
use rayon::prelude::*;
use serde::Deserialize;
use velcontact_core::filter::FilterOptions;
use velcontact_core::geometry::{SamplingOptions, Surface};
use velcontact_core::kinematics::{Data, link_twist};
use velcontact_core::localize::{
    Candidates, ContactTracker, LocalizerOptions, SpatialLocalizer, TrackFlag, TrackerOptions,
    VelocityLocalizer, finite_motion_twist,
};
use velcontact_core::model::{LinkId, LoadOptions, Model};
use velcontact_core::signal::finite_difference;
use velcontact_core::spatial::Twist;

use super::UsageError;
use super::fixed::Line;
use super::log::{self, BaseSample, Msg, Topics};
use super::outfile::{Target, check_distinct};
use super::output::{McapOut, McapSink};

/// Arguments of `velcontact localize`. Options left out fall back to the
/// `--config` file, then to the defaults shown.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct Args {
    /// MCAP files recorded by ROS 2; each gets its own outputs, and several
    /// run in parallel.
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    /// The robot's URDF.
    #[arg(long)]
    pub urdf: Option<PathBuf>,
    /// A directory that holds ROS packages, for `package://` mesh paths
    /// (repeatable; searched before `VELCONTACT_PACKAGE_PATH` and
    /// `ROS_PACKAGE_PATH`).
    #[arg(long = "package-dir")]
    pub package_dirs: Vec<PathBuf>,
    /// Link whose contact to localize (repeatable).
    #[arg(long = "link")]
    pub links: Vec<String>,
    /// Output MCAP, per link: the estimate as `geometry_msgs/msg/PointStamped`
    /// (link frame) on `/velcontact/<link>/contact`; the candidate set as
    /// `foxglove.PointCloud` on `/velcontact/<link>/candidates`; the estimate
    /// and the link's collision shapes as `foxglove.SceneUpdate` on
    /// `/velcontact/<link>/scene`; the link frames as
    /// `foxglove.FrameTransform` on `/tf_velcontact`. With several inputs
    /// `{stem}` is replaced by each input's file stem (else `-<stem>` is
    /// appended).
    #[arg(short = 'o', long)]
    pub output: Option<PathBuf>,
    /// Output CSV, one row per joint-state step and link (`{stem}` as for
    /// `-o`). Default: standard output.
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Topic of the `sensor_msgs/msg/JointState` messages [default:
    /// /joint_states].
    #[arg(long)]
    pub joint_topic: Option<String>,
    /// The robot has a floating base, whose state comes from
    /// `--base-odom-topic` or `--base-pose-topic` (+ `--base-twist-topic`).
    #[arg(long)]
    pub floating_base: bool,
    /// `nav_msgs/msg/Odometry` of the base (twist in the child frame, as
    /// ROS specifies).
    #[arg(long)]
    pub base_odom_topic: Option<String>,
    /// `geometry_msgs/msg/PoseStamped` of the base.
    #[arg(long)]
    pub base_pose_topic: Option<String>,
    /// `geometry_msgs/msg/TwistStamped` of the base, in the base frame;
    /// without it the twist is differentiated from the poses.
    #[arg(long)]
    pub base_twist_topic: Option<String>,
    /// Topic of `std_msgs/msg/Bool` contact flags.
    #[arg(long)]
    pub contact_topic: Option<String>,
    /// A contact window `START:END` in seconds from the log start
    /// (repeatable). Without windows or a contact topic every step counts as
    /// contact.
    #[arg(long = "window", value_parser = parse_window)]
    pub windows: Vec<(f64, f64)>,
    /// `velocity` (the link twist from joint velocities, eq. 5) or
    /// `position` (the finite motion between consecutive poses, `log(H0^-1
    /// H1) / dt`) [default: velocity].
    #[arg(long, value_parser = ["velocity", "position"])]
    pub method: Option<String>,
    /// `none` (the contact tracker: every zero-set hypothesis scored over
    /// the contact, eq. 9 at impact) or `particle` (the particle filter of
    /// Sec. VI-B) [default: per link, `particle` when its motion is spatial,
    /// `none` when it is planar; the summary says which ran and why].
    #[arg(long, value_parser = ["none", "particle"])]
    pub filter: Option<String>,
    /// Surface sample spacing (m) [default: 0.002].
    #[arg(long)]
    pub spacing: Option<f64>,
    /// Algorithm 1's fixed threshold (m/s); default relative to the motion.
    #[arg(long)]
    pub eps: Option<f64>,
    /// Candidates from the thresholded samples instead of the exact zero
    /// set of the velocity constraint: about 1.5x faster, accurate to about
    /// the sample spacing rather than to the velocity noise.
    #[arg(long)]
    pub sampled: bool,
    /// A TOML file with any of the options above, and `[[link]]` tables
    /// (`name`, optional `spacing`, `eps`) for several links at once.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// More detail on standard error.
    #[arg(short, long)]
    pub verbose: bool,
}

fn parse_window(s: &str) -> std::result::Result<(f64, f64), String> {
    let (a, b) = s
        .split_once(':')
        .ok_or_else(|| format!("'{s}': expected START:END in seconds"))?;
    let p = |x: &str| {
        x.trim()
            .parse::<f64>()
            .map_err(|_| format!("'{x}' in '{s}' is not a number of seconds"))
    };
    let (a, b) = (p(a)?, p(b)?);
    if !(a.is_finite() && b.is_finite() && b > a) {
        return Err(format!("'{s}': expected START < END"));
    }
    Ok((a, b))
}

/// A `[[link]]` table of the config file.
#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
struct LinkConfig {
    name: String,
    spacing: Option<f64>,
    eps: Option<f64>,
}

/// The config file.
#[derive(Deserialize, Debug, Default)]
#[serde(deny_unknown_fields)]
struct Config {
    urdf: Option<PathBuf>,
    #[serde(default)]
    package_dirs: Vec<PathBuf>,
    #[serde(default)]
    link: Vec<LinkConfig>,
    joint_topic: Option<String>,
    floating_base: Option<bool>,
    base_odom_topic: Option<String>,
    base_pose_topic: Option<String>,
    base_twist_topic: Option<String>,
    contact_topic: Option<String>,
    #[serde(default)]
    window: Vec<String>,
    method: Option<String>,
    filter: Option<String>,
    spacing: Option<f64>,
    eps: Option<f64>,
    sampled: Option<bool>,
}

/// Options resolved from the arguments, the config file and the defaults.
#[derive(Clone, Debug)]
pub struct Settings {
    /// The URDF.
    pub urdf: PathBuf,
    /// Directories searched for `package://` paths.
    pub package_dirs: Vec<PathBuf>,
    /// Links with their spacing and threshold.
    pub links: Vec<(String, f64, Option<f64>)>,
    /// Joint-state topic.
    pub joint_topic: String,
    /// Floating base.
    pub floating_base: bool,
    /// Base odometry topic.
    pub base_odom_topic: Option<String>,
    /// Base pose topic.
    pub base_pose_topic: Option<String>,
    /// Base twist topic.
    pub base_twist_topic: Option<String>,
    /// Contact flag topic.
    pub contact_topic: Option<String>,
    /// Contact windows (s from the log start).
    pub windows: Vec<(f64, f64)>,
    /// Position-based rather than velocity-based twists.
    pub position: bool,
    /// The particle filter rather than the tracker, for every link.
    pub particle: bool,
    /// No `--filter` given: each link gets the method its motion calls for
    /// (see [`Prepared::particle`]).
    pub filter_auto: bool,
    /// Thresholded samples rather than the exact zero set.
    pub sampled: bool,
}

impl Settings {
    /// Resolves `args` against their config file.
    pub fn resolve(args: &Args) -> Result<Self> {
        // Every mistake below is in the arguments or the config: exit 2.
        let usage = |m: String| anyhow::Error::new(UsageError(m));
        let cfg: Config = match &args.config {
            Some(p) => {
                let text = std::fs::read_to_string(p)
                    .with_context(|| format!("--config: reading {}", p.display()))?;
                let mut c: Config =
                    toml::from_str(&text).with_context(|| format!("--config {}", p.display()))?;
                // Paths in the config are relative to it.
                if let Some(dir) = p.parent() {
                    if let Some(u) = &c.urdf {
                        if u.is_relative() {
                            c.urdf = Some(dir.join(u));
                        }
                    }
                    for d in &mut c.package_dirs {
                        if d.is_relative() {
                            *d = dir.join(&*d);
                        }
                    }
                }
                c
            }
            None => Config::default(),
        };
        let urdf = args
            .urdf
            .clone()
            .or(cfg.urdf)
            .ok_or_else(|| UsageError("--urdf: needed (or `urdf` in the config)".into()))?;
        let spacing = args.spacing.or(cfg.spacing).unwrap_or(0.002);
        let eps = args.eps.or(cfg.eps);
        let mut links: Vec<(String, f64, Option<f64>)> = args
            .links
            .iter()
            .map(|l| (l.clone(), spacing, eps))
            .collect();
        if links.is_empty() {
            links = cfg
                .link
                .iter()
                .map(|l| (l.name.clone(), l.spacing.unwrap_or(spacing), l.eps.or(eps)))
                .collect();
        }
        if links.is_empty() {
            return Err(usage(
                "--link: at least one link (or `[[link]]` tables in the config)".to_string(),
            ));
        }
        for (i, (name, ..)) in links.iter().enumerate() {
            if links[..i].iter().any(|l| &l.0 == name) {
                return Err(usage(format!(
                    "--link {name}: given twice; each link is localized once"
                )));
            }
        }
        for (name, s, e) in &links {
            if !(*s > 0.0 && s.is_finite()) {
                return Err(usage(format!(
                    "spacing of link '{name}': expected a positive length in m, got {s}"
                )));
            }
            if let Some(e) = e {
                if !(*e > 0.0 && e.is_finite()) {
                    return Err(usage(format!(
                        "eps of link '{name}': expected a positive speed in m/s, got {e}"
                    )));
                }
            }
        }
        let mut windows = args.windows.clone();
        if windows.is_empty() {
            for w in &cfg.window {
                windows.push(parse_window(w).map_err(|e| anyhow::anyhow!("config window: {e}"))?);
            }
        }
        let method = args
            .method
            .clone()
            .or(cfg.method)
            .unwrap_or("velocity".into());
        let filter_given = args.filter.clone().or(cfg.filter);
        let filter_auto = filter_given.is_none();
        let filter = filter_given.unwrap_or("none".into());
        if !["velocity", "position"].contains(&method.as_str()) {
            return Err(usage(format!(
                "method: expected velocity or position, got '{method}'"
            )));
        }
        if !["none", "particle"].contains(&filter.as_str()) {
            return Err(usage(format!(
                "filter: expected none or particle, got '{filter}'"
            )));
        }
        let mut package_dirs = args.package_dirs.clone();
        package_dirs.extend(cfg.package_dirs.iter().cloned());
        let s = Self {
            urdf,
            package_dirs,
            links,
            joint_topic: args
                .joint_topic
                .clone()
                .or(cfg.joint_topic)
                .unwrap_or("/joint_states".into()),
            floating_base: args.floating_base || cfg.floating_base.unwrap_or(false),
            base_odom_topic: args.base_odom_topic.clone().or(cfg.base_odom_topic),
            base_pose_topic: args.base_pose_topic.clone().or(cfg.base_pose_topic),
            base_twist_topic: args.base_twist_topic.clone().or(cfg.base_twist_topic),
            contact_topic: args.contact_topic.clone().or(cfg.contact_topic),
            windows,
            position: method == "position",
            particle: filter == "particle",
            filter_auto,
            sampled: args.sampled || cfg.sampled.unwrap_or(false),
        };
        if s.floating_base && s.base_odom_topic.is_none() && s.base_pose_topic.is_none() {
            return Err(usage(
                "--floating-base: needs --base-odom-topic or --base-pose-topic".to_string(),
            ));
        }
        if !s.floating_base
            && (s.base_odom_topic.is_some()
                || s.base_pose_topic.is_some()
                || s.base_twist_topic.is_some())
        {
            return Err(usage(
                "--base-odom-topic, --base-pose-topic and --base-twist-topic need --floating-base"
                    .to_string(),
            ));
        }
        Ok(s)
    }
}

/// One row of results.
#[derive(Clone, Debug)]
pub struct Row {
    /// Header stamp (ns).
    pub t_ns: i64,
    /// Link index into the settings' links.
    pub link: usize,
    /// Whether the step is in a contact window.
    pub in_contact: bool,
    /// Estimate in the link frame.
    pub local: Option<Vector3<f64>>,
    /// Estimate in the world.
    pub world: Option<Vector3<f64>>,
    /// Candidate samples.
    pub n_candidates: usize,
    /// Tracker flag.
    pub flag: TrackFlag,
    /// The estimate's posterior probability among the tracker's hypotheses
    /// (NaN without one, or from the particle filter).
    pub probability: f64,
    /// The runner-up hypothesis (link frame) with its probability.
    pub alternative: Option<(Vector3<f64>, f64)>,
}

/// The model and the links' localizers, built once and shared by files.
pub struct Prepared {
    /// The robot.
    pub model: Model,
    /// Per link: its id and localizer.
    pub links: Vec<(LinkId, VelocityLocalizer)>,
    /// Per link: whether the particle filter runs on it rather than the
    /// tracker.
    pub particle: Vec<bool>,
    /// Per link: which method runs, and why, for the summary.
    pub choice: Vec<String>,
}

/// Loads the URDF and builds each link's surface.
pub fn prepare(s: &Settings) -> Result<Prepared> {
    let model = Model::from_urdf_file(
        &s.urdf,
        &LoadOptions {
            floating_base: s.floating_base,
            package_dirs: s.package_dirs.clone(),
            ..Default::default()
        },
    )
    .with_context(|| format!("loading {}", s.urdf.display()))?;
    let mut links = Vec::new();
    let (mut particles, mut choice) = (Vec::new(), Vec::new());
    for (name, spacing, eps) in &s.links {
        let id = model
            .link_id(name)
            .with_context(|| format!("--link {name}"))?;
        let surface = Surface::from_link(
            &model,
            id,
            &SamplingOptions {
                spacing: Some(*spacing),
                ..Default::default()
            },
        )
        .with_context(|| format!("surface of link '{name}' ({})", s.urdf.display()))?;
        let opts = LocalizerOptions {
            eps: *eps,
            exact: !s.sampled,
            ..Default::default()
        };
        let plane = surface.motion_plane();
        let (particle, why) = if !s.filter_auto {
            (
                s.particle,
                if s.particle {
                    "--filter particle"
                } else {
                    "--filter none"
                }
                .to_string(),
            )
        } else {
            match plane {
                Some(n) => (
                    false,
                    format!(
                        "its motion is planar (normal {:.3} {:.3} {:.3} in the link frame)",
                        n.x, n.y, n.z
                    ),
                ),
                None => (
                    true,
                    "its motion is spatial, so the velocity constraint leaves curves \
                     that the filter collapses over time"
                        .to_string(),
                ),
            }
        };
        let method = if particle {
            "particle filter"
        } else {
            "contact tracker"
        };
        choice.push(format!("link '{name}': {method}: {why}"));
        particles.push(particle);
        links.push((id, VelocityLocalizer::new(surface, opts)?));
    }
    Ok(Prepared {
        model,
        links,
        particle: particles,
        choice,
    })
}

/// A file's decoded series.
#[derive(Debug, Default)]
pub struct Series {
    /// Header stamps (ns) of the usable joint-state steps.
    pub stamps: Vec<i64>,
    /// Positions, row-major `(T, nq)`.
    pub q: Vec<f64>,
    /// Velocities, row-major (NaN rows where the log has none).
    pub qd: Vec<f64>,
    /// Whether every step carried velocities.
    pub have_velocity: bool,
    /// Contact flags `(ns, value)`.
    pub contact: Vec<(i64, bool)>,
    /// Base samples.
    pub base: Vec<BaseSample>,
    /// The scan's topics and skipped messages.
    pub scan: log::Scan,
    /// Names in the messages that the model does not have.
    pub extra_names: Vec<String>,
}

/// Puts the joint states of `out` (message indices `indices`) in stamp
/// order, as logs from several publishers or recorded on another clock
/// need: a stable sort, so equal stamps keep their log order, then every
/// repeat of a stamp is dropped as a duplicate. Returns the skip reasons
/// of the duplicates.
fn sort_by_stamp(
    out: &mut Series,
    indices: &[u64],
    nq: usize,
    name: &str,
    topic: &str,
) -> Vec<String> {
    let n = out.stamps.len();
    let sorted = out.stamps.windows(2).all(|w| w[0] < w[1]);
    if sorted {
        return Vec::new();
    }
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by_key(|&k| out.stamps[k]);
    let mut skipped = Vec::new();
    let (mut stamps, mut q, mut qd) = (
        Vec::with_capacity(n),
        Vec::with_capacity(n * nq),
        Vec::with_capacity(n * nq),
    );
    for &k in &order {
        let t = out.stamps[k];
        if stamps.last() == Some(&t) {
            skipped.push(format!(
                "{name}: topic {topic}, message {}: duplicate stamp {t} ns",
                indices[k]
            ));
            continue;
        }
        stamps.push(t);
        q.extend_from_slice(&out.q[k * nq..(k + 1) * nq]);
        qd.extend_from_slice(&out.qd[k * nq..(k + 1) * nq]);
    }
    (out.stamps, out.q, out.qd) = (stamps, q, qd);
    skipped
}

/// The distinct reasons among `skipped` ("file: topic, message N: reason"),
/// the most frequent first, at most `max`, each with its count and first
/// place: what an error says when nothing else survived.
pub fn reasons(skipped: &[String], max: usize) -> String {
    let mut groups: Vec<(String, usize, &str)> = Vec::new();
    for s in skipped {
        let reason = s.rsplit(": ").next().unwrap_or(s).to_string();
        match groups.iter_mut().find(|g| g.0 == reason) {
            Some(g) => g.1 += 1,
            None => groups.push((reason, 1, s.as_str())),
        }
    }
    groups.sort_by_key(|g| std::cmp::Reverse(g.1));
    let mut parts: Vec<String> = groups
        .iter()
        .take(max)
        .map(|(r, c, first)| {
            let at = first.strip_suffix(r.as_str()).unwrap_or(first);
            let at = at.trim_end_matches(": ");
            format!("{c} x {r} (first: {at})")
        })
        .collect();
    if groups.len() > max {
        parts.push(format!("and {} other reasons", groups.len() - max));
    }
    parts.join("; ")
}

/// Decodes `bytes` (named `name`) into a series for `model`, on the
/// current rayon pool ([`velcontact_core::on_pool`]: from a thread outside
/// any, moved onto the global pool at once, as the command runs each file).
pub fn decode(bytes: &[u8], name: &str, s: &Settings, model: &Model) -> Result<Series> {
    velcontact_core::on_pool(|| decode_on_pool(bytes, name, s, model))
}

/// [`decode`] on a thread of the pool that runs it.
fn decode_on_pool(bytes: &[u8], name: &str, s: &Settings, model: &Model) -> Result<Series> {
    let topics = Topics {
        joint: &s.joint_topic,
        contact: s.contact_topic.as_deref(),
        odom: s.base_odom_topic.as_deref(),
        pose: s.base_pose_topic.as_deref(),
        twist: s.base_twist_topic.as_deref(),
    };
    let nq = model.nq();
    let mut out = Series {
        have_velocity: true,
        ..Default::default()
    };
    let mut idx: Vec<usize> = Vec::new();
    let mut skipped = Vec::new();
    // Each kept joint state's message index, for the reorder below.
    let mut indices: Vec<u64> = Vec::new();
    let mut k = 0usize;
    let scan = log::scan_bytes(bytes, name, &topics, |m, index| {
        match m {
            Msg::Joint(js) => {
                k += 1;
                if js.names_changed || idx.is_empty() && nq > 0 {
                    idx.clear();
                    let mut missing = Vec::new();
                    for n in model.joint_names() {
                        match js.name.iter().position(|m| m == n) {
                            Some(i) => idx.push(i),
                            None => missing.push(n.clone()),
                        }
                    }
                    if !missing.is_empty() {
                        bail!(
                            "{name}: topic {}, message {index}: the joint states lack the model's movable joints {missing:?} (they have {:?})",
                            s.joint_topic,
                            js.name
                        );
                    }
                    for e in js.name.iter().filter(|n| !model.joint_names().contains(n)) {
                        if !out.extra_names.contains(e) {
                            out.extra_names.push(e.clone());
                        }
                    }
                }
                let ok = js.position.len() == js.name.len()
                    && (js.velocity.is_empty() || js.velocity.len() == js.name.len());
                let finite = ok
                    && idx.iter().all(|&i| {
                        js.position[i].is_finite()
                            && js.velocity.get(i).is_none_or(|v| v.is_finite())
                    });
                if !(ok && finite) {
                    skipped.push(format!(
                        "{name}: topic {}, message {index}: {}",
                        s.joint_topic,
                        if !ok {
                            "array lengths differ from the names"
                        } else {
                            "non-finite values"
                        }
                    ));
                    return Ok(());
                }
                indices.push(index);
                out.have_velocity &= !js.velocity.is_empty();
                out.stamps.push(js.stamp_ns);
                out.q.extend(idx.iter().map(|&i| js.position[i]));
                out.qd.extend(
                    idx.iter()
                        .map(|&i| js.velocity.get(i).copied().unwrap_or(f64::NAN)),
                );
            }
            Msg::Contact(t, b) => out.contact.push((t, b)),
            Msg::Base(b) => out.base.push(b),
        }
        Ok(())
    })?;
    out.scan = scan;
    skipped.extend(sort_by_stamp(&mut out, &indices, nq, name, &s.joint_topic));
    out.contact.sort_by_key(|c| c.0);
    out.base.sort_by_key(|b| b.t_ns);
    out.scan.skipped.extend(skipped);
    if out.stamps.is_empty() {
        let topics: Vec<String> = out
            .scan
            .topics
            .iter()
            .map(|(t, s)| format!("{t} ({})", s.schema))
            .collect();
        let why = if out.scan.skipped.is_empty() {
            String::new()
        } else {
            format!("; skipped: {}", reasons(&out.scan.skipped, 3))
        };
        bail!(
            "{name}: no usable messages on the joint topic '{}'{why}; the log has {topics:?}",
            s.joint_topic
        );
    }
    for t in [
        &s.contact_topic,
        &s.base_odom_topic,
        &s.base_pose_topic,
        &s.base_twist_topic,
    ]
    .into_iter()
    .flatten()
    {
        if !out.scan.topics.contains_key(t) {
            bail!("{name}: no topic '{t}' in the log");
        }
    }
    // Every topic decoded must carry the type it is decoded as: a contact
    // flag is read from a payload's first byte, so a topic of another type
    // would give flags from noise, silently.
    for (topic, want) in [
        (Some(&s.joint_topic), "sensor_msgs/msg/JointState"),
        (s.contact_topic.as_ref(), "std_msgs/msg/Bool"),
        (s.base_odom_topic.as_ref(), "nav_msgs/msg/Odometry"),
        (s.base_pose_topic.as_ref(), "geometry_msgs/msg/PoseStamped"),
        (
            s.base_twist_topic.as_ref(),
            "geometry_msgs/msg/TwistStamped",
        ),
    ] {
        let Some(topic) = topic else { continue };
        let Some(st) = out.scan.topics.get(topic) else {
            continue;
        };
        if !schema_matches(&st.schema, want) {
            bail!(
                "{name}: topic '{topic}': expected {want}, found {}",
                if st.schema.is_empty() {
                    "no schema"
                } else {
                    st.schema.as_str()
                }
            );
        }
    }
    Ok(out)
}

/// Whether a schema name is the ROS 2 type `want` (`pkg/msg/Type`),
/// also written `pkg/Type`; a log with no schema names (schemaless JSON)
/// cannot be checked and passes.
fn schema_matches(schema: &str, want: &str) -> bool {
    schema.is_empty() || schema == want || schema == want.replace("/msg/", "/")
}

/// The base state at `t` from samples sorted by time: poses interpolated
/// (translation linearly, rotation by slerp), twists linearly. `None`
/// outside the samples' time range.
fn base_at<T: Copy>(samples: &[(i64, T)], t: i64, lerp: impl Fn(&T, &T, f64) -> T) -> Option<T> {
    let i = samples.partition_point(|s| s.0 < t);
    if i < samples.len() && samples[i].0 == t {
        return Some(samples[i].1);
    }
    if i == 0 || i == samples.len() {
        return None;
    }
    let (a, b) = (&samples[i - 1], &samples[i]);
    Some(lerp(&a.1, &b.1, (t - a.0) as f64 / (b.0 - a.0) as f64))
}

/// A step's base pose and body twist, or why there is none.
type BaseState = std::result::Result<(Isometry3<f64>, Twist), &'static str>;

/// One input with its outputs and progress bar.
type Job = (
    PathBuf,
    Target,
    Option<Target>,
    Option<indicatif::ProgressBar>,
);

/// Per step: the base pose and body twist of a floating base (`None` for a
/// fixed base), or why the step cannot be used.
fn base_states(series: &Series, t: &[f64]) -> Result<Vec<BaseState>> {
    let mut poses: Vec<(i64, Isometry3<f64>)> = series
        .base
        .iter()
        .filter_map(|b| b.pose.map(|p| (b.t_ns, p)))
        .collect();
    let mut twists: Vec<(i64, Twist)> = series
        .base
        .iter()
        .filter_map(|b| b.twist.map(|w| (b.t_ns, w)))
        .collect();
    poses.sort_by_key(|p| p.0);
    poses.dedup_by_key(|p| p.0);
    twists.sort_by_key(|p| p.0);
    twists.dedup_by_key(|p| p.0);
    if poses.is_empty() {
        bail!("no base poses on the base topics");
    }
    let lerp_pose = |a: &Isometry3<f64>, b: &Isometry3<f64>, u: f64| a.lerp_slerp(b, u);
    let lerp_tw = |a: &Twist, b: &Twist, u: f64| {
        Twist::new(
            a.linear * (1.0 - u) + b.linear * u,
            a.angular * (1.0 - u) + b.angular * u,
        )
    };
    let n = series.stamps.len();
    let mut out = Vec::with_capacity(n);
    let pose_k: Vec<Option<Isometry3<f64>>> = series
        .stamps
        .iter()
        .map(|&s| base_at(&poses, s, lerp_pose))
        .collect();
    for k in 0..n {
        let Some(p) = pose_k[k] else {
            out.push(Err("outside the time range of the base poses"));
            continue;
        };
        let tw = if twists.is_empty() {
            // Differentiated from the poses (central where possible).
            let (a, b) = (k.saturating_sub(1), (k + 1).min(n - 1));
            match (pose_k[a], pose_k[b]) {
                (Some(pa), Some(pb)) if b > a => Some(finite_motion_twist(&pa, &pb, t[b] - t[a])?),
                _ => None,
            }
        } else {
            base_at(&twists, series.stamps[k], lerp_tw)
        };
        out.push(
            tw.map(|w| (p, w))
                .ok_or("outside the time range of the base twists"),
        );
    }
    Ok(out)
}

/// What one file gave.
pub struct Outcome {
    /// Joint-state steps used.
    pub steps: usize,
    /// Estimates written (over all links).
    pub estimates: usize,
    /// Steps in contact (over all links).
    pub in_contact: usize,
    /// Skipped messages and steps, and why.
    pub skipped: Vec<String>,
    /// Names in the messages that the model does not have.
    pub extra_names: Vec<String>,
}

/// Localizes over a decoded series, calling `sink` with every row and the
/// link's pose and candidate points (link frame), on the current rayon
/// pool ([`velcontact_core::on_pool`]: from a thread outside any, moved
/// onto the global pool at once, as the command runs each file, rather
/// than each batch's parallel passes handing their work over).
pub fn localize(
    s: &Settings,
    p: &Prepared,
    series: &Series,
    name: &str,
    progress: Option<&indicatif::ProgressBar>,
    sink: impl FnMut(&Row, &Isometry3<f64>, &StepCandidates) -> Result<()> + Send,
) -> Result<Outcome> {
    velcontact_core::on_pool(|| localize_on_pool(s, p, series, name, progress, sink))
}

/// One link's particle-filter estimates (world frame), one per step.
type FilterSeries = Vec<Option<Vector3<f64>>>;

/// [`localize`] on a thread of the pool that runs it.
fn localize_on_pool(
    s: &Settings,
    p: &Prepared,
    series: &Series,
    name: &str,
    progress: Option<&indicatif::ProgressBar>,
    mut sink: impl FnMut(&Row, &Isometry3<f64>, &StepCandidates) -> Result<()> + Send,
) -> Result<Outcome> {
    let m = &p.model;
    let nq = m.nq();
    let steps = series.stamps.len();
    let mut skipped = Vec::new();
    let origin = series.scan.start_ns.unwrap_or(0) as i64;
    let t: Vec<f64> = series
        .stamps
        .iter()
        .map(|&s| (s - origin) as f64 * 1e-9)
        .collect();
    let qd_owned;
    let qd: &[f64] = if series.have_velocity || nq == 0 {
        &series.qd
    } else if steps >= 2 {
        qd_owned = finite_difference(&series.q, &t, nq, 1)?;
        &qd_owned
    } else {
        bail!("{name}: one usable joint state and no velocities to go with it");
    };
    let base = if s.floating_base {
        Some(base_states(series, &t).with_context(|| name.to_string())?)
    } else {
        None
    };
    let mut usable = vec![true; steps];
    if let Some(b) = &base {
        for (k, st) in b.iter().enumerate() {
            if let Err(why) = st {
                usable[k] = false;
                skipped.push(format!("{name}: joint state at t = {:.6} s: {why}", t[k]));
            }
        }
    }
    let in_contact: Vec<bool> = (0..steps)
        .map(|k| {
            usable[k]
                && if !s.windows.is_empty() {
                    s.windows.iter().any(|&(a, b)| t[k] >= a && t[k] <= b)
                } else if s.contact_topic.is_some() {
                    let i = series.contact.partition_point(|c| c.0 <= series.stamps[k]);
                    i > 0 && series.contact[i - 1].1
                } else {
                    true
                }
        })
        .collect();
    // A window that holds no joint state is a mistake (a time from another
    // log, or in the wrong units): said, and counted as skipped (exit 3).
    for &(a, b) in &s.windows {
        if !t.iter().any(|&tk| tk >= a && tk <= b) {
            skipped.push(format!(
                "{name}: --window {a}:{b} s holds no joint state (they span {:.3} to {:.3} s from the log's start)",
                t.first().copied().unwrap_or(0.0),
                t.last().copied().unwrap_or(0.0)
            ));
        }
    }
    let bp = |k: usize| base.as_ref().and_then(|b| b[k].as_ref().ok().map(|x| x.0));
    #[allow(clippy::type_complexity)]
    let bt = |k: usize| base.as_ref().and_then(|b| b[k].as_ref().ok().map(|x| x.1));
    // The particle filter runs over the whole series first (it is batch).
    let filtered: Option<Vec<Option<FilterSeries>>> = if p.particle.iter().any(|&x| x) {
        let idx: Vec<usize> = (0..steps).filter(|&k| usable[k]).collect();
        let qs: Vec<f64> = idx
            .iter()
            .flat_map(|&k| series.q[k * nq..(k + 1) * nq].iter().copied())
            .collect();
        let qds: Vec<f64> = idx
            .iter()
            .flat_map(|&k| qd[k * nq..(k + 1) * nq].iter().copied())
            .collect();
        let flags: Vec<bool> = idx.iter().map(|&k| in_contact[k]).collect();
        let bps: Option<Vec<Isometry3<f64>>> = base
            .as_ref()
            .map(|_| idx.iter().map(|&k| bp(k).expect("usable")).collect());
        let bts: Option<Vec<Twist>> = base
            .as_ref()
            .map(|_| idx.iter().map(|&k| bt(k).expect("usable")).collect());
        let mut per_link = Vec::new();
        for ((id, loc), &on) in p.links.iter().zip(&p.particle) {
            if !on {
                per_link.push(None);
                continue;
            }
            let fo: FilterOptions = SpatialLocalizer::default_filter_options(loc.surface());
            let sl = SpatialLocalizer::new(loc.surface().clone(), *id, Some(fo))?;
            let ts: Vec<f64> = idx.iter().map(|&k| t[k]).collect();
            let est = sl.localize_series_timed(
                m,
                &qs,
                &qds,
                &flags,
                Some(&ts),
                bps.as_deref(),
                bts.as_deref(),
            )?;
            let mut full = vec![None; steps];
            for (j, &k) in idx.iter().enumerate() {
                full[k] = est[j];
            }
            per_link.push(Some(full));
        }
        Some(per_link)
    } else {
        None
    };
    let nl = p.links.len();
    let mut trackers: Vec<ContactTracker> = p
        .links
        .iter()
        .map(|(_, l)| ContactTracker::new(l.clone(), TrackerOptions::default()))
        .collect();
    let (mut estimates, mut contacts) = (0usize, 0usize);
    // Batches of steps: kinematics and candidate sets in parallel (they are
    // independent per step), then the trackers and the sink in order (they
    // are not). Each slot holds its own candidate buffers: 256 steps keep
    // them in cache (2048 ran 35% slower). The trackers and sink of one
    // batch run beside the computation of the next, through `rayon::join`
    // on the pool's own threads: on two cores, one thread starts the next
    // batch while the other runs the serial part, then joins it. (A
    // dedicated thread for the serial part ran 15% slower: three busy
    // threads on two cores.)
    const BATCH: usize = 256;
    let cap = BATCH.min(steps) * nl;
    let mut cur: Vec<Slot> = (0..cap).map(|_| Slot::default()).collect();
    let mut next: Vec<Slot> = (0..cap).map(|_| Slot::default()).collect();
    let mut poses: Vec<Isometry3<f64>> = if s.position {
        vec![Isometry3::identity(); (BATCH.min(steps) + 1) * nl]
    } else {
        Vec::new()
    };
    let (usable, in_contact, t) = (&usable, &in_contact, &t);
    let base = &base;
    // Kinematics and candidate sets of the batch starting at `k0`; `poses`
    // holds the link poses of the step before the batch on entry and of
    // its last step on exit (the position method's finite motion).
    let ctx = |k: usize| format!("{name}: joint state at t = {:.6} s", t[k]);
    let compute = |k0: usize, slots: &mut [Slot], poses: &mut [Isometry3<f64>]| {
        let k1 = (k0 + BATCH).min(steps);
        if let Some(pb) = progress {
            pb.set_position(k0 as u64);
        }
        // The velocity method's candidate sets need only their own step's
        // kinematics: one pass does both while the slot is in cache. The
        // position method's finite motion needs the step before, so its
        // kinematics come first for the whole batch.
        let fused = !s.position;
        slots[..(k1 - k0) * nl]
            .par_chunks_mut(nl)
            .enumerate()
            .for_each_init(
                || Data::new(m),
                |data, (j, slots)| {
                    let k = k0 + j;
                    if !usable[k] {
                        return;
                    }
                    if let Err(e) = step_kinematics(m, data, p, series, qd, base, k, slots) {
                        slots[0].err = Some(e.context(ctx(k)));
                        return;
                    }
                    if fused && in_contact[k] {
                        for ((_, loc), slot) in p.links.iter().zip(slots.iter_mut()) {
                            if let Err(e) =
                                loc.candidates_into(&slot.twist, None, None, &mut slot.cands)
                            {
                                slot.err = Some(anyhow::Error::from(e).context(ctx(k)));
                                break;
                            }
                        }
                    }
                },
            );
        if fused {
            return;
        }
        // The position method: each step's finite motion since the one
        // before (Sec. V-A), from the batch's poses after those of the step
        // before it; a first step keeps eq. 5.
        for j in 0..k1 - k0 {
            for li in 0..nl {
                poses[(j + 1) * nl + li] = slots[j * nl + li].pose;
            }
        }
        let poses_ref = &*poses;
        slots[..(k1 - k0) * nl]
            .par_chunks_mut(nl)
            .enumerate()
            .for_each(|(j, slots)| {
                let k = k0 + j;
                if !usable[k] || slots[0].err.is_some() {
                    return;
                }
                for ((_, loc), (li, slot)) in p.links.iter().zip(slots.iter_mut().enumerate()) {
                    let r = (|| -> Result<()> {
                        if k > 0 && usable[k - 1] {
                            let p0 = poses_ref[j * nl + li];
                            slot.twist = finite_motion_twist(&p0, &slot.pose, t[k] - t[k - 1])?;
                        }
                        if in_contact[k] {
                            loc.candidates_into(&slot.twist, None, None, &mut slot.cands)?;
                        }
                        Ok(())
                    })();
                    if let Err(e) = r {
                        slot.err = Some(e.context(ctx(k)));
                        break;
                    }
                }
            });
        for li in 0..nl {
            poses[li] = slots[(k1 - k0 - 1) * nl + li].pose;
        }
    };
    // The trackers and the sink over the computed batch starting at `k0`.
    let mut serial = |k0: usize, slots: &mut [Slot]| -> Result<()> {
        let k1 = (k0 + BATCH).min(steps);
        for k in k0..k1 {
            if !usable[k] {
                continue;
            }
            let row = &mut slots[(k - k0) * nl..(k - k0 + 1) * nl];
            if let Some(e) = row.iter_mut().find_map(|r| r.err.take()) {
                return Err(e);
            }
            for (li, (slot, tr)) in row.iter_mut().zip(trackers.iter_mut()).enumerate() {
                let st = tr.step_timed(
                    Some(t[k]),
                    &slot.twist,
                    in_contact[k],
                    Some(&mut slot.cands),
                )?;
                let pose = slot.pose;
                let by_filter = filtered.as_ref().and_then(|f| f[li].as_ref());
                let (local, world) = match by_filter {
                    Some(f) => {
                        let w = f[k];
                        (
                            w.map(|w| pose.inverse_transform_point(&Point3::from(w)).coords),
                            w,
                        )
                    }
                    None => (
                        st.estimate,
                        st.estimate.map(|e| (pose * Point3::from(e)).coords),
                    ),
                };
                contacts += in_contact[k] as usize;
                estimates += local.is_some() as usize;
                sink(
                    &Row {
                        t_ns: series.stamps[k],
                        link: li,
                        in_contact: in_contact[k],
                        local,
                        world,
                        n_candidates: st.num_candidates,
                        flag: st.flag,
                        probability: if by_filter.is_some() {
                            f64::NAN
                        } else {
                            st.probability
                        },
                        alternative: if by_filter.is_some() {
                            None
                        } else {
                            st.alternatives[0].map(|a| (a.point, a.probability))
                        },
                    },
                    &pose,
                    &StepCandidates {
                        cands: tr.candidates(),
                        surface: tr.localizer().surface(),
                        active: in_contact[k],
                    },
                )?;
            }
        }
        Ok(())
    };
    if steps > 0 {
        compute(0, &mut cur, &mut poses);
    }
    for k0 in (0..steps).step_by(BATCH) {
        let k_next = k0 + BATCH;
        let done = if k_next < steps {
            let (done, ()) = rayon::join(
                || serial(k0, &mut cur),
                || compute(k_next, &mut next, &mut poses),
            );
            done
        } else {
            serial(k0, &mut cur)
        };
        done?;
        std::mem::swap(&mut cur, &mut next);
    }
    let mut all_skipped = series.scan.skipped.clone();
    all_skipped.extend(skipped);
    Ok(Outcome {
        steps: usable.iter().filter(|u| **u).count(),
        estimates,
        in_contact: contacts,
        skipped: all_skipped,
        extra_names: series.extra_names.clone(),
    })
}

/// One step's candidate set for one link as its tracker used it, read
/// only by sinks that want it (the CSV does not).
pub struct StepCandidates<'a> {
    cands: &'a Candidates,
    surface: &'a Surface,
    active: bool,
}

impl<'a> StepCandidates<'a> {
    /// The candidate points (link frame, m): the exact zero set's points, or
    /// the candidate samples; none outside contact.
    pub fn points(&self) -> impl Iterator<Item = Vector3<f64>> + 'a {
        let (c, surface) = (self.cands, self.surface);
        let exact = self.active && !c.zero_set.points.is_empty();
        let sampled = self.active && !exact;
        let zs: &'a [Vector3<f64>] = if exact { &c.zero_set.points } else { &[] };
        let idx: &'a [u32] = if sampled { &c.indices } else { &[] };
        zs.iter()
            .copied()
            .chain(idx.iter().map(move |&i| surface.points()[i as usize]))
    }
}

/// One step and link of a batch: its twist, pose and candidate set.
#[derive(Default)]
struct Slot {
    twist: Twist,
    pose: Isometry3<f64>,
    cands: Candidates,
    err: Option<anyhow::Error>,
}

/// Kinematics of step `k` for every link: its pose and body twist (eq. 5).
#[allow(clippy::too_many_arguments)]
fn step_kinematics(
    m: &Model,
    data: &mut Data,
    p: &Prepared,
    series: &Series,
    qd: &[f64],
    base: &Option<Vec<BaseState>>,
    k: usize,
    slots: &mut [Slot],
) -> Result<()> {
    let nq = m.nq();
    let b = base.as_ref().and_then(|b| b[k].as_ref().ok().copied());
    let (qk, qdk) = (&series.q[k * nq..(k + 1) * nq], &qd[k * nq..(k + 1) * nq]);
    for ((id, _), slot) in p.links.iter().zip(slots.iter_mut()) {
        slot.twist = link_twist(
            m,
            data,
            *id,
            qk,
            qdk,
            b.as_ref().map(|b| &b.0),
            b.as_ref().map(|b| &b.1),
        )?;
        slot.pose = data.link_pose(m, *id);
    }
    Ok(())
}

/// The CSV header.
pub const CSV_HEADER: &str =
    "t,link,in_contact,x,y,z,wx,wy,wz,n_candidates,flag,p,alt_x,alt_y,alt_z,alt_p";

/// Writes one CSV row (no allocation: numbers are formatted into a stack
/// buffer, with the same text as `{:.9}`, and written at once).
pub fn write_csv_row(w: &mut impl Write, link: &str, r: &Row) -> std::io::Result<()> {
    let mut l = Line::default();
    let secs = r.t_ns.div_euclid(1_000_000_000);
    if secs < 0 {
        l.push(b"-");
    }
    l.push_u64(secs.unsigned_abs());
    l.push(b".");
    l.push_9(r.t_ns.rem_euclid(1_000_000_000) as u64);
    l.push(b",");
    w.write_all(l.as_bytes())?;
    w.write_all(link.as_bytes())?;
    let mut l = Line::default();
    l.push(if r.in_contact { b",1" } else { b",0" });
    for v in [r.local, r.world] {
        match v {
            Some(v) => {
                for x in [v.x, v.y, v.z] {
                    l.push(b",");
                    l.push_f64_9(x);
                }
            }
            None => l.push(b",nan,nan,nan"),
        }
    }
    l.push(b",");
    l.push_u64(r.n_candidates as u64);
    l.push(b",");
    l.push(r.flag.name().as_bytes());
    let mut l2 = Line::default();
    let num = |l: &mut Line, x: f64| {
        l.push(b",");
        if x.is_finite() {
            l.push_f64_9(x);
        } else {
            l.push(b"nan");
        }
    };
    num(&mut l2, r.probability);
    match r.alternative {
        Some((a, p)) => {
            for x in [a.x, a.y, a.z, p] {
                num(&mut l2, x);
            }
        }
        None => l2.push(b",nan,nan,nan,nan"),
    }
    l2.push(b"\n");
    w.write_all(l.as_bytes())?;
    w.write_all(l2.as_bytes())
}

fn name_for(template: &Path, input: &Path, many: bool) -> PathBuf {
    let stem = input
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let s = template.to_string_lossy();
    if s.contains("{stem}") {
        PathBuf::from(s.replace("{stem}", &stem))
    } else if many {
        let ext = template
            .extension()
            .map(|e| format!(".{}", e.to_string_lossy()))
            .unwrap_or_default();
        let base = template
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        template.with_file_name(format!("{base}-{stem}{ext}"))
    } else {
        template.to_path_buf()
    }
}

/// Processes one input to its outputs (regular files through temporary
/// files renamed at the end, see [`super::outfile`]). Returns the outcome.
fn run_file(
    s: &Settings,
    p: &Prepared,
    path: &Path,
    csv: &Target,
    mcap: Option<&Target>,
    progress: Option<&indicatif::ProgressBar>,
) -> Result<Outcome> {
    let name = path.display().to_string();
    let bytes = std::fs::read(path).with_context(|| format!("reading {name}"))?;
    let series = decode(&bytes, &name, s, &p.model)?;
    drop(bytes);
    if let Some(pb) = progress {
        pb.set_length(series.stamps.len() as u64);
    }
    let link_names: Vec<&str> = s.links.iter().map(|l| l.0.as_str()).collect();
    // The pending temporary files are removed if anything below fails
    // (dropped uncommitted), and renamed only when all went well.
    let (mut csv_out, csv_pending) = csv.open()?;
    let csv_name = csv.shown();
    let (mut mcap_out, mcap_pending) = match mcap {
        Some(t) => {
            let (w, pending) = t.open()?;
            let sink = McapSink::new(w, matches!(t, Target::Replace(_)));
            (Some(McapOut::create(sink, p, &link_names)?), Some(pending))
        }
        None => (None, None),
    };
    let mcap_name = mcap.map(Target::shown).unwrap_or_default();
    writeln!(csv_out, "{CSV_HEADER}").with_context(|| format!("writing {csv_name}"))?;
    let out = localize(s, p, &series, &name, progress, |row, pose, cands| {
        write_csv_row(&mut csv_out, link_names[row.link], row)
            .with_context(|| format!("writing {csv_name}"))?;
        if let Some(m) = &mut mcap_out {
            m.step(row, pose, cands)
                .with_context(|| format!("writing {mcap_name}"))?;
        }
        Ok(())
    })?;
    csv_out.finish()?;
    if let Some(m) = mcap_out.take() {
        m.finish().with_context(|| format!("writing {mcap_name}"))?;
    }
    csv_pending.commit()?;
    if let Some(pending) = mcap_pending {
        pending.commit()?;
    }
    Ok(out)
}

/// Runs the command; returns whether input was skipped (exit code 3).
pub fn run(args: &Args) -> Result<bool> {
    let s = Settings::resolve(args)?;
    let many = args.inputs.len() > 1;
    if many && args.csv.as_deref().is_none_or(|c| c.as_os_str() == "-") {
        return Err(UsageError(
            "--csv: a file is needed with several inputs (standard output holds one table)".into(),
        )
        .into());
    }
    let terminal = std::io::stderr().is_terminal();
    let bars = indicatif::MultiProgress::new();
    let style = indicatif::ProgressStyle::with_template(
        "{prefix:>20} [{bar:30}] {pos}/{len} steps ({eta})",
    )
    .expect("template")
    .progress_chars("=> ");
    let jobs: Vec<Job> = args
        .inputs
        .iter()
        .map(|path| {
            let pb = terminal.then(|| {
                let pb = bars.add(indicatif::ProgressBar::new(0));
                pb.set_style(style.clone());
                pb.set_prefix(
                    path.file_name()
                        .map(|n| n.to_string_lossy().into_owned())
                        .unwrap_or_default(),
                );
                pb
            });
            let csv = match args.csv.as_deref() {
                Some(c) => Target::resolve(&name_for(c, path, many), "--csv")?,
                None => Target::Stdout,
            };
            let mcap = args
                .output
                .as_deref()
                .map(|o| Target::resolve(&name_for(o, path, many), "-o"))
                .transpose()?;
            Ok((path.clone(), csv, mcap, pb))
        })
        .collect::<Result<_>>()?;
    // No output may be an input (a log, the URDF, the config) or another
    // output: checked before anything is written.
    let mut inputs: Vec<&Path> = args.inputs.iter().map(PathBuf::as_path).collect();
    inputs.push(&s.urdf);
    if let Some(c) = &args.config {
        inputs.push(c);
    }
    let outputs: Vec<(&str, &Target)> = jobs
        .iter()
        .flat_map(|(_, csv, mcap, _)| {
            let csv_flag = if args.csv.is_some() {
                "--csv"
            } else {
                "the CSV (standard output without --csv)"
            };
            std::iter::once((csv_flag, csv)).chain(mcap.iter().map(|m| ("-o", m)))
        })
        .collect();
    check_distinct(&inputs, &outputs)?;
    let prepared = prepare(&s)?;
    // Files in parallel on the pool, each to its own outputs (each file's
    // batches run on the same pool).
    let results: Vec<Result<Outcome>> = jobs
        .par_iter()
        .map(|(path, csv, mcap, pb)| {
            let r = run_file(&s, &prepared, path, csv, mcap.as_ref(), pb.as_ref());
            if let Some(pb) = pb {
                pb.finish_and_clear();
            }
            r
        })
        .collect();
    let mut any_skipped = false;
    let mut first_error = None;
    let mut failed = 0;
    for ((path, ..), r) in jobs.iter().zip(results) {
        match r {
            Ok(out) => {
                eprintln!(
                    "velcontact: {}: {} steps, {} in contact, {} estimates over {} link(s); {} skipped",
                    path.display(),
                    out.steps,
                    out.in_contact,
                    out.estimates,
                    s.links.len(),
                    out.skipped.len()
                );
                if !out.extra_names.is_empty() {
                    eprintln!(
                        "velcontact: {}: ignored {} joint name(s) not in the model: {:?}",
                        path.display(),
                        out.extra_names.len(),
                        out.extra_names
                    );
                }
                for (i, sk) in out.skipped.iter().enumerate() {
                    if i >= 5 && !args.verbose {
                        eprintln!(
                            "velcontact: ... {} more (-v lists them)",
                            out.skipped.len() - 5
                        );
                        break;
                    }
                    eprintln!("velcontact: skipped: {sk}");
                }
                any_skipped |= !out.skipped.is_empty();
            }
            Err(e) => {
                if many {
                    eprintln!("velcontact: error: {}", super::report(&e));
                }
                failed += 1;
                first_error.get_or_insert(e);
            }
        }
    }
    if first_error.is_none() || many {
        for c in &prepared.choice {
            eprintln!("velcontact: {c}");
        }
    }
    match first_error {
        Some(e) if !many => Err(e),
        Some(_) => bail!("{failed} of {} inputs failed (see above)", jobs.len()),
        None => Ok(any_skipped),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_rows_match_the_standard_formatting() {
        for (t_ns, local, flag) in [
            (
                1_700_000_000_123_456_789i64,
                Some(Vector3::new(0.012345678951, -0.5, 1e-12)),
                TrackFlag::Tracked,
            ),
            (-1_500_000_000, None, TrackFlag::NoContact),
            (
                0,
                Some(Vector3::new(-0.0, 3.0, -2.5e-10)),
                TrackFlag::Ambiguous,
            ),
        ] {
            let r = Row {
                t_ns,
                link: 0,
                in_contact: local.is_some(),
                local,
                world: local.map(|v| v * 2.0),
                n_candidates: 224,
                flag,
                probability: if local.is_some() { 0.75 } else { f64::NAN },
                alternative: local.map(|v| (v * 3.0, 0.25)),
            };
            let mut got = Vec::new();
            write_csv_row(&mut got, "foot_link", &r).unwrap();
            let mut want = format!(
                "{}.{:09},foot_link,{}",
                t_ns.div_euclid(1_000_000_000),
                t_ns.rem_euclid(1_000_000_000),
                r.in_contact as u8
            );
            for v in [r.local, r.world] {
                match v {
                    Some(v) => want += &format!(",{:.9},{:.9},{:.9}", v.x, v.y, v.z),
                    None => want += ",nan,nan,nan",
                }
            }
            want += &format!(",224,{}", flag.name());
            match r.alternative {
                Some((a, p)) => {
                    want += &format!(
                        ",{:.9},{:.9},{:.9},{:.9},{:.9}\n",
                        r.probability, a.x, a.y, a.z, p
                    )
                }
                None => want += ",nan,nan,nan,nan,nan\n",
            }
            assert_eq!(String::from_utf8(got).unwrap(), want);
        }
    }
}
