//! [`ContactTracker`]: its state, the step (flag, impact search, replay)
//! and what it reports; the zero set's hypotheses are gathered in
//! `gather.rs` and scored in `update.rs`.

use super::options::{Alternative, TrackFlag, TrackStep, TrackerOptions};
use super::track::{GroupScratch, Hypo, MAX_TRACKS, Track};
use crate::geometry::Piece;
use crate::localize::impact::{FLAG_DROPOUT, within_dropout};
use crate::localize::velocity::{Candidates, MotionStatus, VelocityLocalizer};
use crate::spatial::{Twist, normal_velocity_row};
use crate::{Error, Result};

/// Follows one contact on one link by scoring every hypothesis of the
/// exact zero set over the whole contact (see the module docs).
#[derive(Clone, Debug)]
pub struct ContactTracker {
    pub(super) localizer: VelocityLocalizer,
    pub(super) options: TrackerOptions,
    pub(super) candidates: Candidates,
    /// Recent steps `(t, twist)` before and during the search for the
    /// impact, oldest first.
    pub(super) history: Vec<(f64, Twist)>,
    /// The twist before the impact, once found.
    pub(super) before: Option<Twist>,
    pub(super) tracks: Vec<Track>,
    pub(super) hypos: Vec<Hypo>,
    pub(super) in_contact: bool,
    /// Time of the flag's rise, and of the impact found.
    pub(super) flag_time: f64,
    pub(super) impact_time: f64,
    /// The largest point-speed jump rate seen in the impact search.
    pub(super) impact_jump: f64,
    pub(super) max_speed: f64,
    pub(super) last_t: Option<f64>,
    /// Time of the last step with the flag set.
    pub(super) last_contact_t: f64,
    /// Steps since the flag dropped inside a contact, held until the drop
    /// outlasts [`FLAG_DROPOUT`] (flicker) or the flag is set again.
    pub(super) dropped: Vec<(f64, Twist)>,
    pub(super) emitted: bool,
    /// Step counter when no times are given (s, at 1 ms a step).
    pub(super) clock: f64,
    /// Candidates of replayed steps (scratch).
    pub(super) replay: Candidates,
    /// Jump rates of the impact search (scratch).
    pub(super) jumps: Vec<f64>,
    /// Grouping of the zero set (scratch).
    pub(super) group: GroupScratch,
    /// Per surface piece: for an edge, which of its two normals the link's
    /// motion can observe (fixed by the surface; others unused).
    pub(super) edge_seen: Vec<[bool; 2]>,
    /// Exponential average (m^2/s^2) of the squared `c_n` of the best face
    /// hypothesis at its predicted place, over [`NOISE_WINDOW`].
    pub(super) resid: f64,
}

impl ContactTracker {
    /// A tracker over a localizer.
    pub fn new(localizer: VelocityLocalizer, options: TrackerOptions) -> Self {
        let s = localizer.surface();
        let edge_seen = s
            .pieces()
            .iter()
            .map(|p| match p {
                Piece::Edge { ends, normals, .. } => normals.map(|m| {
                    ends.iter().any(|e| {
                        s.row_observable(
                            &normal_velocity_row(e, &m),
                            crate::geometry::OBSERVABLE_TOL,
                        )
                    })
                }),
                _ => [false; 2],
            })
            .collect();
        Self {
            edge_seen,
            localizer,
            options,
            candidates: Candidates::default(),
            history: Vec::new(),
            before: None,
            tracks: Vec::with_capacity(MAX_TRACKS),
            hypos: Vec::new(),
            in_contact: false,
            flag_time: 0.0,
            impact_time: 0.0,
            impact_jump: 0.0,
            max_speed: 0.0,
            last_t: None,
            last_contact_t: f64::NEG_INFINITY,
            dropped: Vec::new(),
            emitted: false,
            clock: 0.0,
            replay: Candidates::default(),
            jumps: Vec::new(),
            group: GroupScratch::default(),
            resid: 0.0,
        }
    }

    /// The localizer.
    pub fn localizer(&self) -> &VelocityLocalizer {
        &self.localizer
    }

    /// The options.
    pub fn options(&self) -> &TrackerOptions {
        &self.options
    }

    /// The last step's candidates.
    pub fn candidates(&self) -> &Candidates {
        &self.candidates
    }

    /// Forgets the contact, its hypotheses and the twists before it.
    pub fn reset(&mut self) {
        self.history.clear();
        self.before = None;
        self.tracks.clear();
        self.in_contact = false;
        self.impact_jump = 0.0;
        self.max_speed = 0.0;
        self.last_t = None;
        self.last_contact_t = f64::NEG_INFINITY;
        self.dropped.clear();
        self.emitted = false;
        self.resid = 0.0;
    }

    /// Advances by one sample: the link's body twist and whether it is in
    /// contact. Without times, steps are taken as 1 ms apart.
    pub fn step(&mut self, twist: &Twist, in_contact: bool) -> Result<TrackStep> {
        self.step_with(twist, in_contact, None)
    }

    /// [`ContactTracker::step`] at time `t` (s).
    pub fn step_at(&mut self, t: f64, twist: &Twist, in_contact: bool) -> Result<TrackStep> {
        self.step_timed(Some(t), twist, in_contact, None)
    }

    /// [`ContactTracker::step`] with the step's candidates computed by the
    /// caller (`localizer().candidates_into(twist, None, None, ..)`, for
    /// example in parallel over many steps); the result is the same as
    /// [`ContactTracker::step`]'s. They are swapped in, not copied:
    /// `precomputed` comes back holding an older buffer, to reuse.
    pub fn step_with(
        &mut self,
        twist: &Twist,
        in_contact: bool,
        precomputed: Option<&mut Candidates>,
    ) -> Result<TrackStep> {
        self.step_timed(None, twist, in_contact, precomputed)
    }

    /// The point-speed scale of a twist: `|v| + |w| R`.
    pub(super) fn speed(&self, tw: &Twist) -> f64 {
        crate::localize::impact::point_speed(tw, self.localizer.surface().radius())
    }

    /// The standard deviation (m/s) of `c_n` for a motion of largest point
    /// speed `vmax`.
    ///
    /// It is the larger of the model, `noise * v_max + noise_floor`, and
    /// the noise the data show: the RMS of the best face hypothesis' `c_n`
    /// over the last [`NOISE_WINDOW`] (a velocity estimate's noise is
    /// absolute, so near rest it dwarfs any fraction of the speed).
    pub(super) fn sigma(&self, vmax: f64) -> f64 {
        (self.options.noise * vmax + self.options.noise_floor)
            .max(self.resid.sqrt())
            .max(1e-300)
    }

    pub(super) fn lead(&self) -> f64 {
        self.options.lead
    }

    pub(super) fn settle(&self) -> f64 {
        self.options.settle_time.unwrap_or(0.025)
    }

    /// The general step: at time `t` if known, with precomputed candidates
    /// if given (see [`ContactTracker::step_with`]).
    pub fn step_timed(
        &mut self,
        t: Option<f64>,
        twist: &Twist,
        in_contact: bool,
        precomputed: Option<&mut Candidates>,
    ) -> Result<TrackStep> {
        crate::error::check_finite("twist", twist.to_vector().as_slice())?;
        let t = match t {
            Some(t) => t,
            None => {
                self.clock += 1e-3;
                self.clock
            }
        };
        let dt = self.last_t.map_or(1e-3, |l| (t - l).max(1e-9));
        self.last_t = Some(t);
        // A drop of the flag inside a contact is held for up to
        // FLAG_DROPOUT (flicker): the contact goes on if the flag is set
        // again within it, and ends at the drop otherwise.
        let within = self.in_contact && within_dropout(self.last_contact_t, t, FLAG_DROPOUT);
        if !in_contact && within {
            self.dropped.push((t, *twist));
            return Ok(TrackStep {
                probability: f64::NAN,
                ..Default::default()
            });
        }
        if self.in_contact && !within && (!in_contact || !self.dropped.is_empty()) {
            // The contact ended at the drop; its steps are the history
            // before whatever comes next.
            self.history.clear();
            self.history.append(&mut self.dropped);
            self.in_contact = false;
        }
        self.dropped.clear();
        // The time since the last step in contact (one step's unless a
        // drop was bridged).
        let dt_contact = (t - self.last_contact_t).max(1e-9);
        if !in_contact {
            self.in_contact = false;
            self.tracks.clear();
            self.before = None;
            self.emitted = false;
            self.max_speed = 0.0;
            self.impact_jump = 0.0;
            self.resid = 0.0;
            self.history.push((t, *twist));
            let keep = self.options.lookback + dt;
            let cut = self.history.partition_point(|h| h.0 < t - keep);
            if cut > 0 {
                self.history.drain(..cut);
            }
            return Ok(TrackStep {
                probability: f64::NAN,
                ..Default::default()
            });
        }
        match precomputed {
            Some(c) => std::mem::swap(&mut self.candidates, c),
            None => self
                .localizer
                .candidates_into(twist, None, None, &mut self.candidates)?,
        }
        if !self.in_contact {
            // The flag rose: find the impact among the recent twists and
            // replay the steps since it.
            self.in_contact = true;
            self.flag_time = t;
            self.history.push((t, *twist));
            self.last_contact_t = t;
            let (k, jump) = self.find_impact();
            self.start_at(k, jump)?;
        } else {
            self.last_contact_t = t;
            let searching = t <= self.flag_time + self.lead();
            if searching {
                self.history.push((t, *twist));
                let n = self.history.len();
                let jump = self.jump_rate(n - 1);
                if jump > 2.0 * self.impact_jump && n >= 2 {
                    // A far larger jump after the flag: the real impact (a
                    // flag that leads it). Start again from here.
                    self.start_at(n - 1, jump)?;
                    return Ok(self.emit(twist));
                }
            }
            self.update(t, twist, dt_contact);
        }
        Ok(self.emit(twist))
    }

    /// The weighed jump rate into history step `k` ([`super::impact`]).
    pub(super) fn jump_rate(&self, k: usize) -> f64 {
        if k == 0 {
            return 0.0;
        }
        let (t0, a) = &self.history[k - 1];
        let (t1, b) = &self.history[k];
        crate::localize::impact::jump_rate(self.localizer.surface().radius(), (*t0, a), (*t1, b))
    }

    /// The impact among the history (the flag's step last), by
    /// [`crate::localize::impact::find_impact`] over the last
    /// [`TrackerOptions::lookback`]; the flag's step when none stands out.
    pub(super) fn find_impact(&mut self) -> (usize, f64) {
        let n = self.history.len();
        let t_flag = self.history[n - 1].0;
        let first = self
            .history
            .partition_point(|h| h.0 < t_flag - self.options.lookback);
        let mut jumps = std::mem::take(&mut self.jumps);
        let h = &self.history;
        let (k, max) = crate::localize::impact::find_impact(
            self.localizer.surface().radius(),
            first,
            n,
            |k| (h[k].0, &h[k].1),
            &mut jumps,
        );
        self.jumps = jumps;
        (k.unwrap_or(n - 1), max)
    }

    /// Starts the hypotheses at history step `k` (the impact) and replays
    /// the history from there to its end.
    pub(super) fn start_at(&mut self, k: usize, jump: f64) -> Result<()> {
        self.tracks.clear();
        self.emitted = false;
        self.max_speed = 0.0;
        self.impact_jump = jump;
        self.impact_time = self.history[k].0;
        self.before = if k > 0 {
            Some(self.history[k - 1].1)
        } else {
            None
        };
        let n = self.history.len();
        // The current step's candidates are in `self.candidates`; those of
        // the replayed steps before it are computed into `self.replay` and
        // swapped in for their update.
        for j in k..n - 1 {
            let (tj, tw) = self.history[j];
            let dt = if j > 0 {
                (tj - self.history[j - 1].0).max(1e-9)
            } else {
                1e-3
            };
            self.localizer
                .candidates_into(&tw, None, None, &mut self.replay)?;
            std::mem::swap(&mut self.candidates, &mut self.replay);
            self.update(tj, &tw, dt);
            std::mem::swap(&mut self.candidates, &mut self.replay);
        }
        let (tn, tw) = self.history[n - 1];
        let dt = if n >= 2 {
            (tn - self.history[n - 2].0).max(1e-9)
        } else {
            1e-3
        };
        self.update(tn, &tw, dt);
        Ok(())
    }

    /// The step's outcome from the hypotheses.
    pub(super) fn emit(&mut self, tw: &Twist) -> TrackStep {
        let mut out = TrackStep {
            num_candidates: self.candidates.indices.len(),
            num_clusters: self.candidates.clusters.len(),
            probability: f64::NAN,
            ..Default::default()
        };
        if self.tracks.is_empty() {
            out.flag = TrackFlag::Held;
            return out;
        }
        let best = self
            .tracks
            .iter()
            .map(|t| t.total())
            .fold(f64::NEG_INFINITY, f64::max);
        let z: f64 = self.tracks.iter().map(|t| (t.total() - best).exp()).sum();
        // Order by posterior (the few tracks: a small sort).
        let mut idx: [usize; MAX_TRACKS] = std::array::from_fn(|i| i);
        let n = self.tracks.len();
        idx[..n].sort_by(|&a, &b| self.tracks[b].total().total_cmp(&self.tracks[a].total()));
        let top = self.tracks[idx[0]];
        let p_top = (top.total() - best).exp() / z;
        out.estimate = Some(top.point);
        out.normal = Some(top.normal);
        out.probability = p_top;
        // Alternatives: the next hypotheses, most probable first.
        for (slot, &i) in out.alternatives.iter_mut().zip(&idx[1..n]) {
            let t = self.tracks[i];
            *slot = Some(Alternative {
                point: t.point,
                normal: t.normal,
                probability: (t.total() - best).exp() / z,
            });
        }
        let runner = out.alternatives[0].map_or(0.0, |a| a.probability);
        out.flag = if runner * self.options.ambiguity_ratio >= p_top {
            TrackFlag::Ambiguous
        } else if !self.emitted {
            TrackFlag::Acquired
        } else if !top.seen {
            TrackFlag::Held
        } else {
            TrackFlag::Tracked
        };
        let paused = self.candidates.status == MotionStatus::ZeroMotion
            || self.speed(tw) < self.options.pause_fraction * self.max_speed;
        if paused && out.flag != TrackFlag::Ambiguous {
            out.flag = TrackFlag::Paused;
        }
        self.emitted = true;
        out
    }

    /// Runs the tracker over a series: `twists` (one per step), `in_contact`
    /// flags, and optional sample times `t` (s, increasing; a gap longer than
    /// five median steps ends the contact). Starts from a reset state.
    pub fn track_series(
        &mut self,
        twists: &[Twist],
        in_contact: &[bool],
        t: Option<&[f64]>,
    ) -> Result<Vec<TrackStep>> {
        if in_contact.len() != twists.len() {
            return Err(Error::dim(
                "in_contact",
                format!("{} flags, one per twist", twists.len()),
                in_contact.len(),
            ));
        }
        self.options.validate()?;
        let mut gap = f64::INFINITY;
        if let Some(t) = t {
            if t.len() != twists.len() {
                return Err(Error::dim(
                    "t",
                    format!("{} times, one per twist", twists.len()),
                    t.len(),
                ));
            }
            crate::error::check_times("t", t)?;
            let mut dts: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
            if !dts.is_empty() {
                dts.sort_by(f64::total_cmp);
                gap = 5.0 * dts[dts.len() / 2];
            }
        }
        self.reset();
        self.clock = 0.0;
        let mut out = Vec::with_capacity(twists.len());
        for i in 0..twists.len() {
            if let Some(t) = t {
                if i > 0 && t[i] - t[i - 1] > gap {
                    self.reset();
                }
            }
            let ti = t.map(|t| t[i]);
            out.push(
                self.step_timed(ti, &twists[i], in_contact[i], None)
                    .map_err(|e| match e {
                        Error::NonFinite { index, value, .. } => Error::NonFinite {
                            what: format!("twists[{i}]"),
                            index,
                            value,
                        },
                        e => e,
                    })?,
            );
        }
        Ok(out)
    }
}
