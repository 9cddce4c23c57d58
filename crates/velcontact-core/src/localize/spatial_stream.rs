//! [`SpatialLocalizer`]'s pipeline one step at a time: the same estimates
//! as [`SpatialLocalizer::localize_series_timed`] (which runs on it), each
//! given once the steps after it can no longer change it, so a log of any
//! length runs in the memory of a fraction of a second of steps.
//!
//! A step's estimate waits for what the series form looks at around it:
//! a contact's impact is searched for [`IMPACT_LOOKBACK`] before its flag
//! rises and [`IMPACT_LEAD`] after, and a drop of the flag of at most
//! [`FLAG_DROPOUT`] is bridged; so an estimate comes about
//! `IMPACT_LOOKBACK + IMPACT_LEAD + FLAG_DROPOUT` (0.12 s) after its step.

use std::collections::VecDeque;

use nalgebra::{Isometry3, Point3, Vector3};

use super::impact::{FLAG_DROPOUT, find_impact, find_impact_by, jump_rate, within_dropout};
use super::spatial_pipeline::{IMPACT_LEAD, IMPACT_LOOKBACK, SpatialLocalizer};
use super::velocity::{Candidates, MotionStatus};
use crate::filter::{ParticleFilter, WorldCandidates};
use crate::kinematics::{Data, forward_kinematics, link_twist_in};
use crate::model::Model;
use crate::spatial::Twist;
use crate::{Error, Result};

/// One step as the stream holds it.
#[derive(Clone, Copy, Debug)]
struct Step {
    t: f64,
    tw: Twist,
    pose: Isometry3<f64>,
    flag: bool,
    /// The flag with its short drops bridged.
    held: bool,
    /// The filter (re)starts here: a contact's impact.
    start: bool,
    /// The filter steps here.
    run: bool,
}

/// The spatial pipeline over a stream of steps, with the estimates of
/// [`SpatialLocalizer::localize_series_timed`] (which runs on it), each
/// given once no later step can change it: about `IMPACT_LOOKBACK +
/// IMPACT_LEAD + FLAG_DROPOUT` (0.12 s) after its step, for the impact
/// search around a flag's rise and the bridging of its drops. Push steps
/// with [`SpatialStream::push`], take estimates with
/// [`SpatialStream::pop`], and [`SpatialStream::finish`] at the end.
#[derive(Debug)]
pub struct SpatialStream<'a> {
    sl: &'a SpatialLocalizer,
    /// The surface's radius, the jump rates' length scale.
    r: f64,
    /// Whether steps carry times (without, the flag's timing is trusted:
    /// no impact search, no bridging).
    timed: bool,
    /// Absolute index of `buf[0]`.
    base: usize,
    buf: VecDeque<Step>,
    /// Steps pushed.
    n: usize,
    finished: bool,
    /// The last set flag (absolute) and its time, for bridging.
    last_set: Option<(usize, f64)>,
    /// The run scan: the next step it examines (absolute), the end of the
    /// last run, and the current run (its start `s0`, its flag's rise `k`
    /// and the next step it extends to) while in one.
    next_scan: usize,
    prev_end: usize,
    run: Option<(usize, usize)>,
    /// The filter: the next step to estimate (absolute) and its state.
    next_out: usize,
    filter: ParticleFilter,
    cands: Candidates,
    set: WorldCandidates,
    before: Option<Twist>,
    prev_pose: Option<Isometry3<f64>>,
    active: bool,
    scratch: Vec<f64>,
    out: VecDeque<(usize, Option<Vector3<f64>>)>,
}

impl<'a> SpatialStream<'a> {
    /// A stream over `sl`; `timed` when the steps' times are the samples'
    /// (else the flag's timing is trusted).
    pub fn new(sl: &'a SpatialLocalizer, timed: bool) -> Result<Self> {
        Ok(Self {
            sl,
            r: sl.localizer().surface().radius(),
            timed,
            base: 0,
            buf: VecDeque::new(),
            n: 0,
            finished: false,
            last_set: None,
            next_scan: 0,
            prev_end: 0,
            run: None,
            next_out: 0,
            filter: ParticleFilter::new(*sl.filter_options())?,
            cands: Candidates::default(),
            set: WorldCandidates::default(),
            before: None,
            prev_pose: None,
            active: false,
            scratch: Vec::new(),
            out: VecDeque::new(),
        })
    }

    fn at(&self, k: usize) -> &Step {
        &self.buf[k - self.base]
    }

    fn at_mut(&mut self, k: usize) -> &mut Step {
        &mut self.buf[k - self.base]
    }

    /// The next step: time `t` (s, increasing), the link's body twist and
    /// pose (world), and the contact flag.
    pub fn push(&mut self, t: f64, tw: Twist, pose: Isometry3<f64>, flag: bool) -> Result<()> {
        if self.finished {
            return Err(Error::invalid("push", "a stream not finished", "finished"));
        }
        let after_last = self
            .buf
            .back()
            .is_none_or(|last| t.partial_cmp(&last.t) == Some(std::cmp::Ordering::Greater));
        if !t.is_finite() || !after_last {
            return Err(Error::invalid(
                "t",
                "times increasing from step to step",
                format!("{t} after {:?}", self.buf.back().map(|s| s.t)),
            ));
        }
        let k = self.n;
        self.buf.push_back(Step {
            t,
            tw,
            pose,
            flag,
            held: flag,
            start: false,
            run: false,
        });
        self.n += 1;
        if flag
            && self.timed
            && let Some((i, ti)) = self.last_set
            && k > i + 1
            && within_dropout(ti, t, FLAG_DROPOUT)
        {
            for x in i + 1..k {
                self.at_mut(x).held = true;
            }
        }
        if flag {
            self.last_set = Some((k, t));
        }
        self.advance()
    }

    /// No more steps: every step's estimate becomes available.
    pub fn finish(&mut self) -> Result<()> {
        self.finished = true;
        self.advance()
    }

    /// The next estimate: a step (absolute index) and its world-frame
    /// estimate (`None` outside contact or before the filter could start),
    /// in step order.
    pub fn pop(&mut self) -> Option<(usize, Option<Vector3<f64>>)> {
        self.out.pop_front()
    }

    /// The steps whose bridged flag is final: the flag can no longer be
    /// bridged by a later one.
    fn held_final(&self) -> usize {
        if self.finished || !self.timed {
            return self.n;
        }
        match (self.last_set, self.buf.back()) {
            (Some((i, ti)), Some(last)) if within_dropout(ti, last.t, FLAG_DROPOUT) => i + 1,
            _ => self.n,
        }
    }

    /// Whether the steps after `k` that its impact search reads are in:
    /// past `IMPACT_LEAD` (and the bridging after it), and the step after.
    fn horizon_in(&self, k: usize) -> bool {
        if self.finished || !self.timed {
            return true;
        }
        let last = self.buf.back().expect("a step").t;
        k + 1 < self.n && last > self.at(k).t + IMPACT_LEAD + FLAG_DROPOUT + 1e-9
    }

    /// The first step at or after `from` with `t >= x` (the series form's
    /// `partition_point(|t| t < x)`), among those held.
    fn first_at_or_after(&self, from: usize, x: f64) -> usize {
        let mut i = from.max(self.base);
        while i < self.n && self.at(i).t < x {
            i += 1;
        }
        i
    }

    /// Runs the run scan and the filter as far as the steps in allow, and
    /// drops the steps no longer needed.
    fn advance(&mut self) -> Result<()> {
        self.scan_runs();
        self.run_filter()?;
        // Kept: the step before the next estimate (eq. 9's twist before an
        // impact there), and the steps a later run's impact search may
        // read back to (and the one before); a later run starts at or after
        // the scan's position.
        let scan_pos = match self.run {
            Some((_, x)) => x,
            None => self.next_scan,
        };
        let t_scan = if scan_pos < self.n {
            self.at(scan_pos).t
        } else {
            self.buf.back().map_or(f64::INFINITY, |s| s.t)
        };
        let lookback = self.first_at_or_after(self.prev_end, t_scan - IMPACT_LOOKBACK);
        let keep = self.next_out.min(lookback).min(scan_pos).saturating_sub(1);
        while self.base < keep {
            self.buf.pop_front();
            self.base += 1;
        }
        Ok(())
    }

    /// The series form's scan for contacts (runs of the bridged flag), each
    /// started at its impact, over the steps whose flags are final.
    fn scan_runs(&mut self) {
        let held_end = self.held_final();
        loop {
            if let Some((s0, x)) = self.run {
                // Extending the current run over held steps.
                if x >= held_end {
                    return;
                }
                if self.at(x).held {
                    if x >= s0 {
                        self.at_mut(x).run = true;
                    }
                    self.run = Some((s0, x + 1));
                } else {
                    self.prev_end = x;
                    self.next_scan = x;
                    self.run = None;
                }
                continue;
            }
            let k = self.next_scan;
            if k >= held_end {
                return;
            }
            if !self.at(k).held {
                self.next_scan += 1;
                continue;
            }
            if !self.horizon_in(k) {
                return;
            }
            let s0 = self.impact(k, held_end);
            self.at_mut(s0).start = true;
            for x in s0..k {
                self.at_mut(x).run = true;
            }
            self.run = Some((s0, k));
        }
    }

    /// The first filtered step of the contact whose flag rises at `k`: its
    /// impact when times are known and one stands out, else `k`.
    fn impact(&mut self, k: usize, held_end: usize) -> usize {
        if !self.timed {
            return k;
        }
        let tk = self.at(k).t;
        // The end of the held run, as far as the search reads.
        let pp = {
            let mut i = k;
            while i < self.n && self.at(i).t <= tk + IMPACT_LEAD {
                i += 1;
            }
            i
        };
        let mut e = k;
        while e < pp.min(held_end) && self.at(e).held {
            e += 1;
        }
        let lo = self
            .first_at_or_after(self.base, tk - IMPACT_LOOKBACK)
            .max(self.prev_end);
        let hi = pp.min(e.max(k + 1));
        let r = self.r;
        let mut scratch = std::mem::take(&mut self.scratch);
        let at = |i: usize| {
            let s = self.at(i);
            (s.t, &s.tw)
        };
        let (back, bmax) = find_impact(r, lo, k + 1, at, &mut scratch);
        let (fwd, fmax) = find_impact_by(r, k + 1, hi, at, &mut scratch, false);
        let through =
            back.is_some() && k + 1 < self.n && jump_rate(r, at(k), at(k + 1)) >= 0.5 * bmax;
        self.scratch = scratch;
        match (back, fwd) {
            (_, Some(j)) if fmax > 2.0 * bmax && !through => j,
            (Some(j), _) => j,
            _ => k,
        }
    }

    /// Steps the filter over the steps whose place in a contact is final.
    fn run_filter(&mut self) -> Result<()> {
        // Final: steps before the current run's extent, before the end of
        // the last run, or too early for a later run's impact search.
        let frontier = match self.run {
            Some((_, x)) => x,
            None if self.finished => self.n,
            // Without times no impact is searched for before a flag.
            None if !self.timed => self.next_scan,
            None => {
                let t_scan = if self.next_scan < self.n {
                    self.at(self.next_scan).t
                } else {
                    // Any later flag rises after the last step.
                    self.buf.back().map_or(f64::NEG_INFINITY, |s| s.t)
                };
                let cut = self.first_at_or_after(self.next_out, t_scan - IMPACT_LOOKBACK);
                cut.max(self.prev_end).min(self.next_scan)
            }
        };
        while self.next_out < frontier {
            let k = self.next_out;
            let est = self.filter_step(k)?;
            self.out.push_back((k, est));
            self.next_out += 1;
        }
        Ok(())
    }

    /// The series form's filter loop at step `k`.
    fn filter_step(&mut self, k: usize) -> Result<Option<Vector3<f64>>> {
        let s = *self.at(k);
        if s.start {
            self.before = (k > 0).then(|| self.at(k - 1).tw);
            self.active = false;
        }
        if !s.run {
            self.active = false;
            self.prev_pose = Some(s.pose);
            return Ok(None);
        }
        let (tw, pose) = (s.tw, s.pose);
        let loc = self.sl.localizer();
        loc.candidates_into(&tw, self.before.as_ref(), None, &mut self.cands)?;
        self.set.clear();
        if self.cands.status == MotionStatus::Ok {
            self.set.points.extend(
                self.cands
                    .zero_set
                    .points
                    .iter()
                    .map(|p| (pose * Point3::from(*p)).coords),
            );
            self.set
                .segments
                .extend_from_slice(&self.cands.zero_set.segments);
        }
        if !self.active {
            if !self.set.points.is_empty() {
                self.filter.reset(&self.set)?;
                self.active = true;
            }
        } else {
            let motion = self.prev_pose.map(|p0| pose * p0.inverse());
            self.filter.step(&self.set, motion.as_ref())?;
        }
        if let (true, Some(pj)) = (self.active, self.sl.projector()) {
            self.filter.project_particles(|x| {
                let local = pose.inverse_transform_point(&Point3::from(*x));
                match pj.closest_point_on_face(&local.coords) {
                    Some(q) => (pose * Point3::from(q)).coords,
                    None => *x,
                }
            });
        }
        self.prev_pose = Some(pose);
        let radius = 3.0 * self.sl.filter_options().measurement_std;
        Ok(if self.active && s.flag {
            self.filter.modes(radius, 0.0).first().map(|m| m.0)
        } else {
            None
        })
    }
}

impl SpatialLocalizer {
    /// A stream over this localizer: the same estimates as
    /// [`SpatialLocalizer::localize_series_timed`], a step at a time;
    /// `timed` when the steps' times are the samples'.
    pub fn stream(&self, timed: bool) -> Result<SpatialStream<'_>> {
        SpatialStream::new(self, timed)
    }

    /// Runs the pipeline over `T` steps: `qs`, `qds` row-major `(T, nq)`,
    /// `in_contact` `(T,)`, optional base poses and base body twists (floating
    /// base). Returns one world-frame estimate per step (`None` outside
    /// contact or before the filter could start). Without sample times the
    /// flag's timing is trusted; see
    /// [`SpatialLocalizer::localize_series_timed`].
    ///
    /// Runs on the current rayon pool ([`crate::on_pool`]: from a thread
    /// outside any pool, the whole series moves onto the global pool at
    /// once, rather than each filter step handing its work over).
    #[allow(clippy::too_many_arguments)]
    pub fn localize_series(
        &self,
        model: &Model,
        qs: &[f64],
        qds: &[f64],
        in_contact: &[bool],
        base_poses: Option<&[Isometry3<f64>]>,
        base_twists: Option<&[Twist]>,
    ) -> Result<Vec<Option<Vector3<f64>>>> {
        self.localize_series_timed(model, qs, qds, in_contact, None, base_poses, base_twists)
    }

    /// [`SpatialLocalizer::localize_series`] with sample times `t` (s,
    /// increasing), which let it find each contact's impact in the twists
    /// ([`super::impact`]) within [`IMPACT_LOOKBACK`] before the flag rises
    /// and [`IMPACT_LEAD`] after: eq. 9's twist is the one before the
    /// impact, not before the flag (a flag that lags would test the sign
    /// on a twist already in contact, and keep the wrong side of the
    /// curve), and the filter starts at the impact when the flag is late.
    /// A drop of the flag of at most [`FLAG_DROPOUT`] inside a contact is
    /// bridged: the filter steps on through it. Estimates are still given
    /// only where the flag is set.
    #[allow(clippy::too_many_arguments)]
    pub fn localize_series_timed(
        &self,
        model: &Model,
        qs: &[f64],
        qds: &[f64],
        in_contact: &[bool],
        t: Option<&[f64]>,
        base_poses: Option<&[Isometry3<f64>]>,
        base_twists: Option<&[Twist]>,
    ) -> Result<Vec<Option<Vector3<f64>>>> {
        crate::on_pool(|| {
            let nq = model.nq();
            let n = in_contact.len();
            if qs.len() != n * nq || qds.len() != n * nq {
                return Err(Error::dim(
                    "q, qd",
                    format!("shape ({n}, {nq}) each, one row per in_contact flag"),
                    format!("{} and {} values", qs.len(), qds.len()),
                ));
            }
            for (what, m) in [
                ("base_poses", base_poses.map(|b| b.len())),
                ("base_twists", base_twists.map(|b| b.len())),
            ] {
                if let Some(m) = m {
                    if m != n {
                        return Err(Error::dim(what, format!("{n} entries"), m));
                    }
                }
            }
            if let Some(t) = t {
                if t.len() != n {
                    return Err(Error::dim("t", format!("{n} times"), t.len()));
                }
                crate::error::check_times("t", t)?;
            }
            // Kinematics a step at a time into the stream, which gives each
            // estimate once the steps after it can no longer change it.
            let mut data = Data::new(model);
            let mut stream = self.stream(t.is_some())?;
            let mut out = Vec::with_capacity(n);
            for k in 0..n {
                let q = &qs[k * nq..(k + 1) * nq];
                let qd = &qds[k * nq..(k + 1) * nq];
                let row = |e: Error| match e {
                    Error::NonFinite { what, index, value } => Error::NonFinite {
                        what: format!("{what} at step {k}"),
                        index,
                        value,
                    },
                    e => e,
                };
                forward_kinematics(model, &mut data, q, base_poses.map(|b| &b[k])).map_err(row)?;
                let tw = link_twist_in(
                    model,
                    &mut data,
                    self.link(),
                    qd,
                    base_twists.map(|b| &b[k]),
                )
                .map_err(row)?;
                let pose = data.link_pose(model, self.link());
                // Without times, the steps' order is all the stream needs.
                stream.push(t.map_or(k as f64, |t| t[k]), tw, pose, in_contact[k])?;
                while let Some((_, e)) = stream.pop() {
                    out.push(e);
                }
            }
            stream.finish()?;
            while let Some((_, e)) = stream.pop() {
                out.push(e);
            }
            Ok(out)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{SamplingOptions, Surface};
    use crate::kinematics::{Data, forward_kinematics, link_twist_in};
    use crate::model::{LoadOptions, Model};

    /// A three-joint spatial arm whose last link is a box.
    const URDF: &str = r#"<robot name="arm">
      <link name="base"/>
      <link name="l1"/><link name="l2"/>
      <link name="tip"><collision><origin xyz="0.1 0 0"/><geometry><box size="0.2 0.05 0.04"/></geometry></collision></link>
      <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
      <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.1"/><axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
      <joint name="j3" type="revolute"><parent link="l2"/><child link="tip"/><origin xyz="0.2 0 0"/><axis xyz="1 0 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
    </robot>"#;

    /// `n` steps of smooth motion whose velocities jump at `impacts`, and
    /// a flag pattern: contacts with lagging and leading flags and drops.
    fn scenario(n: usize, seed: u64) -> (Vec<f64>, Vec<f64>, Vec<f64>, Vec<bool>) {
        let mut rng = crate::rng::SplitMix64::new(seed);
        let dt = 0.002;
        let (mut q, mut qd, mut t, mut flag) = (vec![], vec![], vec![], vec![]);
        let mut on = false;
        let mut next_switch = 20 + (rng.uniform() * 60.0) as usize;
        for k in 0..n {
            // Uneven sample times.
            let tk = k as f64 * dt + 0.0004 * rng.uniform();
            let s = if on { 0.2 } else { 1.0 };
            let v = [
                s * (0.8 * (tk * 3.0).sin() + 0.3),
                s * (0.5 * (tk * 2.0).cos() - 0.2),
                s * 0.6 * (tk * 5.0).sin(),
            ];
            qd.extend_from_slice(&v);
            q.extend_from_slice(&[0.3 * tk.sin(), 0.4 + 0.2 * tk.cos(), 0.1 * tk]);
            t.push(tk);
            if k == next_switch {
                on = !on;
                next_switch = k + 15 + (rng.uniform() * 80.0) as usize;
            }
            // The flag lags or leads the motion's change by a few steps,
            // and drops for a step now and then.
            let f = on ^ (rng.uniform() < 0.05);
            flag.push(f);
        }
        (q, qd, t, flag)
    }

    /// The series form as it was before it ran on the stream: the
    /// reference the stream is held to, bit for bit.
    fn reference(
        sl: &SpatialLocalizer,
        model: &Model,
        qs: &[f64],
        qds: &[f64],
        in_contact: &[bool],
        t: Option<&[f64]>,
    ) -> Result<Vec<Option<Vector3<f64>>>> {
        use crate::localize::spatial_pipeline::{IMPACT_LEAD, IMPACT_LOOKBACK};
        let (base_poses, base_twists): (Option<&[Isometry3<f64>]>, Option<&[Twist]>) = (None, None);
        let nq = model.nq();
        let n = in_contact.len();
        // Kinematics of every step first: the impact may lie before
        // the flag.
        let mut data = Data::new(model);
        let mut tws = Vec::with_capacity(n);
        let mut poses = Vec::with_capacity(n);
        for k in 0..n {
            let q = &qs[k * nq..(k + 1) * nq];
            let qd = &qds[k * nq..(k + 1) * nq];
            let row = |e: Error| match e {
                Error::NonFinite { what, index, value } => Error::NonFinite {
                    what: format!("{what} at step {k}"),
                    index,
                    value,
                },
                e => e,
            };
            forward_kinematics(model, &mut data, q, base_poses.map(|b| &b[k])).map_err(row)?;
            tws.push(
                link_twist_in(model, &mut data, sl.link(), qd, base_twists.map(|b| &b[k]))
                    .map_err(row)?,
            );
            poses.push(data.link_pose(model, sl.link()));
        }
        // Each contact's first filtered step: its impact when times
        // are known and one stands out, else the flag's rise.
        let mut start = vec![false; n];
        let mut run = vec![false; n];
        let r = sl.localizer().surface().radius();
        let mut scratch = Vec::new();
        // Flicker bridged when times are known: a drop of the flag
        // within one contact does not start a new one.
        let held = match t {
            Some(t) => crate::localize::impact::bridge_dropouts(in_contact, t, FLAG_DROPOUT),
            None => in_contact.to_vec(),
        };
        let mut k = 0;
        let mut prev_end = 0;
        while k < n {
            if !held[k] {
                k += 1;
                continue;
            }
            let mut e = k;
            while e < n && held[e] {
                e += 1;
            }
            let mut s0 = k;
            if let Some(t) = t {
                // Before the flag (a flag that lags) the latest standing
                // jump; after it (a flag that leads) the first, when
                // that is far larger than any before.
                let lo = t
                    .partition_point(|&x| x < t[k] - IMPACT_LOOKBACK)
                    .max(prev_end);
                let hi = t.partition_point(|&x| x <= t[k] + IMPACT_LEAD).min(e);
                let at = |i: usize| (t[i], &tws[i]);
                let (back, bmax) =
                    crate::localize::impact::find_impact(r, lo, k + 1, at, &mut scratch);
                let (fwd, fmax) =
                    crate::localize::impact::find_impact_by(r, k + 1, hi, at, &mut scratch, false);
                // A run of jumps through the flag's step is one impact,
                // found from before.
                let through = back.is_some()
                    && k + 1 < n
                    && crate::localize::impact::jump_rate(r, at(k), at(k + 1)) >= 0.5 * bmax;
                match (back, fwd) {
                    (_, Some(j)) if fmax > 2.0 * bmax && !through => s0 = j,
                    (Some(j), _) => s0 = j,
                    _ => {}
                }
            }
            start[s0] = true;
            for x in &mut run[s0..e] {
                *x = true;
            }
            prev_end = e;
            k = e;
        }
        let mut filter = ParticleFilter::new(*sl.filter_options())?;
        let mut cands = Candidates::default();
        let mut set = WorldCandidates::default();
        let mut before: Option<Twist> = None;
        let mut prev_pose: Option<Isometry3<f64>> = None;
        let mut active = false;
        let mut out = Vec::with_capacity(n);
        for k in 0..n {
            let (tw, pose) = (tws[k], poses[k]);
            if start[k] {
                before = if k > 0 { Some(tws[k - 1]) } else { None };
                active = false;
            }
            if !run[k] {
                active = false;
                prev_pose = Some(pose);
                out.push(None);
                continue;
            }
            // Eq. 9 holds for the material point struck at impact, which
            // a stationary contact keeps. The first samples after impact
            // still carry the motion from before it, so the test is
            // applied to every set of the contact, not only the first
            // (measured better on the Fig. 10 scenes than dropping it
            // once the filter has converged). A contact that slides far
            // from where it struck may leave the region eq. 9 allows: use
            // the filter directly for those.
            sl.localizer()
                .candidates_into(&tw, before.as_ref(), None, &mut cands)?;
            set.clear();
            if cands.status == MotionStatus::Ok {
                set.points.extend(
                    cands
                        .zero_set
                        .points
                        .iter()
                        .map(|p| (pose * Point3::from(*p)).coords),
                );
                set.segments.extend_from_slice(&cands.zero_set.segments);
            }
            if !active {
                if !set.points.is_empty() {
                    filter.reset(&set)?;
                    active = true;
                }
            } else {
                let motion = prev_pose.map(|p0| pose * p0.inverse());
                filter.step(&set, motion.as_ref())?;
            }
            if let (true, Some(pj)) = (active, &sl.projector()) {
                // Only onto faces: particles whose nearest surface point
                // is on an edge or rim stay where they are.
                filter.project_particles(|x| {
                    let local = pose.inverse_transform_point(&Point3::from(*x));
                    match pj.closest_point_on_face(&local.coords) {
                        Some(q) => (pose * Point3::from(q)).coords,
                        None => *x,
                    }
                });
            }
            prev_pose = Some(pose);
            // The heaviest mode: a pivot leaves minor modes at the other
            // points whose normal line passes through the contact.
            let radius = 3.0 * sl.filter_options().measurement_std;
            out.push(if active && in_contact[k] {
                filter.modes(radius, 0.0).first().map(|m| m.0)
            } else {
                None
            });
        }
        Ok(out)
    }

    #[test]
    fn the_stream_gives_the_series_estimates() {
        let model = Model::from_urdf_str(URDF, &LoadOptions::default()).unwrap();
        let tip = model.link_id("tip").unwrap();
        let surface = Surface::from_link(
            &model,
            tip,
            &SamplingOptions {
                spacing: Some(0.01),
                ..Default::default()
            },
        )
        .unwrap();
        let mut fo = SpatialLocalizer::default_filter_options(&surface);
        fo.num_particles = 200;
        let sl = SpatialLocalizer::new(surface, tip, Some(fo)).unwrap();
        for seed in 0..4 {
            let n = 600;
            let (q, qd, t, flag) = scenario(n, seed);
            for timed in [true, false] {
                let want = reference(&sl, &model, &q, &qd, &flag, timed.then_some(&t[..])).unwrap();
                let series = sl
                    .localize_series_timed(
                        &model,
                        &q,
                        &qd,
                        &flag,
                        timed.then_some(&t[..]),
                        None,
                        None,
                    )
                    .unwrap();
                assert_eq!(series, want, "seed {seed}, timed {timed}: the series form");
                assert!(
                    want.iter().filter(|e| e.is_some()).count() > 50,
                    "seed {seed}"
                );
                let mut data = Data::new(&model);
                let mut st = sl.stream(timed).unwrap();
                let mut got = Vec::new();
                let mut most = 0;
                for k in 0..n {
                    forward_kinematics(&model, &mut data, &q[k * 3..k * 3 + 3], None).unwrap();
                    let tw =
                        link_twist_in(&model, &mut data, tip, &qd[k * 3..k * 3 + 3], None).unwrap();
                    let pose = data.link_pose(&model, tip);
                    let tk = if timed { t[k] } else { k as f64 };
                    st.push(tk, tw, pose, flag[k]).unwrap();
                    while let Some((i, e)) = st.pop() {
                        assert_eq!(i, got.len());
                        got.push(e);
                    }
                    most = most.max(st.buf.len());
                }
                st.finish().unwrap();
                while let Some((_, e)) = st.pop() {
                    got.push(e);
                }
                assert_eq!(got, want, "seed {seed}, timed {timed}");
                // Steps held: about 0.12 s of them (60 at 2 ms; without
                // times none wait), not the series.
                assert!(most < 80, "seed {seed}, timed {timed}: {most} steps held");
            }
        }
    }

    #[test]
    fn times_must_increase() {
        let model = Model::from_urdf_str(URDF, &LoadOptions::default()).unwrap();
        let tip = model.link_id("tip").unwrap();
        let surface = Surface::from_link(&model, tip, &SamplingOptions::default()).unwrap();
        let sl = SpatialLocalizer::new(surface, tip, None).unwrap();
        let mut st = sl.stream(true).unwrap();
        let (tw, pose) = (Twist::zero(), Isometry3::identity());
        st.push(0.0, tw, pose, false).unwrap();
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(st.push(bad, tw, pose, false).is_err(), "{bad}");
        }
        st.push(0.001, tw, pose, true).unwrap();
        st.finish().unwrap();
        assert!(st.push(0.002, tw, pose, false).is_err(), "after finish");
        assert_eq!(std::iter::from_fn(|| st.pop()).count(), 2);
    }
}
