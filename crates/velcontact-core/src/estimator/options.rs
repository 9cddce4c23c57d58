//! The estimator's options: how contact is detected, which evidence
//! isolates and localizes it, and the noise each piece of evidence assumes.
//! Every threshold is in a physical unit (s, m, m/s, N m) or a fraction of
//! one, so none depends on the step rate or the sample spacing.

use crate::{Error, Result};

/// How [`ContactEstimator`](super::ContactEstimator) decides that the robot
/// is in contact.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Detection {
    /// Chosen at the first step from what it carries, as the command
    /// chooses from what a log holds: [`Detection::Flags`] when it has
    /// contact flags, else [`Detection::Effort`] when it has torques (fixed
    /// base), else an error naming [`Detection::Always`] (which reports a
    /// contact at every step, so it is never chosen silently). Reset
    /// chooses again.
    #[default]
    Auto,
    /// The contact flags of [`StepInput::in_contact`](super::StepInput)
    /// (required at every step).
    Flags,
    /// The momentum observer on the measured motor torques: contact while
    /// some joint's external torque estimate leaves its calibrated band.
    /// Needs a fixed base and [`StepInput::tau`](super::StepInput).
    Effort,
    /// Always in contact (a probe held against the world).
    Always,
}

impl Detection {
    /// The name the CLI and the Python bindings use.
    pub fn name(self) -> &'static str {
        match self {
            Detection::Auto => "auto",
            Detection::Flags => "flags",
            Detection::Effort => "effort",
            Detection::Always => "always",
        }
    }

    /// Parses `auto`, `flags`, `effort` or `always`.
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "auto" => Ok(Detection::Auto),
            "flags" => Ok(Detection::Flags),
            "effort" => Ok(Detection::Effort),
            "always" => Ok(Detection::Always),
            _ => Err(Error::invalid(
                "detect",
                "one of auto, flags, effort, always",
                s,
            )),
        }
    }
}

/// Which evidence enters the hypotheses' weights. Each can be turned off;
/// the torque terms need [`StepInput::tau`](super::StepInput) and a fixed
/// base, and are skipped (not an error) at steps without torques.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Evidence {
    /// The velocity constraint (eq. 8): a contact point has `c_n = 0`, and
    /// was approaching at the impact (eq. 9).
    pub velocity: bool,
    /// Torque consistency: `tau_ext = J_c^T f` at the point, with `f` in
    /// the friction cone about the inward normal, over the joints between
    /// the link and the root.
    pub torque: bool,
    /// The residual's support: the joints beyond the link (not between it
    /// and the root) read zero external torque.
    pub support: bool,
}

impl Default for Evidence {
    fn default() -> Self {
        Self {
            velocity: true,
            torque: true,
            support: true,
        }
    }
}

/// Options of a [`ContactEstimator`](super::ContactEstimator).
#[derive(Clone, Debug, PartialEq)]
pub struct EstimatorOptions {
    /// How contact is detected. Default [`Detection::Auto`]: flags when the
    /// steps carry them, else the efforts.
    pub detect: Detection,
    /// Which evidence is used. Default: all.
    pub evidence: Evidence,
    /// Friction coefficient of the cone the contact force lies in. Default
    /// 0.5.
    pub friction: f64,
    /// Gain `K` (1/s) of the momentum observer: its estimate follows the
    /// external torque with time constant `1/K`. Default 100 (10 ms).
    pub observer_gain: f64,
    /// Length (s) of the contact-free stretch at the start of the log over
    /// which the observer's noise is calibrated, per joint; it starts once
    /// the observer has settled, five time constants after the first
    /// torque (50 ms at the default gain). Default 0.2.
    pub calibration_time: f64,
    /// Effort detection: contact when some joint's estimate leaves its
    /// calibrated mean by this many standard deviations. Default 6.
    pub threshold_sigma: f64,
    /// Effort detection thresholds (N m, one per joint) instead of the
    /// calibrated ones. Default `None`.
    pub effort_thresholds: Option<Vec<f64>>,
    /// A floor (N m) on every joint's threshold and torque noise, so an
    /// observer that reads exact zeros (simulation) still has a band.
    /// Default 0.05.
    pub torque_floor: f64,
    /// How far ahead of the joint states (s) the efforts may be sampled,
    /// beyond the skew the detector fits (one step either way, and a
    /// fitted delay): after a torque change the detection band widens by
    /// the error that change makes in the observer over this time,
    /// decaying with the observer. It covers a change the log shows as it
    /// happens; efforts that lag the states show the motion's change
    /// before the torque's, which no band drawn from the torque covers (the
    /// benchmark's 3 ms delay still reads each jump of a servo's torque as
    /// a contact of about 20 ms). Default 0.
    pub torque_delay: f64,
    /// How the efforts are timed against the joint states, when known:
    /// `1` measured at their sample (a torque sensor's reading, applied
    /// over the step before it), `-1` commanded from it (applied over the
    /// step after, as a simulator logs), `s` beyond one a lag of `(|s| -
    /// 1) dt / 2` more. `None` fits it in contact-free motion
    /// ([`ContactEstimator::effort_timing`](super::ContactEstimator::effort_timing)),
    /// which leaves the observer half a step's torque change uncertain
    /// until the motion has shown it. Default `None`.
    pub effort_timing: Option<f64>,
    /// Hysteresis: contact ends when every joint's external torque (the
    /// observer's estimate, or that estimate undone of its lag over one
    /// time constant) is back within this fraction of its threshold for
    /// [`EstimatorOptions::release_time`]. Default 0.5.
    pub release_fraction: f64,
    /// How long (s) the estimate must stay inside the release band before
    /// the contact ends. Default 0.02.
    pub release_time: f64,
    /// The torque model's error as a fraction of the external torque's
    /// size (model inertias, friction, the observer's lag). Default 0.05.
    pub torque_relative: f64,
    /// The standard deviation of `c_n` as a fraction of the link's largest
    /// point speed. Default 0.03.
    pub velocity_noise: f64,
    /// A floor (m/s) on that standard deviation. Default 1e-4.
    pub velocity_floor: f64,
    /// How long (s) before detection the impact may have happened: the
    /// twist that far back is the approach tested by eq. 9. Default 0.03.
    pub lookback: f64,
    /// How long (s) after detection the contact is settling: the velocity
    /// constraint is not scored yet (`c_n` at the contact is the
    /// compression rate, which in a soft contact lasts several of its time
    /// constants). Default 0.1.
    pub settle_time: f64,
    /// Correlation time (s) of the evidence: steps closer than this are
    /// one observation, so the posterior does not depend on the step rate.
    /// Model error is not white: at 0.01 s the Panda in MuJoCo read a 200
    /// mm wrong point as certain from torques alone, at 0.05 s as
    /// ambiguous. Default 0.05.
    pub correlation_time: f64,
    /// Memory (s): older evidence fades with this time constant, so a
    /// contact that slides away is followed. Default 0.5.
    pub memory: f64,
    /// The fastest a contact slides over the link (m/s). Default 0.5.
    pub max_slide_speed: f64,
    /// Weight of the outlier density in each step's likelihood, so one bad
    /// step costs a bounded amount. Default 0.05.
    pub outlier: f64,
    /// A runner-up whose posterior is at least the best's divided by this
    /// makes the estimate ambiguous, and it stays so for
    /// `correlation_time` after the last such step (one observation's
    /// worth of evidence resolves it, not one step's). Default 20.
    pub ambiguity_ratio: f64,
    /// Hypotheses closer than this (m) on one link are the same contact.
    /// Default 0.03.
    pub ambiguity_distance: f64,
    /// An estimate whose posterior standard deviation (m, over its link)
    /// exceeds this is ambiguous even without a rival mode: a ridge of
    /// equally likely hypotheses, as on a link whose motion in contact is
    /// a rotation about one axis. On the Panda in MuJoCo well-localized
    /// contacts read 12-17 mm (the evidence is tempered) and ridges 17-28
    /// mm; the default errs on the side of "ambiguous". Default 0.016.
    pub ambiguity_std: f64,
    /// The largest share of the external torque (of its norm, averaged
    /// over [`EstimatorOptions::memory`]) a contact may leave unexplained
    /// and still be sure: more means another contact, or a model the
    /// torques do not fit. On the Panda in MuJoCo one contact leaves 2-5%
    /// (90th percentile 4-10%), two contacts read as one leave 27% (75%).
    /// Default 0.15.
    pub max_unexplained: f64,
    /// How many contacts robot-level detection (a single flag, effort, or
    /// always) may report at once. A further contact opens when those
    /// tracked leave more than [`EstimatorOptions::max_unexplained`] of the
    /// external torque unexplained, averaged over the memory, and what
    /// they leave exceeds a joint's detection threshold; it closes when
    /// its own share of the torque stays within the release band for
    /// [`EstimatorOptions::release_time`]. Needs torques. Per-link flags
    /// give one contact per flagged link instead. Default 2.
    pub max_contacts: usize,
}

impl Default for EstimatorOptions {
    fn default() -> Self {
        Self {
            detect: Detection::Auto,
            evidence: Evidence::default(),
            friction: 0.5,
            observer_gain: 100.0,
            calibration_time: 0.2,
            threshold_sigma: 6.0,
            effort_thresholds: None,
            torque_floor: 0.05,
            torque_delay: 0.0,
            effort_timing: None,
            release_fraction: 0.5,
            release_time: 0.02,
            torque_relative: 0.05,
            velocity_noise: 0.03,
            velocity_floor: 1e-4,
            lookback: 0.03,
            settle_time: 0.1,
            correlation_time: 0.05,
            memory: 0.5,
            max_slide_speed: 0.5,
            outlier: 0.05,
            ambiguity_ratio: 20.0,
            ambiguity_distance: 0.03,
            ambiguity_std: 0.016,
            max_unexplained: 0.15,
            max_contacts: 2,
        }
    }
}

impl EstimatorOptions {
    /// Checks every option, naming the first bad one.
    pub fn validate(&self) -> Result<()> {
        let pos = |what: &str, x: f64| {
            if x > 0.0 && x.is_finite() {
                Ok(())
            } else {
                Err(Error::invalid(what, "a positive finite number", x))
            }
        };
        let nonneg = |what: &str, x: f64| {
            if x >= 0.0 && x.is_finite() {
                Ok(())
            } else {
                Err(Error::invalid(what, "a non-negative finite number", x))
            }
        };
        pos("friction", self.friction)?;
        pos("observer_gain", self.observer_gain)?;
        nonneg("calibration_time", self.calibration_time)?;
        pos("threshold_sigma", self.threshold_sigma)?;
        pos("torque_floor", self.torque_floor)?;
        nonneg("torque_delay", self.torque_delay)?;
        if let Some(s) = self.effort_timing {
            if !s.is_finite() {
                return Err(Error::invalid(
                    "effort_timing",
                    "a finite share (1 measured, -1 commanded)",
                    s,
                ));
            }
        }
        nonneg("release_time", self.release_time)?;
        nonneg("torque_relative", self.torque_relative)?;
        nonneg("velocity_noise", self.velocity_noise)?;
        nonneg("velocity_floor", self.velocity_floor)?;
        nonneg("lookback", self.lookback)?;
        nonneg("settle_time", self.settle_time)?;
        pos("correlation_time", self.correlation_time)?;
        pos("memory", self.memory)?;
        pos("max_slide_speed", self.max_slide_speed)?;
        pos("ambiguity_distance", self.ambiguity_distance)?;
        pos("ambiguity_std", self.ambiguity_std)?;
        pos("max_unexplained", self.max_unexplained)?;
        if self.max_contacts == 0 {
            return Err(Error::invalid(
                "max_contacts",
                "at least 1 contact",
                self.max_contacts,
            ));
        }
        if !(self.velocity_noise > 0.0 || self.velocity_floor > 0.0) {
            return Err(Error::invalid(
                "velocity_noise",
                "velocity_noise or velocity_floor above zero",
                self.velocity_noise,
            ));
        }
        if !(self.release_fraction > 0.0 && self.release_fraction <= 1.0) {
            return Err(Error::invalid(
                "release_fraction",
                "a fraction in (0, 1]",
                self.release_fraction,
            ));
        }
        if !(self.outlier > 0.0 && self.outlier < 1.0) {
            return Err(Error::invalid(
                "outlier",
                "a probability in (0, 1)",
                self.outlier,
            ));
        }
        if !(self.ambiguity_ratio >= 1.0 && self.ambiguity_ratio.is_finite()) {
            return Err(Error::invalid(
                "ambiguity_ratio",
                "a finite ratio >= 1",
                self.ambiguity_ratio,
            ));
        }
        if let Some(th) = &self.effort_thresholds {
            if let Some(x) = th.iter().find(|x| !(**x > 0.0 && x.is_finite())) {
                return Err(Error::invalid(
                    "effort_thresholds",
                    "positive thresholds in N m",
                    x,
                ));
            }
        }
        if !self.evidence.velocity && !self.evidence.torque && !self.evidence.support {
            return Err(Error::invalid(
                "evidence",
                "at least one of velocity, torque, support",
                "none",
            ));
        }
        Ok(())
    }
}
