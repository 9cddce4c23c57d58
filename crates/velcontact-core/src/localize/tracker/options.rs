//! The tracker's options and what it reports per step.

use nalgebra::Vector3;

use crate::{Error, Result};

/// Options of a [`ContactTracker`](super::ContactTracker).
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
