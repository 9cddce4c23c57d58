//! Tracking a contact through time (Sec. IV, the DD Hand experiment) as a
//! choice among hypotheses.
//!
//! Every connected piece of the exact zero set of `c_n` is a contact
//! hypothesis: it is consistent with *some* stationary obstacle (the
//! envelope of the moving surface), so no single instant can tell them
//! apart. The tracker keeps every hypothesis alive as a track on the link
//! surface and scores each over the whole contact by how well it predicts
//! the velocity constraint, step by step:
//!
//! * **Face tracks** (one normal `n`): under the hypothesis, `c_n = n . (v +
//!   w x c)` is zero at the contact, which is known to within how far it may
//!   have slid since the last step, `s`. With `g = |n x w|` the rate at
//!   which `c_n` changes along the face and `sigma` the noise of `c_n`, the
//!   predictive density of the observation is `N(c_n(c_pred); 0, sigma^2 +
//!   g^2 s^2)`.
//! * **Edge and corner tracks** (a cone of normals): the hypothesis leaves
//!   the normal free within the cone, so `c_n` is anywhere in the cone's
//!   range `[lo, hi]`: the density is `P(0 in [lo, hi] + noise) / (hi -
//!   lo)`. A face predicts `c_n = 0` sharply; a cone, over its whole range;
//!   so a measure-zero edge that is a candidate at almost every instant
//!   whatever the motion carries little evidence per step, and loses to a
//!   face that keeps its zero where it was predicted. When the edge is
//!   the contact, no face zero persists nearby and the edge wins.
//! * **Eq. 9** at impact: a track born at the impact is weighed by the
//!   probability that its point was approaching, `P(c_n(t0-) > margin)`,
//!   with `t0-` the twist before the impact *found in the twists* (the
//!   largest jump of the point speed within [`TrackerOptions::lookback`]
//!   before the contact flag and [`TrackerOptions::lead`] after it), not the
//!   step before the flag, which may already be in contact.
//! * **Persistence**: a track born after the impact starts
//!   [`TrackerOptions::switch_penalty`] nats below the best track, the prior
//!   odds that the contact moved to a new place.
//!
//! Each step's log-likelihood is taken against a uniform outlier density
//! over `[-v_max, v_max]` (with weight [`TrackerOptions::outlier`]), so one
//! bad step costs at most a bounded amount; a step in which the link barely
//! moves gives every hypothesis about the same density and so carries no
//! evidence. Gates and noise are in m, m/s, or fractions of the link's
//! largest point speed `v_max`: nothing depends on the sample spacing.

use nalgebra::Vector3;

use super::cluster::UnionFind;
use super::impact::FLAG_DROPOUT;
use super::velocity::{Candidates, MotionStatus, VelocityLocalizer};
use crate::geometry::{Piece, SampleKind};
use crate::spatial::{Twist, normal_velocity_row};
use crate::{Error, Result};

/// Options of a [`ContactTracker`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackerOptions {
    /// Kept for compatibility; hypotheses are no longer acquired afresh a
    /// fixed number of steps after the flag (the impact is found in the
    /// twists instead, see [`TrackerOptions::lead`]). Unused.
    pub settle_steps: usize,
    /// How long (s) after the impact found in the twists the contact is
    /// settling: hypotheses born then are tested by eq. 9, and none is
    /// scored yet, since while the contact compresses `c_n` at the contact
    /// is the compression rate, not zero. `None`: 0.025 s (an impact's
    /// transient lasts tens of milliseconds in soft-contact simulators and
    /// compliant robots). Default `None`.
    pub settle_time: Option<f64>,
    /// The largest jump (m) of a track between steps. Default `None`: twice
    /// the link's largest point speed times the step, plus three standard
    /// deviations of the zero set's position.
    pub max_jump: Option<f64>,
    /// Below this fraction of the contact's largest point speed so far the
    /// link counts as paused and the estimate is held. Default 0.02.
    pub pause_fraction: f64,
    /// A runner-up whose posterior is at least the best's divided by this
    /// makes the step ambiguous. Default 20 (the best must be 95% sure
    /// against a single rival).
    pub ambiguity_ratio: f64,
    /// The standard deviation of `c_n` as a fraction of the link's largest
    /// point speed (velocity noise, soft-contact compression, model error).
    /// Default 0.01.
    pub noise: f64,
    /// A floor (m/s) on that standard deviation, and on the noise the
    /// tracks assume when they follow the zero set (so a track is filtered
    /// even on data that look exact). Default 1e-4; 0 on noiseless
    /// (simulated) data to follow the exact zero set.
    pub noise_floor: f64,
    /// How long (s) before the contact flag the impact may have happened
    /// (a flag that lags). Default 0.06.
    pub lookback: f64,
    /// How long (s) after the contact flag the impact may still come (a flag
    /// that leads it; simulators with a collision margin flag contact a few
    /// milliseconds before the twist changes). Default 0.04.
    pub lead: f64,
    /// Prior odds (nats) against a hypothesis born after the impact. Default
    /// 20.
    pub switch_penalty: f64,
    /// Weight of the outlier density in each step's likelihood. Default 0.05.
    pub outlier: f64,
    /// The rounding radius (m) of the link's edges and corners, which
    /// gives an edge hypothesis its prior against a face: a contact
    /// anywhere on the surface is equally likely a priori, and an edge's
    /// share of the surface that the velocity constraint leaves compatible
    /// is `edge_radius / d` of a face's, `d` the distance from the centre
    /// of rotation (taken as the surface's radius). Default 1 mm.
    pub edge_radius: f64,
}

impl Default for TrackerOptions {
    fn default() -> Self {
        Self {
            settle_steps: 3,
            settle_time: None,
            max_jump: None,
            pause_fraction: 0.02,
            ambiguity_ratio: 20.0,
            noise: 0.03,
            noise_floor: 1e-4,
            lookback: 0.06,
            lead: 0.04,
            switch_penalty: 20.0,
            outlier: 0.05,
            edge_radius: 1e-3,
        }
    }
}

impl TrackerOptions {
    /// Checks every option, naming the first bad one.
    pub fn validate(&self) -> Result<()> {
        let bad = |what: &str, expected: &str, got: f64| {
            Err(Error::InvalidArgument {
                what: what.into(),
                expected: expected.into(),
                got: format!("{got}"),
            })
        };
        let nonneg = |x: f64| x >= 0.0 && x.is_finite();
        if let Some(j) = self.max_jump {
            if !(j > 0.0 && j.is_finite()) {
                return bad("max_jump", "a positive length in m", j);
            }
        }
        if let Some(s) = self.settle_time {
            if !nonneg(s) {
                return bad("settle_time", "a non-negative time in s", s);
            }
        }
        for (what, x) in [
            ("pause_fraction", self.pause_fraction),
            ("noise", self.noise),
            ("noise_floor", self.noise_floor),
            ("lookback", self.lookback),
            ("lead", self.lead),
            ("switch_penalty", self.switch_penalty),
            ("edge_radius", self.edge_radius),
        ] {
            if !nonneg(x) {
                return bad(what, "a non-negative finite number", x);
            }
        }
        if !(self.ambiguity_ratio >= 1.0 && self.ambiguity_ratio.is_finite()) {
            return bad(
                "ambiguity_ratio",
                "a finite ratio >= 1",
                self.ambiguity_ratio,
            );
        }
        if !(self.outlier > 0.0 && self.outlier < 1.0) {
            return bad("outlier", "a probability in (0, 1)", self.outlier);
        }
        if !(self.noise > 0.0 || self.noise_floor > 0.0) {
            return bad("noise", "noise or noise_floor above zero", self.noise);
        }
        Ok(())
    }
}

/// What happened at a step.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum TrackFlag {
    /// Not in contact.
    #[default]
    NoContact,
    /// The first estimate of a contact.
    Acquired,
    /// Followed from the previous estimate.
    Tracked,
    /// Held: the link paused (near-zero twist).
    Paused,
    /// Held: no candidate within reach of the best hypothesis (or none at
    /// all, or a motion that does not localize).
    Held,
    /// The evidence does not separate the best hypothesis from another one
    /// (see [`TrackStep::alternatives`]).
    Ambiguous,
}

impl TrackFlag {
    /// The flag's name in snake case, as the CLI's CSV and the Python
    /// bindings write it.
    pub fn name(self) -> &'static str {
        match self {
            TrackFlag::NoContact => "no_contact",
            TrackFlag::Acquired => "acquired",
            TrackFlag::Tracked => "tracked",
            TrackFlag::Paused => "paused",
            TrackFlag::Held => "held",
            TrackFlag::Ambiguous => "ambiguous",
        }
    }
}

/// How many alternatives a [`TrackStep`] carries.
pub const MAX_ALTERNATIVES: usize = 3;

/// A hypothesis other than the estimate, with its posterior probability.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Alternative {
    /// The point (link frame, m).
    pub point: Vector3<f64>,
    /// The normal there.
    pub normal: Vector3<f64>,
    /// Its posterior probability among the hypotheses.
    pub probability: f64,
}

/// One step's outcome.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct TrackStep {
    /// The estimate (link frame, m), if any.
    pub estimate: Option<Vector3<f64>>,
    /// The normal at the estimate.
    pub normal: Option<Vector3<f64>>,
    /// Number of candidate samples this step.
    pub num_candidates: usize,
    /// Number of clusters this step.
    pub num_clusters: usize,
    /// What happened.
    pub flag: TrackFlag,
    /// The estimate's posterior probability among the hypotheses (NaN
    /// without an estimate).
    pub probability: f64,
    /// The next most probable hypotheses, most probable first (`None`
    /// past the last).
    pub alternatives: [Option<Alternative>; MAX_ALTERNATIVES],
}

/// The time constant (s) over which the noise of `c_n` is learnt from the
/// data (see `ContactTracker::sigma`).
pub const NOISE_WINDOW: f64 = 0.05;

/// The most hypotheses kept at once.
const MAX_TRACKS: usize = 32;
/// Hypotheses further than this (nats) below the best are dropped.
const PRUNE: f64 = 60.0;
/// The floor of eq. 9's probability (a point that was not seen approaching
/// is unlikely, not impossible: velocities are noisy).
const EQ9_FLOOR: f64 = 1e-4;

/// A hypothesis: a contact point moving on the link surface.
#[derive(Clone, Copy, Debug)]
struct Track {
    point: Vector3<f64>,
    normal: Vector3<f64>,
    /// The cone of normals (equal for a face).
    cone: [Vector3<f64>; 2],
    is_cone: bool,
    /// Rate of the point over the surface (link frame, m/s).
    velocity: Vector3<f64>,
    /// Accumulated log-likelihood ratio, with its prior.
    score: f64,
    /// Born at the impact (eq. 9 applies) rather than after it.
    at_impact: bool,
    /// Eq. 9's log-probability (0 when born after the impact).
    eq9: f64,
    /// Whether it was matched to a zero-set cluster this step.
    seen: bool,
    /// How long (s) it has gone unmatched.
    unseen: f64,
    /// Variance (m^2) of its position, the covariance (m^2/s) of position
    /// and rate, and the variance (m^2/s^2) of its rate: a
    /// constant-velocity Kalman filter, the same along every axis.
    var: f64,
    cov_pv: f64,
    var_v: f64,
}

impl Track {
    fn total(&self) -> f64 {
        self.score + self.eq9
    }

    /// The direction that names its piece: a face's normal, or an edge's
    /// bisector (an edge's zero normal moves within its cone).
    fn normal_key(&self) -> Vector3<f64> {
        key(self.is_cone, &self.normal, &self.cone)
    }
}

fn key(is_cone: bool, normal: &Vector3<f64>, cone: &[Vector3<f64>; 2]) -> Vector3<f64> {
    if is_cone {
        (cone[0] + cone[1]).try_normalize(1e-12).unwrap_or(cone[0])
    } else {
        *normal
    }
}

impl Hypo {
    fn normal_key(&self) -> Vector3<f64> {
        key(self.is_cone, &self.normal, &self.cone)
    }
}

/// Scratch of [`ContactTracker::gather`]: the zero set's points grouped
/// into parts.
#[derive(Clone, Debug, Default)]
struct GroupScratch {
    kind: Vec<(bool, u32, Vector3<f64>, Vector3<f64>)>,
    uf: UnionFind,
    order: Vec<u32>,
    slot: Vec<u32>,
    sums: Vec<(Vector3<f64>, usize, f64, u32)>,
}

/// A zero-set part with the cone of the piece it lies on.
#[derive(Clone, Copy, Debug)]
struct Hypo {
    point: Vector3<f64>,
    normal: Vector3<f64>,
    cone: [Vector3<f64>; 2],
    is_cone: bool,
}

/// The constant-velocity prediction of track `t` over `dt` with white
/// acceleration of standard deviation `acc` (m/s^2): its covariance grows;
/// its position is left where it was (the caller predicts from it).
fn predict(t: &mut Track, dt: f64, acc: f64) {
    let q = acc * acc;
    t.var += 2.0 * dt * t.cov_pv + dt * dt * t.var_v + q * dt.powi(4) / 4.0;
    t.cov_pv += dt * t.var_v + q * dt.powi(3) / 2.0;
    t.var_v += q * dt * dt;
}

/// Moves track `t`, predicted at `pred`, towards hypothesis `h` whose
/// position has variance `mv`, by the Kalman gains of its position and
/// rate: a zero set that the step determines poorly (the link barely
/// turning) barely moves the track, and exact data move it onto the exact
/// zero set. The rate is kept within `vcap` (m/s): a contact migrates over
/// the link no faster than the link's points move (sliding) plus its
/// turning over the obstacle (rolling), so a zero set that sweeps faster is
/// not followed as a contact.
fn absorb(t: &mut Track, h: &Hypo, pred: Vector3<f64>, mv: f64, vcap: f64) {
    let s = t.var + mv;
    let (kp, kv) = (t.var / s, t.cov_pv / s);
    let nu = h.point - pred;
    t.point = pred + nu * kp;
    t.velocity += nu * kv;
    let sp = t.velocity.norm();
    if sp > vcap {
        t.velocity *= vcap / sp;
    }
    let (p, c) = (t.var, t.cov_pv);
    t.var = (1.0 - kp) * p;
    t.cov_pv = (1.0 - kp) * c;
    t.var_v -= kv * c;
    t.normal = h.normal;
    t.cone = h.cone;
    t.is_cone = h.is_cone;
    t.seen = true;
    t.unseen = 0.0;
}

/// The standard normal CDF, to about 1e-7 (Numerical Recipes' `erfc`).
fn normal_cdf(x: f64) -> f64 {
    let z = x.abs() / std::f64::consts::SQRT_2;
    let t = 1.0 / (1.0 + 0.5 * z);
    let erfc = t
        * (-z * z - 1.26551223
            + t * (1.00002368
                + t * (0.37409196
                    + t * (0.09678418
                        + t * (-0.18628806
                            + t * (0.27886807
                                + t * (-1.13520398
                                    + t * (1.48851587 + t * (-0.82215223 + t * 0.17087277)))))))))
            .exp();
    if x >= 0.0 {
        1.0 - 0.5 * erfc
    } else {
        0.5 * erfc
    }
}

/// `ln N(y; 0, s^2)`.
fn ln_normal(y: f64, s: f64) -> f64 {
    -0.5 * (y / s).powi(2) - s.ln() - 0.918_938_533_204_672_7
}

/// Follows one contact on one link by scoring every hypothesis of the
/// exact zero set over the whole contact (see the module docs).
#[derive(Clone, Debug)]
pub struct ContactTracker {
    localizer: VelocityLocalizer,
    options: TrackerOptions,
    candidates: Candidates,
    /// Recent steps `(t, twist)` before and during the search for the
    /// impact, oldest first.
    history: Vec<(f64, Twist)>,
    /// The twist before the impact, once found.
    before: Option<Twist>,
    tracks: Vec<Track>,
    hypos: Vec<Hypo>,
    in_contact: bool,
    /// Time of the flag's rise, and of the impact found.
    flag_time: f64,
    impact_time: f64,
    /// The largest point-speed jump rate seen in the impact search.
    impact_jump: f64,
    max_speed: f64,
    last_t: Option<f64>,
    /// Time of the last step with the flag set.
    last_contact_t: f64,
    /// Steps since the flag dropped inside a contact, held until the drop
    /// outlasts [`FLAG_DROPOUT`] (flicker) or the flag is set again.
    dropped: Vec<(f64, Twist)>,
    emitted: bool,
    /// Step counter when no times are given (s, at 1 ms a step).
    clock: f64,
    /// Candidates of replayed steps (scratch).
    replay: Candidates,
    /// Jump rates of the impact search (scratch).
    jumps: Vec<f64>,
    /// Grouping of the zero set (scratch).
    group: GroupScratch,
    /// Per surface piece: for an edge, which of its two normals the link's
    /// motion can observe (fixed by the surface; others unused).
    edge_seen: Vec<[bool; 2]>,
    /// Exponential average (m^2/s^2) of the squared `c_n` of the best face
    /// hypothesis at its predicted place, over [`NOISE_WINDOW`].
    resid: f64,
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
    fn speed(&self, tw: &Twist) -> f64 {
        super::impact::point_speed(tw, self.localizer.surface().radius())
    }

    /// The standard deviation (m/s) of `c_n` for a motion of largest point
    /// speed `vmax`.
    ///
    /// It is the larger of the model, `noise * v_max + noise_floor`, and
    /// the noise the data show: the RMS of the best face hypothesis' `c_n`
    /// over the last [`NOISE_WINDOW`] (a velocity estimate's noise is
    /// absolute, so near rest it dwarfs any fraction of the speed).
    fn sigma(&self, vmax: f64) -> f64 {
        (self.options.noise * vmax + self.options.noise_floor)
            .max(self.resid.sqrt())
            .max(1e-300)
    }

    fn lead(&self) -> f64 {
        self.options.lead
    }

    fn settle(&self) -> f64 {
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
        let within = self.in_contact && t - self.last_contact_t <= FLAG_DROPOUT + 1e-9;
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
    fn jump_rate(&self, k: usize) -> f64 {
        if k == 0 {
            return 0.0;
        }
        let (t0, a) = &self.history[k - 1];
        let (t1, b) = &self.history[k];
        super::impact::jump_rate(self.localizer.surface().radius(), (*t0, a), (*t1, b))
    }

    /// The impact among the history (the flag's step last), by
    /// [`super::impact::find_impact`] over the last
    /// [`TrackerOptions::lookback`]; the flag's step when none stands out.
    fn find_impact(&mut self) -> (usize, f64) {
        let n = self.history.len();
        let t_flag = self.history[n - 1].0;
        let first = self
            .history
            .partition_point(|h| h.0 < t_flag - self.options.lookback);
        let mut jumps = std::mem::take(&mut self.jumps);
        let h = &self.history;
        let (k, max) = super::impact::find_impact(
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
    fn start_at(&mut self, k: usize, jump: f64) -> Result<()> {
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

    /// The hypotheses of this step's candidates. With an exact zero set:
    /// its connected parts, each on one kind of piece, grouped here from the
    /// zero set itself (not from the localizer's clusters, whose joining
    /// radius is a fraction of the sample spacing): points joined by a
    /// segment, or at the same place on pieces of the same kind, belong
    /// together; a part lies either on faces of one normal (or one curved
    /// piece), or on one edge whose two normals the motion sees, which is a
    /// cone. Each part's hypothesis is its point nearest the part's mean.
    /// Without a zero set (sampled candidates): the clusters, with the kind
    /// of their nearest candidate sample.
    fn gather(&mut self) {
        self.hypos.clear();
        let s = self.localizer.surface();
        let c = &self.candidates;
        let zs = &c.zero_set;
        if !zs.points.is_empty() {
            let n = zs.points.len();
            let sc = &mut self.group;
            sc.kind.clear();
            // Per point: (is_cone, class id, normal or first cone normal,
            // second cone normal).
            for i in 0..n {
                let piece = zs.pieces.get(i).and_then(|&p| s.pieces().get(p as usize));
                let (mut cone, mut normal) = (false, zs.normals[i]);
                let mut second = normal;
                let mut class = u32::MAX; // flat: grouped by normal
                match piece {
                    Some(Piece::Edge { normals, .. }) => {
                        match self.edge_seen[zs.pieces[i] as usize] {
                            [true, true] => {
                                cone = true;
                                normal = normals[0];
                                second = normals[1];
                                class = zs.pieces[i];
                            }
                            [true, false] => normal = normals[0],
                            [false, true] => normal = normals[1],
                            _ => {}
                        }
                        if !cone {
                            second = normal;
                        }
                    }
                    Some(Piece::Triangle { .. }) | Some(Piece::Segment { .. }) | None => {}
                    Some(_) => class = zs.pieces[i], // curved: one piece
                }
                sc.kind.push((cone, class, normal, second));
            }
            sc.uf.reset(n);
            let same = |a: &(bool, u32, Vector3<f64>, Vector3<f64>),
                        b: &(bool, u32, Vector3<f64>, Vector3<f64>)| {
                a.0 == b.0 && a.1 == b.1 && (a.1 != u32::MAX || a.2.dot(&b.2) > 1.0 - 1e-9)
            };
            for seg in &zs.segments {
                let (x, y) = (seg[0], seg[1]);
                if same(&sc.kind[x as usize], &sc.kind[y as usize]) {
                    sc.uf.union(x, y);
                }
            }
            // Points at the same place (shared by neighbouring pieces).
            let tol2 = (1e-9 * s.radius().max(1e-9)).powi(2);
            sc.order.clear();
            sc.order.extend(0..n as u32);
            sc.order
                .sort_by(|&a, &b| zs.points[a as usize].x.total_cmp(&zs.points[b as usize].x));
            for ia in 0..n {
                let a = sc.order[ia] as usize;
                for &b in &sc.order[ia + 1..] {
                    let b = b as usize;
                    if zs.points[b].x - zs.points[a].x > tol2.sqrt() {
                        break;
                    }
                    if (zs.points[a] - zs.points[b]).norm_squared() <= tol2
                        && same(&sc.kind[a], &sc.kind[b])
                    {
                        sc.uf.union(a as u32, b as u32);
                    }
                }
            }
            // Means per part, then each part's point nearest its mean.
            sc.sums.clear();
            sc.slot.clear();
            sc.slot.resize(n, u32::MAX);
            for i in 0..n {
                let r = sc.uf.find(i as u32) as usize;
                if sc.slot[r] == u32::MAX {
                    sc.slot[r] = sc.sums.len() as u32;
                    sc.sums
                        .push((Vector3::zeros(), 0usize, f64::INFINITY, 0u32));
                }
                let e = &mut sc.sums[sc.slot[r] as usize];
                e.0 += zs.points[i];
                e.1 += 1;
            }
            for i in 0..n {
                let r = sc.uf.find(i as u32) as usize;
                let e = &mut sc.sums[sc.slot[r] as usize];
                let d = (zs.points[i] - e.0 / e.1 as f64).norm_squared();
                if d < e.2 {
                    e.2 = d;
                    e.3 = i as u32;
                }
            }
            for e in &sc.sums {
                let i = e.3 as usize;
                let (cone, _, normal, second) = sc.kind[i];
                self.hypos.push(Hypo {
                    point: zs.points[i],
                    normal: if cone { zs.normals[i] } else { normal },
                    cone: [normal, second],
                    is_cone: cone,
                });
            }
            return;
        }
        for cl in &c.clusters {
            let (mut cone, mut is_cone) = ([cl.normal; 2], false);
            if !c.indices.is_empty() {
                // Sampled candidates: the nearest candidate sample's kind.
                let (mut best, mut bi) = (f64::INFINITY, 0usize);
                for &i in &c.indices {
                    let d = (s.points()[i as usize] - cl.point).norm_squared();
                    if d < best {
                        best = d;
                        bi = i as usize;
                    }
                }
                if s.kinds()[bi] != SampleKind::Face {
                    let cn = s.cone_normals(bi);
                    if cn.len() >= 2 {
                        // The two normals farthest apart bound the cone.
                        let (mut lo, mut hi) = (cn[0], cn[1]);
                        let mut dmin = f64::INFINITY;
                        for a in cn {
                            for b in cn {
                                let d = a.dot(b);
                                if d < dmin {
                                    dmin = d;
                                    lo = *a;
                                    hi = *b;
                                }
                            }
                        }
                        cone = [lo, hi];
                        is_cone = true;
                    }
                }
            }
            self.hypos.push(Hypo {
                point: cl.point,
                normal: cl.normal,
                cone,
                is_cone,
            });
        }
    }

    /// The log-likelihood ratio of a track at `p` for twist `tw`: its
    /// predictive density of `c_n` (see the module docs), mixed with weight
    /// [`TrackerOptions::outlier`] with a null density, against that null.
    /// The null is uniform over the normal velocities the point could show
    /// at this step: `|u|` (its speed) for a cone, `g R` for a face (the
    /// spread of `c_n` over a face of the link's size), at least two noise
    /// standard deviations. A piece whose `c_n` stays within the noise
    /// whatever the motion (a face the link never moves along its normal)
    /// then scores about zero: it is no evidence.
    fn llr(
        &self,
        tr: &Track,
        p: &Vector3<f64>,
        tw: &Twist,
        sigma: f64,
        slide: f64,
        dt: f64,
    ) -> f64 {
        let r = self.localizer.surface().radius();
        let u = tw.point_velocity(p);
        let (ln_model, rho) = if tr.is_cone {
            let (a, b) = (tr.cone[0].dot(&u), tr.cone[1].dot(&u));
            let (lo, hi) = (a.min(b), a.max(b));
            let mid = 0.5 * (lo + hi);
            let lm = if hi - lo < 1e-3 * sigma {
                ln_normal(mid, sigma)
            } else {
                let p0 = normal_cdf(hi / sigma) - normal_cdf(lo / sigma);
                (p0.max(1e-300) / (hi - lo)).ln()
            };
            (lm, u.norm().max(2.0 * sigma))
        } else {
            let y = tr.normal.dot(&u);
            let g = tr.normal.cross(&tw.angular).norm();
            // The track's own predicted spread, at least the slide.
            let pv = (tr.var + 2.0 * dt * tr.cov_pv + dt * dt * tr.var_v).max(slide * slide);
            let lm = ln_normal(y, (sigma * sigma + g * g * pv).sqrt());
            (lm, (g * r).max(2.0 * sigma))
        };
        let eps = self.options.outlier;
        let ln_null = -(2.0 * rho).ln();
        // ln((1 - eps) L + eps L_null) - ln L_null
        let a = (1.0 - eps).ln() + ln_model;
        let b = eps.ln() + ln_null;
        let m = a.max(b);
        m + ((a - m).exp() + (b - m).exp()).ln() - ln_null
    }

    /// The variance (m^2) of a hypothesis' position: on a face, the zero
    /// of `c_n` is where `c_n` crosses its noise, `sigma / g` from it (`g =
    /// |n x w|`, the rate of `c_n` along the face), at most the link's size;
    /// on an edge the zero sits on the edge, known to the noise of the
    /// motion over the link, `R sigma / v_max`.
    ///
    /// `sigma` here is the noise the data show (the RMS of the best face
    /// hypothesis' `c_n` in excess of its prediction's), at least
    /// [`TrackerOptions::noise_floor`], not the conservative model that
    /// weighs hypotheses against each other: the position follows the
    /// measured scatter, so noisy data give a filtered zero set, and exact
    /// data with a zero floor the exact one. The floor keeps a track from
    /// following the zero set where it runs off while the link barely
    /// turns: a soft contact's compression rate, or an encoder's
    /// quantization, over a small `g` moves it by centimetres.
    fn meas_var(&self, h: &Hypo, tw: &Twist, r: f64) -> f64 {
        let vmax = self.speed(tw).max(1e-300);
        let sigma = self
            .resid
            .sqrt()
            .max(self.options.noise_floor)
            .max(1e-12 * vmax);
        let sd = if h.is_cone {
            r * sigma / vmax
        } else {
            let g = h.normal.cross(&tw.angular).norm();
            (sigma / g.max(1e-300)).min(r)
        };
        (sd * sd).max(1e-18)
    }

    /// Eq. 9's log-probability for a point born at `p` with cone `cone`.
    fn eq9(&self, p: &Vector3<f64>, cone: &[Vector3<f64>; 2]) -> f64 {
        let Some(b) = self.before else {
            return 0.0;
        };
        let vb = self.speed(&b);
        let margin = self.localizer.approach_threshold(&b);
        let u = b.point_velocity(p);
        let y = cone[0].dot(&u).max(cone[1].dot(&u));
        // The approach must clear the margin: within a quarter of it (plus
        // the noise floor) the test is soft, beyond it sharp. The noise of
        // `c_n` in contact (compression, slip) does not apply to the free
        // motion before the impact.
        let pr = normal_cdf((y - margin) / (0.25 * margin + self.options.noise_floor));
        // Among the points that pass, the one struck is likelier the faster
        // it approached: surface points sweep into a still obstacle at a
        // rate proportional to their normal speed, so the prior odds of
        // being hit first go as `c_n(t0-)` (relative to the largest point
        // speed, at least the margin).
        let flux = (y.max(margin).max(1e-300) / vb.max(1e-300)).min(1.0);
        (EQ9_FLOOR + (1.0 - EQ9_FLOOR) * pr).ln() + flux.ln()
    }

    /// One step of the hypotheses: predict, score, associate, give birth.
    fn update(&mut self, t: f64, tw: &Twist, dt: f64) {
        let at_impact = t - self.impact_time <= self.settle();
        let vmax = self.speed(tw);
        self.max_speed = self.max_speed.max(vmax);
        for tr in &mut self.tracks {
            tr.seen = false;
        }
        // A slow step is still scored: its noise floor makes every
        // hypothesis about as likely, so it weighs by what it can tell. Only
        // a motion that does not localize at all is skipped.
        if self.candidates.status != MotionStatus::Ok {
            return;
        }
        self.gather();
        let s = self.localizer.surface();
        let r = s.radius().max(1e-9);
        let w = tw.angular.norm();
        let sigma = self.sigma(vmax);
        // How far a contact may slide over the surface in a step, and the
        // zero set's position noise.
        let slide = 0.5 * vmax * dt;
        let pos_noise = (sigma / w.max(vmax / r)).min(r);
        let gate = self
            .options
            .max_jump
            .unwrap_or(2.0 * vmax * dt + 3.0 * pos_noise);
        // The fastest a contact migrates over the link: sliding at the
        // link's largest point speed plus rolling over an obstacle of up to
        // ten link radii.
        let vcap = vmax + w * 10.0 * r;
        // How fast that rate may change: the link's point speed over the
        // settling time.
        let acc = vcap / self.settle().max(dt);
        // Score every track at its predicted place, once the impact has
        // settled: while the contact compresses, `c_n` at the contact is
        // the compression rate, not zero, and its zero set sweeps over the
        // face; the hypotheses alive at the end of the impact window start
        // level but for eq. 9.
        let mut used = [false; 256];
        // Each hypothesis' position variance, once per step (the gates
        // below read it for every track).
        let mut mvar = [0.0f64; 256];
        for (j, h) in self.hypos.iter().enumerate().take(256) {
            mvar[j] = self.meas_var(h, tw, r);
        }
        for i in 0..if at_impact { 0 } else { self.tracks.len() } {
            let tr = self.tracks[i];
            let pred = tr.point + tr.velocity * dt;
            let l = self.llr(&tr, &pred, tw, sigma, slide, dt);
            self.tracks[i].score += l;
        }
        // The data's noise: the best face hypothesis' `c_n` where it was
        // predicted (its residual, if it is the contact).
        if !at_impact {
            if let Some(b) = self
                .tracks
                .iter()
                .filter(|t| !t.is_cone)
                .max_by(|a, b| a.total().total_cmp(&b.total()))
            {
                // Its innovation has the variance of `c_n`'s noise plus that
                // of the prediction, `g^2 var`: only the excess is noise.
                let pred = b.point + b.velocity * dt;
                let y = b.normal.dot(&tw.point_velocity(&pred));
                let g = b.normal.cross(&tw.angular).norm();
                let pv = b.var + 2.0 * dt * b.cov_pv + dt * dt * b.var_v;
                let a = (dt / NOISE_WINDOW).min(1.0);
                self.resid += a * ((y * y - g * g * pv).max(0.0) - self.resid);
            }
        }
        // Associate: each track takes the nearest free hypothesis within the
        // gate, best tracks first.
        let mut order: [usize; MAX_TRACKS] = std::array::from_fn(|i| i);
        let nt = self.tracks.len();
        order[..nt].sort_by(|&a, &b| self.tracks[b].total().total_cmp(&self.tracks[a].total()));
        for &i in &order[..nt] {
            let tr = self.tracks[i];
            let pred = tr.point + tr.velocity * dt;
            // An unmatched track coasts at its last rate; where it may be
            // grows with the time unseen.
            // Only a hypothesis on the same piece of surface continues a
            // track (the same normal, or an edge with the same cone): a face
            // track passing near an edge does not become the edge; the
            // contact moving onto the edge hands its odds over instead
            // (below).
            // The gate is the larger of the physical one and three standard
            // deviations of the innovation (the track's predicted spread
            // and the hypothesis' own): a track that coasted through steps
            // that told little (the link barely turning) is uncertain, and
            // finds its contact again on its piece where the physical gate
            // alone would leave it stranded.
            let phys = gate + 0.5 * vmax * tr.unseen;
            let pv = tr.var + 2.0 * dt * tr.cov_pv + dt * dt * tr.var_v;
            let mut best = (f64::INFINITY, usize::MAX);
            for (j, h) in self.hypos.iter().enumerate().take(256) {
                if used[j] {
                    continue;
                }
                let d2 = (h.point - pred).norm_squared();
                if d2 >= best.0 * best.0 {
                    continue;
                }
                let same = h.is_cone == tr.is_cone && h.normal_key().dot(&tr.normal_key()) > 0.98;
                let g2 = (phys * phys).max(9.0 * (pv + mvar[j]));
                if same && d2 <= g2 {
                    best = (d2.sqrt(), j);
                }
            }
            predict(&mut self.tracks[i], dt, acc);
            if best.1 != usize::MAX {
                used[best.1] = true;
                let h = self.hypos[best.1];
                let mv = self.meas_var(&h, tw, r);
                let t = &mut self.tracks[i];
                absorb(t, &h, pred, mv, vcap);
            } else {
                self.tracks[i].unseen += dt;
            }
        }
        // A track still unmatched takes a free hypothesis on the same piece
        // of surface (the same normal or cone) within the distance a point
        // of the link can travel at its largest speed over the time the track
        // has been unseen, and at least over the lead time: the zero set of
        // a face jumps with the noise when the link slows down, and the
        // contact stays on its face. A hypothesis on another face is never
        // such a continuation (the mirror of a contact across a thin link
        // is as near as the noise, and eq. 9 tells them apart).
        let lead = self.lead();
        for &i in &order[..nt] {
            if self.tracks[i].seen {
                continue;
            }
            let tr = self.tracks[i];
            let reach = gate + vmax * tr.unseen.max(lead);
            let mut best = (reach, usize::MAX);
            for (j, h) in self.hypos.iter().enumerate().take(256) {
                let same = h.is_cone == tr.is_cone && h.normal_key().dot(&tr.normal_key()) > 0.98;
                let d = (h.point - tr.point).norm();
                if !used[j] && same && d <= best.0 {
                    best = (d, j);
                }
            }
            if best.1 != usize::MAX {
                used[best.1] = true;
                let h = self.hypos[best.1];
                let mv = self.meas_var(&h, tw, r);
                let t = &mut self.tracks[i];
                t.velocity = Vector3::zeros();
                let at = t.point;
                absorb(t, &h, at, mv, vcap);
            }
        }
        // A track that has just lost its support hands its odds, halved, to
        // the supported tracks next to it (the contact slid off the end of
        // a face onto its edge, which was a weak hypothesis of its own until
        // then). "Next to": as far as a point of the link travels at its
        // largest speed over the lead time.
        // (How far its point travels, not the gate: the gate grows with
        // the zero set's noise, which near rest spans the whole link.)
        let reach = vmax * (2.0 * dt + lead);
        for i in 0..nt {
            let lost = self.tracks[i];
            if lost.seen || lost.unseen > dt * 1.5 {
                continue;
            }
            for j in 0..nt {
                let t = &mut self.tracks[j];
                if t.seen && (t.point - lost.point).norm() <= reach {
                    let want = lost.total() - std::f64::consts::LN_2;
                    if t.total() < want {
                        t.score = want - t.eq9;
                    }
                }
            }
        }
        // Eq. 9 holds for the material point struck at impact, which is
        // where the contact is while the impact settles (the zero set only
        // reaches it once the contact has stopped compressing): within the
        // impact window each track born there is tested where it is now,
        // and the result is kept once the window has passed.
        if at_impact {
            for i in 0..self.tracks.len() {
                let tr = self.tracks[i];
                if tr.at_impact {
                    self.tracks[i].eq9 = self.eq9(&tr.point, &tr.cone);
                }
            }
        }
        // Births. An edge starts below a face by its prior share.
        let edge_prior = (self.options.edge_radius.max(1e-300) / r).min(1.0).ln();
        let best_total = self
            .tracks
            .iter()
            .map(|t| t.total())
            .fold(f64::NEG_INFINITY, f64::max);
        for j in 0..self.hypos.len().min(256) {
            if used[j] || self.tracks.len() >= MAX_TRACKS {
                continue;
            }
            let h = self.hypos[j];
            let born_at_impact = at_impact || self.tracks.is_empty();
            let eq9 = if born_at_impact {
                self.eq9(&h.point, &h.cone)
            } else {
                0.0
            };
            // A hypothesis born next to a track that lost its support this
            // step continues that track (the contact slid off a face onto
            // its edge): it inherits the track's odds, halved. "Next to" is
            // as far as a point of the link travels at its largest speed
            // over the lead time. One born anywhere else is a new contact,
            // which the prior puts `switch_penalty` below the best.
            let reach = gate + vmax * self.lead();
            let heir = self
                .tracks
                .iter()
                .filter(|t| !t.seen && (t.point - h.point).norm() <= reach)
                .map(|t| t.total())
                .fold(f64::NEG_INFINITY, f64::max);
            // The prior odds against a new contact grow with its distance
            // from the best hypothesis, in units of that reach: within one
            // sustained contact the contact point does not leap across the
            // link.
            let far = self
                .tracks
                .iter()
                .filter(|t| t.total() >= best_total - 1e-9)
                .map(|t| (t.point - h.point).norm())
                .fold(f64::INFINITY, f64::min);
            let far = if far.is_finite() {
                far / reach.max(1e-12)
            } else {
                0.0
            };
            let fresh = best_total - self.options.switch_penalty * (1.0 + far);
            let score = if born_at_impact || !best_total.is_finite() {
                0.0
            } else if heir.is_finite() {
                heir.max(fresh) - std::f64::consts::LN_2
            } else {
                fresh
            } + if h.is_cone { edge_prior } else { 0.0 };
            self.tracks.push(Track {
                point: h.point,
                normal: h.normal,
                cone: h.cone,
                is_cone: h.is_cone,
                velocity: Vector3::zeros(),
                score,
                at_impact: born_at_impact,
                eq9,
                seen: true,
                unseen: 0.0,
                var: self.meas_var(&h, tw, r),
                cov_pv: 0.0,
                var_v: vmax * vmax,
            });
        }
        // Merge tracks that met (keep the more probable; their odds add),
        // and drop the hopeless ones.
        let merge = (0.5 * gate).max(1e-6);
        let mut i = 0;
        while i < self.tracks.len() {
            let mut j = i + 1;
            while j < self.tracks.len() {
                let (a, b) = (&self.tracks[i], &self.tracks[j]);
                if (a.point - b.point).norm() <= merge
                    && a.is_cone == b.is_cone
                    && a.normal_key().dot(&b.normal_key()) > 0.98
                {
                    let (a, b) = (self.tracks[i].total(), self.tracks[j].total());
                    let m = a.max(b);
                    let sum = m + ((a - m).exp() + (b - m).exp()).ln();
                    let keep = if a >= b { i } else { j };
                    let mut t = self.tracks[keep];
                    t.score = sum - t.eq9;
                    self.tracks[i] = t;
                    self.tracks.swap_remove(j);
                } else {
                    j += 1;
                }
            }
            i += 1;
        }
        let best = self
            .tracks
            .iter()
            .map(|t| t.total())
            .fold(f64::NEG_INFINITY, f64::max);
        self.tracks.retain(|t| t.total() >= best - PRUNE);
        // Re-anchor the scores so they stay small over long contacts.
        if best.is_finite() {
            for t in &mut self.tracks {
                t.score -= best;
            }
        }
    }

    /// The step's outcome from the hypotheses.
    fn emit(&mut self, tw: &Twist) -> TrackStep {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_cdf_matches_known_values() {
        for (x, want) in [
            (0.0, 0.5),
            (1.0, 0.841_344_746_068_542_9),
            (-1.96, 0.024_997_895_148_220_43),
            (3.0, 0.998_650_101_968_369_9),
        ] {
            assert!((normal_cdf(x) - want).abs() < 2e-7, "{x}");
        }
    }
}
