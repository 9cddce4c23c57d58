//! A log streamed from its file in bounded memory, with the steps the
//! in-memory series gives ([`super::steps::SeriesSteps`]), to the bit.
//!
//! Two passes over the file. The survey ([`survey`]) decodes every
//! message and keeps only what the steps need to be fixed in advance:
//! whether every joint state has velocities (else all are differentiated
//! from the positions) and efforts, the log's first time (the origin of
//! `t`), the checks of topics and types, the counts, and for each stream
//! (joint states, contact flags, base poses, base twists) its *lateness*:
//! how far any message's stamp falls behind the latest stamp before it in
//! the file. The steps pass ([`StreamSteps`]) decodes again and puts each
//! stream in stamp order through a heap that releases a message once the
//! stream's latest stamp is more than its lateness past it, since no later
//! message can then come before it. A log in stamp order (lateness 0)
//! holds a message or two per stream; one recorded out of order holds as
//! many as its disorder spans, and at worst the whole log, as the
//! in-memory series does.
//!
//! A step is formed once the flags and base states around its stamp are
//! final: the contact flag is the last one at or before the stamp (ties in
//! file order, the last wins), a base pose or twist is interpolated
//! between the samples on either side (duplicates of a stamp: the first
//! wins), and a base twist differentiated from the poses (when the log
//! has no twists) needs the next step's pose too, so steps are handed on
//! one step late.

use std::cmp::Ordering;
use std::collections::{BinaryHeap, VecDeque};
use std::path::Path;

use anyhow::{Context, Result, anyhow, bail};
use nalgebra::Isometry3;
use velcontact_core::localize::finite_motion_twist;
use velcontact_core::spatial::Twist;

use super::joints::{Columns, JointRows, Kept, ModelJoints};
use super::series::{BaseState, base_at, check_decoded, lerp_pose, lerp_twist, topics_of};
use super::settings::Settings;
use super::steps::{LogInfo, Step, StepSource};
use crate::io::mcap_scan::{Msg, Scan};

/// How far a stream's stamps fall behind, as a file presents them: behind
/// the stream's own latest stamp, and behind the joint states' latest
/// (which bounds a stream that goes quiet, such as contact flags
/// published only when they change).
#[derive(Clone, Copy, Debug, Default)]
struct Lateness {
    /// The latest stamp so far.
    max: Option<i64>,
    /// The most any stamp fell behind the latest before it (ns).
    late: i64,
    /// The most any stamp fell behind the latest joint state's before it
    /// (ns; `None`: no message came after a joint state).
    cross: Option<i64>,
}

impl Lateness {
    /// A message stamped `t`, after joint states whose latest stamp is
    /// `joint` (if any).
    fn see(&mut self, t: i64, joint: Option<i64>) {
        if let Some(m) = self.max {
            self.late = self.late.max(m.saturating_sub(t));
            self.max = Some(m.max(t));
        } else {
            self.max = Some(t);
        }
        if let Some(j) = joint {
            let behind = j.saturating_sub(t);
            self.cross = Some(self.cross.map_or(behind, |c| c.max(behind)));
        }
    }
}

/// What the survey pass found.
pub struct Survey {
    /// The scan's topics, first time and notes, then the joint states
    /// skipped (as the in-memory series has them, before duplicates).
    pub scan: Scan,
    /// What the steps' consumers need to know first.
    pub info: LogInfo,
    /// Whether every joint state carried velocities.
    pub have_velocity: bool,
    /// Base samples with a pose, and with a twist.
    poses: usize,
    twists: usize,
    /// Per stream: joint states, contact flags, base poses, base twists.
    late: [Lateness; 4],
}

/// The survey pass over the log at `path` (named `name`) for the columns
/// `joints`: what [`StreamSteps`] needs before the first step, and every
/// check the in-memory decoding makes of the whole log, with its errors.
/// Runs on the current rayon pool.
pub fn survey(path: &Path, name: &str, s: &Settings, joints: &ModelJoints) -> Result<Survey> {
    let topics = topics_of(s);
    let mut rows = JointRows::new(Columns::Model(joints), name, &s.joint_topic);
    let (mut q, mut qd, mut tau) = (Vec::new(), Vec::new(), Vec::new());
    let mut late = [Lateness::default(); 4];
    let (mut kept, mut poses, mut twists) = (0usize, 0usize, 0usize);
    let (mut have_velocity, mut have_effort) = (true, true);
    let mut skipped = Vec::new();
    let scan = crate::io::log::scan_log(path, &topics, |m, index| {
        match m {
            Msg::Joint(js) => {
                q.clear();
                qd.clear();
                tau.clear();
                match rows.push(js, index, &mut q, &mut qd, &mut tau)? {
                    Kept::Row { velocity, effort } => {
                        kept += 1;
                        have_velocity &= velocity;
                        have_effort &= effort;
                        late[0].see(js.stamp_ns, None);
                    }
                    Kept::Skipped(why) => skipped.push(why),
                }
            }
            Msg::Contact(t, _) => late[1].see(t, late[0].max),
            Msg::Base(b) => {
                if b.pose.is_some() {
                    poses += 1;
                    late[2].see(b.t_ns, late[0].max);
                }
                if b.twist.is_some() {
                    twists += 1;
                    late[3].see(b.t_ns, late[0].max);
                }
            }
        }
        Ok(())
    })?;
    let mut scan = scan;
    scan.skipped.extend(skipped);
    check_decoded(name, s, &scan, kept > 0)?;
    if s.floating_base && poses == 0 {
        return Err(anyhow!("no base poses on the base topics")).context(name.to_string());
    }
    Ok(Survey {
        info: LogInfo {
            steps: kept,
            have_effort,
            extra_names: rows.extra_names,
            flag_topics: super::steps::flag_topics(&scan),
        },
        scan,
        have_velocity,
        poses,
        twists,
        late,
    })
}

/// A message held until its place in stamp order is final; ordered for a
/// min-heap on (stamp, order in the file).
struct Held<T> {
    t: i64,
    seq: u64,
    item: T,
}

impl<T> PartialEq for Held<T> {
    fn eq(&self, o: &Self) -> bool {
        (self.t, self.seq) == (o.t, o.seq)
    }
}
impl<T> Eq for Held<T> {}
impl<T> PartialOrd for Held<T> {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl<T> Ord for Held<T> {
    fn cmp(&self, o: &Self) -> Ordering {
        (o.t, o.seq).cmp(&(self.t, self.seq))
    }
}

/// One stream put in stamp order: a message is released once the latest
/// stamp (the stream's own, or the joint states') is more than the
/// stream's lateness behind it past it, or at the end.
struct Reorder<T> {
    heap: BinaryHeap<Held<T>>,
    seq: u64,
    max: Option<i64>,
    late: Lateness,
    ended: bool,
}

impl<T> Reorder<T> {
    fn new(late: Lateness, ended: bool) -> Self {
        Self {
            heap: BinaryHeap::new(),
            seq: 0,
            max: None,
            late,
            ended,
        }
    }

    fn push(&mut self, t: i64, item: T) {
        self.seq += 1;
        self.max = Some(self.max.map_or(t, |m| m.max(t)));
        self.heap.push(Held {
            t,
            seq: self.seq,
            item,
        });
    }

    /// Every message with a stamp below this has been pushed (`None`: all
    /// have), the joint states' latest stamp so far being `joint` (`None`
    /// for the joint states themselves, or before the first).
    fn frontier(&self, joint: Option<i64>) -> Option<i64> {
        if self.ended {
            return None;
        }
        let own = self
            .max
            .map_or(i64::MIN, |m| m.saturating_sub(self.late.late));
        match (joint, self.late.cross) {
            (None, _) => Some(own),
            // No message of the stream came after a joint state: all are in.
            (Some(_), None) => None,
            (Some(j), Some(c)) => Some(own.max(j.saturating_sub(c))),
        }
    }

    /// The next message in stamp order, if its place is final.
    fn pop(&mut self, joint: Option<i64>) -> Option<(i64, T)> {
        let top = self.heap.peek()?;
        if self.frontier(joint).is_some_and(|f| top.t >= f) {
            return None;
        }
        self.heap.pop().map(|h| (h.t, h.item))
    }

    /// Whether every message stamped at or before `t` has been released
    /// (given the released ones were taken with [`Reorder::pop`]).
    fn covers(&self, t: i64, joint: Option<i64>) -> bool {
        self.frontier(joint).is_none_or(|f| f > t) && self.heap.peek().is_none_or(|h| h.t > t)
    }
}

/// Released samples of a base stream, in stamp order, one per stamp.
struct Samples<T> {
    reorder: Reorder<T>,
    held: VecDeque<(i64, T)>,
    last: Option<i64>,
}

impl<T: Copy> Samples<T> {
    fn new(late: Lateness, ended: bool) -> Self {
        Self {
            reorder: Reorder::new(late, ended),
            held: VecDeque::new(),
            last: None,
        }
    }

    /// Moves the released samples into `held`; a repeat of a stamp is
    /// dropped (the first in the file stays, as the series' dedup keeps).
    fn release(&mut self, joint: Option<i64>) {
        while let Some((t, x)) = self.reorder.pop(joint) {
            if self.last != Some(t) {
                self.last = Some(t);
                self.held.push_back((t, x));
            }
        }
    }

    /// Whether the samples around `t` are final: one at or after it has
    /// been released, every sample has, or `t` is past the stream's last
    /// stamp (the survey's), so that none will come after it.
    fn ready(&self, t: i64, joint: Option<i64>) -> bool {
        self.reorder.frontier(joint).is_none() && self.reorder.heap.is_empty()
            || self.last.is_some_and(|l| l >= t)
            || self.reorder.late.max.is_some_and(|m| t > m)
    }

    /// The sample at `t`, interpolated between those on either side
    /// (`None` outside them), by the series' own `base_at`; drops the
    /// samples no later (larger) `t` can need.
    fn at(&mut self, t: i64, lerp: impl Fn(&T, &T, f64) -> T) -> Option<T> {
        let (out, i) = base_at(self.held.make_contiguous(), t, lerp);
        if i >= 2 {
            self.held.drain(..i - 1);
        }
        out
    }
}

/// A joint state released in stamp order, waiting for its flags and base
/// samples: its stamp and `[q | qd | tau]`.
struct Pending {
    t: i64,
    vals: Vec<f64>,
}

/// A step formed but not yet handed on.
struct Formed {
    t_ns: i64,
    t: f64,
    vals: Vec<f64>,
    contact: bool,
    pose: Option<Isometry3<f64>>,
    twist: Option<Twist>,
}

/// The step before the one being handed on: for the backward difference
/// of the positions and the base twist differentiated from the poses.
struct Prev {
    t: f64,
    q: Vec<f64>,
    pose: Option<Isometry3<f64>>,
}

/// The steps of a log on disk, streamed after its [`survey`].
pub struct StreamSteps<'a> {
    path: &'a Path,
    name: &'a str,
    s: &'a Settings,
    joints: &'a ModelJoints,
    survey: Survey,
    peak: usize,
}

impl<'a> StreamSteps<'a> {
    /// The steps of the log at `path` for the columns `joints`, its survey
    /// taken.
    pub fn new(
        path: &'a Path,
        name: &'a str,
        s: &'a Settings,
        joints: &'a ModelJoints,
        survey: Survey,
    ) -> Self {
        Self {
            path,
            name,
            s,
            joints,
            survey,
            peak: 0,
        }
    }

    /// The most joint states the last [`StepSource::run`] held at once
    /// (waiting for their place in stamp order, their flags or base
    /// samples): what its memory grew to.
    pub fn peak_held(&self) -> usize {
        self.peak
    }
}

impl StepSource for StreamSteps<'_> {
    fn info(&self) -> &LogInfo {
        &self.survey.info
    }

    /// The file is read on a thread of its own, with a rayon pool of one
    /// thread for its chunks, which hands the steps over in batches
    /// through a queue of a few; `f` runs on the calling thread. The
    /// consumer's batches then follow each other as they did in memory,
    /// rather than waiting between them for the file (which cost 15% on
    /// two cores), and a consumer on a rayon pool of any size can wait on
    /// the queue: the reader needs no thread of it.
    fn run(&mut self, f: &mut dyn FnMut(&Step<'_>) -> Result<()>) -> Result<Vec<String>> {
        let this = &*self;
        let (name, nq) = (self.name, self.joints.len());
        let (tx, rx) = std::sync::mpsc::sync_channel::<Box<Handed>>(QUEUED);
        let (back, spare) = std::sync::mpsc::channel::<Box<Handed>>();
        std::thread::scope(|scope| {
            let reader = scope.spawn(move || -> Result<(Vec<String>, usize)> {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(1)
                    .thread_name(|_| "velcontact-log-reader".into())
                    .build()
                    .context("starting the log reader's thread")?;
                pool.install(move || {
                    let mut batch = Box::<Handed>::default();
                    let out = this.read_steps(&mut |st: &Step<'_>| {
                        batch.push(st);
                        if batch.stamps.len() == HANDED {
                            let next = spare.try_recv().unwrap_or_default();
                            tx.send(std::mem::replace(&mut batch, next))
                                .map_err(|_| anyhow!("stopped"))?;
                        }
                        Ok(())
                    })?;
                    if !batch.stamps.is_empty() {
                        // A consumer that stopped has its own error.
                        let _ = tx.send(batch);
                    }
                    Ok(out)
                })
            });
            let mut failed = None;
            while let Ok(mut b) = rx.recv() {
                for k in 0..b.stamps.len() {
                    if let Err(e) = f(&b.step(k, nq)) {
                        failed = Some(e);
                        break;
                    }
                }
                if failed.is_some() {
                    break;
                }
                b.clear();
                let _ = back.send(b);
            }
            // Dropping the queue stops a reader still going.
            drop(rx);
            let read = reader
                .join()
                .map_err(|_| anyhow!("{name}: the log reader's thread panicked"))?;
            match failed {
                Some(e) => Err(e),
                None => read,
            }
        })
        .map(|(skipped, peak)| {
            self.peak = peak;
            skipped
        })
    }
}

/// Steps per batch handed from the reader to the consumer, and batches
/// queued between them: a few thousand steps at most in flight.
const HANDED: usize = 256;
const QUEUED: usize = 4;

/// A batch of steps handed over by the reader.
#[derive(Default)]
struct Handed {
    stamps: Vec<i64>,
    t: Vec<f64>,
    /// Per step `[q | qd | tau]`.
    vals: Vec<f64>,
    base: Vec<Option<BaseState>>,
    contact: Vec<bool>,
}

impl Handed {
    fn push(&mut self, st: &Step<'_>) {
        self.stamps.push(st.stamp_ns);
        self.t.push(st.t);
        self.vals.extend_from_slice(st.q);
        self.vals.extend_from_slice(st.qd);
        self.vals.extend_from_slice(st.tau);
        self.base.push(st.base);
        self.contact.push(st.contact);
    }

    fn step(&self, k: usize, nq: usize) -> Step<'_> {
        let v = &self.vals[3 * nq * k..3 * nq * (k + 1)];
        Step {
            stamp_ns: self.stamps[k],
            t: self.t[k],
            q: &v[..nq],
            qd: &v[nq..2 * nq],
            tau: &v[2 * nq..],
            base: self.base[k],
            contact: self.contact[k],
        }
    }

    fn clear(&mut self) {
        self.stamps.clear();
        self.t.clear();
        self.vals.clear();
        self.base.clear();
        self.contact.clear();
    }
}

impl StreamSteps<'_> {
    /// The steps pass on the calling thread: the file's messages in stamp
    /// order, each step handed to `f` once formed; returns the log's
    /// skipped messages.
    fn read_steps(
        &self,
        f: &mut dyn FnMut(&Step<'_>) -> Result<()>,
    ) -> Result<(Vec<String>, usize)> {
        let (s, name) = (self.s, self.name);
        let sv = &self.survey;
        let nq = self.joints.len();
        let mut st = Stream {
            name,
            topic: &s.joint_topic,
            nq,
            floating: s.floating_base,
            have_velocity: sv.have_velocity,
            have_twists: sv.twists > 0,
            origin: sv.scan.start_ns.unwrap_or(0) as i64,
            joints: Reorder::new(sv.late[0], false),
            last_joint: None,
            contacts: Reorder::new(sv.late[1], s.contact_topic.is_none()),
            flags: VecDeque::new(),
            flag: false,
            poses: Samples::new(sv.late[2], !s.floating_base || sv.poses == 0),
            twists: Samples::new(sv.late[3], !s.floating_base || sv.twists == 0),
            pending: VecDeque::new(),
            formed: VecDeque::new(),
            prev: None,
            free: Vec::new(),
            duplicates: Vec::new(),
            peak: 0,
            qd: vec![0.0; nq],
            row: (Vec::new(), Vec::new()),
        };
        let topics = topics_of(s);
        let mut rows = JointRows::new(Columns::Model(self.joints), name, &s.joint_topic);
        let scan = crate::io::log::scan_log(self.path, &topics, |m, index| {
            match m {
                Msg::Joint(js) => {
                    let mut vals = st.free.pop().unwrap_or_default();
                    vals.clear();
                    if push_row(&mut rows, js, index, &mut vals, &mut st.row)? {
                        st.push_joint(js.stamp_ns, index, vals)?;
                    } else {
                        st.free.push(vals);
                    }
                }
                Msg::Contact(t, b) => st.contacts.push(t, b),
                Msg::Base(b) => {
                    if let Some(p) = b.pose {
                        st.poses.reorder.push(b.t_ns, p);
                    }
                    if let Some(w) = b.twist {
                        st.twists.reorder.push(b.t_ns, w);
                    }
                }
            }
            st.pump(false, f)
        })?;
        if scan.messages != sv.scan.messages {
            bail!(
                "{name}: the log changed while it was read ({} messages on the first pass, {} on the second)",
                sv.scan.messages,
                scan.messages
            );
        }
        st.joints.ended = true;
        st.contacts.ended = true;
        st.poses.reorder.ended = true;
        st.twists.reorder.ended = true;
        st.pump(true, f)?;
        let mut skipped = sv.scan.skipped.clone();
        skipped.append(&mut st.duplicates);
        Ok((skipped, st.peak))
    }
}

/// Appends a kept joint state's `[q | qd | tau]` to `vals` (`row`: scratch
/// for the velocities and efforts); false when it is skipped (the survey
/// listed why).
fn push_row(
    rows: &mut JointRows<'_>,
    js: &crate::io::mcap_scan::JointState,
    index: u64,
    vals: &mut Vec<f64>,
    row: &mut (Vec<f64>, Vec<f64>),
) -> Result<bool> {
    let (qd, tau) = row;
    qd.clear();
    tau.clear();
    match rows.push(js, index, vals, qd, tau)? {
        Kept::Row { .. } => {
            vals.extend_from_slice(qd);
            vals.extend_from_slice(tau);
            Ok(true)
        }
        Kept::Skipped(_) => Ok(false),
    }
}

/// The steps pass's state.
struct Stream<'a> {
    name: &'a str,
    topic: &'a str,
    nq: usize,
    floating: bool,
    have_velocity: bool,
    have_twists: bool,
    origin: i64,
    joints: Reorder<(u64, Vec<f64>)>,
    last_joint: Option<i64>,
    contacts: Reorder<bool>,
    /// Released flags not yet passed by a step.
    flags: VecDeque<(i64, bool)>,
    /// The last flag passed.
    flag: bool,
    poses: Samples<Isometry3<f64>>,
    twists: Samples<Twist>,
    pending: VecDeque<Pending>,
    formed: VecDeque<Formed>,
    prev: Option<Prev>,
    /// Spare row buffers.
    free: Vec<Vec<f64>>,
    /// The duplicates of a stamp dropped, with the reason.
    duplicates: Vec<String>,
    /// The most joint states held at once.
    peak: usize,
    /// The handed-on step's velocities when differentiated.
    qd: Vec<f64>,
    /// Scratch for a message's velocities and efforts.
    row: (Vec<f64>, Vec<f64>),
}

impl Stream<'_> {
    fn push_joint(&mut self, t: i64, index: u64, vals: Vec<f64>) -> Result<()> {
        if self.last_joint.is_some_and(|l| t < l) {
            bail!(
                "{}: the log changed while it was read (topic {}, message {index} is earlier than its first pass allowed)",
                self.name,
                self.topic
            );
        }
        self.joints.push(t, (index, vals));
        Ok(())
    }

    /// Releases what is final, forms the steps whose surroundings are, and
    /// hands on all but the last formed (all of them at the end).
    fn pump(&mut self, end: bool, f: &mut dyn FnMut(&Step<'_>) -> Result<()>) -> Result<()> {
        while let Some((t, (index, vals))) = self.joints.pop(None) {
            if self.last_joint == Some(t) {
                self.duplicates.push(format!(
                    "{}: topic {}, message {index}: duplicate stamp {t} ns",
                    self.name, self.topic
                ));
                self.free.push(vals);
                continue;
            }
            self.last_joint = Some(t);
            self.pending.push_back(Pending { t, vals });
        }
        let joint = self.joints.max;
        while let Some(c) = self.contacts.pop(joint) {
            self.flags.push_back(c);
        }
        self.poses.release(joint);
        self.twists.release(joint);
        while let Some(p) = self.pending.front() {
            let t = p.t;
            if !self.contacts.covers(t, joint)
                || self.floating
                    && (!self.poses.ready(t, joint)
                        || self.have_twists && !self.twists.ready(t, joint))
            {
                break;
            }
            let p = self.pending.pop_front().expect("front");
            while let Some(&(ft, v)) = self.flags.front() {
                if ft > t {
                    break;
                }
                self.flag = v;
                self.flags.pop_front();
            }
            let (pose, twist) = if self.floating {
                (
                    self.poses.at(t, lerp_pose),
                    if self.have_twists {
                        self.twists.at(t, lerp_twist)
                    } else {
                        None
                    },
                )
            } else {
                (None, None)
            };
            self.formed.push_back(Formed {
                t_ns: t,
                t: (t - self.origin) as f64 * 1e-9,
                vals: p.vals,
                contact: self.flag,
                pose,
                twist,
            });
        }
        let held = self.joints.heap.len() + self.pending.len() + self.formed.len();
        self.peak = self.peak.max(held);
        let done = end && self.pending.is_empty();
        while self.formed.len() >= 2 || done && !self.formed.is_empty() {
            self.hand_on(f)?;
        }
        Ok(())
    }

    /// Hands on the first formed step, the one after it (if any) known.
    fn hand_on(&mut self, f: &mut dyn FnMut(&Step<'_>) -> Result<()>) -> Result<()> {
        let nq = self.nq;
        let cur = self.formed.pop_front().expect("a formed step");
        let next = self.formed.front();
        let q = &cur.vals[..nq];
        let qd: &[f64] = if self.have_velocity || nq == 0 {
            &cur.vals[nq..2 * nq]
        } else {
            match &self.prev {
                None if next.is_none() => {
                    bail!(
                        "{}: one usable joint state and no velocities to go with it",
                        self.name
                    )
                }
                None => self.qd.fill(0.0),
                Some(p) => {
                    let dt = cur.t - p.t;
                    for c in 0..nq {
                        self.qd[c] = (q[c] - p.q[c]) / dt;
                    }
                }
            }
            &self.qd
        };
        let base: Option<BaseState> = if self.floating {
            Some(match cur.pose {
                None => Err("outside the time range of the base poses"),
                Some(p) => {
                    let tw = if self.have_twists {
                        cur.twist
                    } else {
                        // Differentiated from the poses (central where
                        // possible), as the series does.
                        let a = self.prev.as_ref().map(|p| (p.t, p.pose));
                        let b = next.map(|n| (n.t, n.pose));
                        let (a, b) = match (a, b) {
                            (None, None) => (None, None),
                            (a, b) => (
                                Some(a.unwrap_or((cur.t, cur.pose))),
                                Some(b.unwrap_or((cur.t, cur.pose))),
                            ),
                        };
                        match (a, b) {
                            (Some((ta, Some(pa))), Some((tb, Some(pb)))) => Some(
                                finite_motion_twist(&pa, &pb, tb - ta)
                                    .context(self.name.to_string())?,
                            ),
                            _ => None,
                        }
                    };
                    tw.map(|w| (p, w))
                        .ok_or("outside the time range of the base twists")
                }
            })
        } else {
            None
        };
        f(&Step {
            stamp_ns: cur.t_ns,
            t: cur.t,
            q,
            qd,
            tau: &cur.vals[2 * nq..3 * nq],
            base,
            contact: cur.contact,
        })?;
        let mut prev_q = self.prev.take().map(|p| p.q).unwrap_or_default();
        prev_q.clear();
        prev_q.extend_from_slice(q);
        self.prev = Some(Prev {
            t: cur.t,
            q: prev_q,
            pose: cur.pose,
        });
        self.free.push(cur.vals);
        Ok(())
    }
}
