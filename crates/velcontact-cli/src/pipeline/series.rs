//! A log decoded into the series the run reads: joint-state steps in stamp
//! order, contact flags, and the floating base's states interpolated onto
//! the steps.

use std::path::Path;

use anyhow::{Context, Result, bail};
use nalgebra::Isometry3;
use velcontact_core::localize::finite_motion_twist;
use velcontact_core::model::Model;
use velcontact_core::spatial::Twist;

use super::joints::{Columns, JointRows, Kept, ModelJoints};
use super::settings::Settings;
use crate::io::mcap_scan::{self as log, BaseSample, Msg, Topics};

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
    /// Efforts (motor torques), row-major (NaN rows where the log has
    /// none).
    pub tau: Vec<f64>,
    /// Whether every step carried finite efforts for the model's joints.
    pub have_effort: bool,
    /// Contact flags `(ns, value)`.
    pub contact: Vec<(i64, bool)>,
    /// Base samples.
    pub base: Vec<BaseSample>,
    /// The scan's topics and skipped messages.
    pub scan: log::Scan,
    /// Names in the messages that the model does not have.
    pub extra_names: Vec<String>,
    /// The joints of the columns of `q`, `qd` and `tau`: the model's
    /// movable joints, or for [`read_joint_states`] the ones asked for (by
    /// default the first message's).
    pub names: Vec<String>,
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
    let (mut stamps, mut q, mut qd, mut tau) = (
        Vec::with_capacity(n),
        Vec::with_capacity(n * nq),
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
        tau.extend_from_slice(&out.tau[k * nq..(k + 1) * nq]);
    }
    (out.stamps, out.q, out.qd, out.tau) = (stamps, q, qd, tau);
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
    let joints = ModelJoints::of(model);
    velcontact_core::on_pool(|| {
        decode_on_pool(LogSource::Bytes(bytes), name, s, Columns::Model(&joints))
    })
}

/// [`decode`] for the log at `path`: an MCAP file, a rosbag2 folder or a
/// `.db3` file ([`crate::io::log::scan_log`]).
pub fn decode_path(path: &Path, s: &Settings, model: &Model) -> Result<Series> {
    let name = path.display().to_string();
    let joints = ModelJoints::of(model);
    velcontact_core::on_pool(|| {
        decode_on_pool(LogSource::Path(path), &name, s, Columns::Model(&joints))
    })
}

/// The joint states on `topic` of the log at `path`, without a model: the
/// columns are `joints` (by default the first message's names, in its
/// order), the steps in stamp order with duplicates skipped, as
/// [`decode_path`] reads them. Messages that lack one of the joints, or
/// whose arrays do not match their names, are skipped and listed in
/// `scan.skipped`.
pub fn read_joint_states(path: &Path, topic: &str, joints: Option<&[String]>) -> Result<Series> {
    let name = path.display().to_string();
    let s = Settings {
        joint_topic: topic.to_string(),
        ..Settings::default()
    };
    velcontact_core::on_pool(|| {
        decode_on_pool(
            LogSource::Path(path),
            &name,
            &s,
            joints.map_or(Columns::First, Columns::Given),
        )
    })
}

/// [`read_joint_states`] in the columns the estimator and `localize` use:
/// `model`'s movable joints in `q` order, mimic joints left out (their
/// efforts folded into their leaders'), so the rows feed
/// [`velcontact_core::estimator::ContactEstimator`] as they are.
pub fn read_model_joint_states(path: &Path, topic: &str, model: &Model) -> Result<Series> {
    let name = path.display().to_string();
    let s = Settings {
        joint_topic: topic.to_string(),
        ..Settings::default()
    };
    let joints = ModelJoints::of(model);
    velcontact_core::on_pool(|| {
        decode_on_pool(LogSource::Path(path), &name, &s, Columns::Model(&joints))
    })
}

/// Where a log's messages come from.
#[derive(Clone, Copy)]
enum LogSource<'a> {
    /// An MCAP file's bytes.
    Bytes(&'a [u8]),
    /// A log on disk, of any format [`crate::io::log`] reads.
    Path(&'a Path),
}

/// The topics the settings decode.
pub(crate) fn topics_of(s: &Settings) -> Topics<'_> {
    Topics {
        joint: &s.joint_topic,
        contact: s.contact_topic.as_deref(),
        odom: s.base_odom_topic.as_deref(),
        pose: s.base_pose_topic.as_deref(),
        twist: s.base_twist_topic.as_deref(),
    }
}

/// [`decode`] on a thread of the pool that runs it.
fn decode_on_pool(
    source: LogSource<'_>,
    name: &str,
    s: &Settings,
    columns: Columns<'_>,
) -> Result<Series> {
    let topics = topics_of(s);
    let mut out = Series {
        have_velocity: true,
        have_effort: true,
        ..Default::default()
    };
    let mut rows = JointRows::new(columns, name, &s.joint_topic);
    let mut skipped = Vec::new();
    // Each kept joint state's message index, for the reorder below.
    let mut indices: Vec<u64> = Vec::new();
    let handle = |m: Msg<'_>, index: u64| -> Result<()> {
        match m {
            Msg::Joint(js) => match rows.push(js, index, &mut out.q, &mut out.qd, &mut out.tau)? {
                Kept::Row { velocity, effort } => {
                    indices.push(index);
                    out.have_velocity &= velocity;
                    out.have_effort &= effort;
                    out.stamps.push(js.stamp_ns);
                }
                Kept::Skipped(why) => skipped.push(why),
            },
            Msg::Contact(t, b) => out.contact.push((t, b)),
            Msg::Base(b) => out.base.push(b),
        }
        Ok(())
    };
    let scan = match source {
        LogSource::Bytes(bytes) => log::scan_bytes(bytes, name, &topics, handle)?,
        LogSource::Path(path) => crate::io::log::scan_log(path, &topics, handle)?,
    };
    out.scan = scan;
    (out.names, out.extra_names) = (rows.names, rows.extra_names);
    let nq = out.names.len();
    skipped.extend(sort_by_stamp(&mut out, &indices, nq, name, &s.joint_topic));
    out.contact.sort_by_key(|c| c.0);
    out.base.sort_by_key(|b| b.t_ns);
    out.scan.skipped.extend(skipped);
    check_decoded(name, s, &out.scan, !out.stamps.is_empty())?;
    Ok(out)
}

/// The checks of a decoded log that need the whole scan: some joint
/// state was kept (`any_steps`), every named topic is in the log, and
/// every topic decoded carries the type it is decoded as.
pub(crate) fn check_decoded(
    name: &str,
    s: &Settings,
    scan: &log::Scan,
    any_steps: bool,
) -> Result<()> {
    if !any_steps {
        let topics: Vec<String> = scan
            .topics
            .iter()
            .map(|(t, s)| format!("{t} ({})", s.schema))
            .collect();
        let why = if scan.skipped.is_empty() {
            String::new()
        } else {
            format!("; skipped: {}", reasons(&scan.skipped, 3))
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
        if !scan.topics.contains_key(t) {
            bail!("{name}: no topic '{t}' in the log");
        }
    }
    // A contact flag is read from a payload's first byte, so a topic of
    // another type would give flags from noise, silently.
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
        let Some(st) = scan.topics.get(topic) else {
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
    Ok(())
}

/// Whether a schema name is the ROS 2 type `want` (`pkg/msg/Type`),
/// also written `pkg/Type`; a log with no schema names (schemaless JSON)
/// cannot be checked and passes.
fn schema_matches(schema: &str, want: &str) -> bool {
    schema.is_empty() || schema == want || schema == want.replace("/msg/", "/")
}

/// The base state at `t` from samples sorted by time: poses interpolated
/// (translation linearly, rotation by slerp, [`lerp_pose`]), twists
/// linearly ([`lerp_twist`]). `None` outside the samples' time range.
/// Also returns the index of the first sample at or after `t`.
pub(crate) fn base_at<T: Copy>(
    samples: &[(i64, T)],
    t: i64,
    lerp: impl Fn(&T, &T, f64) -> T,
) -> (Option<T>, usize) {
    let i = samples.partition_point(|s| s.0 < t);
    if i < samples.len() && samples[i].0 == t {
        return (Some(samples[i].1), i);
    }
    if i == 0 || i == samples.len() {
        return (None, i);
    }
    let (a, b) = (&samples[i - 1], &samples[i]);
    let u = (t - a.0) as f64 / (b.0 - a.0) as f64;
    (Some(lerp(&a.1, &b.1, u)), i)
}

/// A pose a fraction `u` of the way from `a` to `b`.
pub(crate) fn lerp_pose(a: &Isometry3<f64>, b: &Isometry3<f64>, u: f64) -> Isometry3<f64> {
    a.lerp_slerp(b, u)
}

/// A twist a fraction `u` of the way from `a` to `b`.
pub(crate) fn lerp_twist(a: &Twist, b: &Twist, u: f64) -> Twist {
    Twist::new(
        a.linear * (1.0 - u) + b.linear * u,
        a.angular * (1.0 - u) + b.angular * u,
    )
}

/// A step's base pose and body twist, or why there is none.
pub(crate) type BaseState = std::result::Result<(Isometry3<f64>, Twist), &'static str>;

/// Per step: the base pose and body twist of a floating base (`None` for a
/// fixed base), or why the step cannot be used.
/// What the steps' kinematics need beside the positions: their times (s
/// from the log's first message), the velocities (the logged ones, or
/// differentiated from the positions when the log has none), and for a
/// floating base its state at each step.
pub(crate) type StepInputs<'a> = (
    Vec<f64>,
    std::borrow::Cow<'a, [f64]>,
    Option<Vec<BaseState>>,
);

/// The [`StepInputs`] of `series`.
pub(crate) fn step_inputs<'a>(
    series: &'a Series,
    floating_base: bool,
    nq: usize,
    name: &str,
) -> Result<StepInputs<'a>> {
    let origin = series.scan.start_ns.unwrap_or(0) as i64;
    let t: Vec<f64> = series
        .stamps
        .iter()
        .map(|&s| (s - origin) as f64 * 1e-9)
        .collect();
    let qd = if series.have_velocity || nq == 0 {
        std::borrow::Cow::Borrowed(&series.qd[..])
    } else if series.stamps.len() >= 2 {
        std::borrow::Cow::Owned(velcontact_core::signal::finite_difference(
            &series.q, &t, nq, 1,
        )?)
    } else {
        anyhow::bail!("{name}: one usable joint state and no velocities to go with it");
    };
    let base = if floating_base {
        Some(base_states(series, &t).with_context(|| name.to_string())?)
    } else {
        None
    };
    Ok((t, qd, base))
}

pub(crate) fn base_states(series: &Series, t: &[f64]) -> Result<Vec<BaseState>> {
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
    let n = series.stamps.len();
    let mut out = Vec::with_capacity(n);
    let pose_k: Vec<Option<Isometry3<f64>>> = series
        .stamps
        .iter()
        .map(|&s| base_at(&poses, s, lerp_pose).0)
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
            base_at(&twists, series.stamps[k], lerp_twist).0
        };
        out.push(
            tw.map(|w| (p, w))
                .ok_or("outside the time range of the base twists"),
        );
    }
    Ok(out)
}

/// Why each logged joint name that has no entry in `q` goes unused: a
/// mimic joint (its value follows its leader's), a fixed joint of the
/// model, or a name the model lacks; as `name (why)`.
pub fn unused_joint_notes(model: &Model, names: &[String]) -> Vec<String> {
    use velcontact_core::model::JointCoordinate;
    names
        .iter()
        .map(|n| match model.joint(n) {
            Ok(j) => match &j.coordinate {
                JointCoordinate::Mimic { leader, .. } => {
                    format!("{n} (mimic: its position computed from {leader}, its effort added to {leader}'s)")
                }
                JointCoordinate::Independent { .. } => format!("{n} (in the model)"),
            },
            Err(velcontact_core::Error::InvalidArgument { .. }) => {
                format!("{n} (a fixed joint of the model)")
            }
            Err(_) => format!("{n} (not in the model)"),
        })
        .collect()
}
