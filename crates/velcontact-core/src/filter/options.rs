//! The filter's options ([`FilterOptions`], [`MotionModel`]) and their
//! validation.

use crate::{Error, Result};

/// How the contact may move between steps.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MotionModel {
    /// The contact is fixed in the world (eq. 13): a Gaussian step of
    /// `motion_std`.
    Stationary,
    /// The contact is fixed on the link and moves with it in the world (a
    /// link corner or edge dragged over a stationary surface): particles
    /// are carried by the link's motion, then take a Gaussian step of
    /// `moving_std`. A rolling contact fits neither this nor
    /// [`MotionModel::Stationary`]: it is still at each instant but moves
    /// over both surfaces; both models follow it within about the
    /// measurement noise at walking speeds (the test
    /// `a_rolling_ball_is_tracked_within_the_measurement_noise_at_low_speed`),
    /// and lag it when it rolls fast.
    Moving,
    /// Both: each particle carries a hypothesis and switches it with
    /// probability `switch_prob` per step.
    Mixture {
        /// Probability per step of switching hypothesis.
        switch_prob: f64,
    },
}

/// Options of a [`ParticleFilter`](super::ParticleFilter).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FilterOptions {
    /// Number of particles.
    pub num_particles: usize,
    /// Standard deviation of the stationary motion step (m), eq. 13.
    pub motion_std: f64,
    /// Standard deviation of the measurement (m), eq. 14.
    pub measurement_std: f64,
    /// Motion model.
    pub motion_model: MotionModel,
    /// Step standard deviation of the moving hypothesis (m); default 3x
    /// `motion_std`.
    pub moving_std: Option<f64>,
    /// Seed of every random draw.
    pub seed: u64,
    /// Resample when the effective sample size falls below this fraction of
    /// the particle count.
    pub resample_threshold: f64,
    /// Converged when the largest standard deviation of the particle cloud
    /// is below this (m); default `measurement_std`.
    pub converge_std: Option<f64>,
    /// Recovery from a wrong start (augmented MCL, Thrun et al.,
    /// *Probabilistic Robotics*, Table 8.3): short- and long-term averages of
    /// the measurement likelihood, `w_fast` and `w_slow`, are kept with these
    /// rates per step, and when `w_fast < w_slow` a fraction
    /// `1 - w_fast / w_slow` of the particles is drawn afresh from the
    /// current candidate set (the averages start from the first
    /// measurement after a reset). And when no particle at all is within the
    /// gate (4 `measurement_std`) of the candidates for three steps in a
    /// row, the filter starts again on the last set. This is what lets it
    /// recover when it was started on candidate sets still carrying the
    /// motion from before the impact. `alpha_fast = 0` turns both off.
    /// Defaults 0.001 and 0.1, as in ROS's `amcl`.
    pub alpha_slow: f64,
    /// See [`FilterOptions::alpha_slow`].
    pub alpha_fast: f64,
}

impl Default for FilterOptions {
    fn default() -> Self {
        Self {
            num_particles: 2000,
            motion_std: 5e-4,
            measurement_std: 2e-3,
            motion_model: MotionModel::Stationary,
            moving_std: None,
            seed: 0,
            resample_threshold: 0.5,
            converge_std: None,
            alpha_slow: 0.001,
            alpha_fast: 0.1,
        }
    }
}

impl FilterOptions {
    /// Checks every option's domain, naming the first one outside it.
    pub(crate) fn validate(&self) -> Result<()> {
        let bad = |what: &str, expected: &str, got: f64| Err(Error::invalid(what, expected, got));
        if self.num_particles == 0 {
            return Err(Error::invalid(
                "num_particles",
                format!("1 to {}", crate::limits::MAX_PARTICLES),
                self.num_particles,
            ));
        }
        crate::limits::check(
            crate::limits::particles(&format!("num_particles {}", self.num_particles)),
            self.num_particles as f64,
        )?;
        let lengths = [
            ("motion_std", Some(self.motion_std)),
            ("measurement_std", Some(self.measurement_std)),
            ("moving_std", self.moving_std),
        ];
        for (what, v) in lengths {
            if let Some(v) = v.filter(|v| !(*v > 0.0 && v.is_finite())) {
                return bad(what, "a positive length in m", v);
            }
        }
        for (what, a) in [
            ("alpha_slow", self.alpha_slow),
            ("alpha_fast", self.alpha_fast),
        ] {
            if !(0.0..=1.0).contains(&a) {
                return bad(what, "a rate in [0, 1]", a);
            }
        }
        if !(0.0..=1.0).contains(&self.resample_threshold) {
            return bad(
                "resample_threshold",
                "a fraction in [0, 1]",
                self.resample_threshold,
            );
        }
        if let MotionModel::Mixture { switch_prob } = self.motion_model {
            if !(0.0..=1.0).contains(&switch_prob) {
                return bad("switch_prob", "a probability", switch_prob);
            }
        }
        Ok(())
    }
}
