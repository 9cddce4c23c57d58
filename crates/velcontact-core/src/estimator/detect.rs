//! Contact detection: the given flags, the momentum observer's residual
//! against calibrated per-joint bands with hysteresis, or always.
//!
//! Effort detection's latency: the observer follows a step of external
//! torque `F` as `F (1 - exp(-K t))`, so it crosses a threshold `h < F`
//! after `-ln(1 - h / F) / K`, about `h / (F K)` for a force well above the
//! band: with the default `K = 100 /s` and a contact torque ten times the
//! threshold, 1 ms.

use super::options::{Detection, EstimatorOptions};
use crate::{Error, Result};

/// Per-joint noise of the observer and the detection state.
#[derive(Clone, Debug)]
pub(super) struct Detector {
    mode: Detection,
    /// Welford's running mean and sum of squares over the calibration.
    mean: Vec<f64>,
    m2: Vec<f64>,
    count: usize,
    /// First time a torque was seen; calibration lasts from it.
    t_start: Option<f64>,
    /// Calibrated (or given) thresholds, N m.
    thresholds: Vec<f64>,
    /// Standard deviation of each joint's residual (N m), floored.
    pub(super) sigma: Vec<f64>,
    calibrated: bool,
    on: bool,
    below_since: Option<f64>,
}

impl Detector {
    pub(super) fn new(nv: usize, opts: &EstimatorOptions) -> Result<Self> {
        let mut thresholds = vec![0.0; nv];
        if let Some(th) = &opts.effort_thresholds {
            if th.len() != nv {
                return Err(Error::dim(
                    "effort_thresholds",
                    format!("{nv} thresholds, one per joint"),
                    th.len(),
                ));
            }
            thresholds.copy_from_slice(th);
        }
        Ok(Self {
            mode: opts.detect,
            mean: vec![0.0; nv],
            m2: vec![0.0; nv],
            count: 0,
            t_start: None,
            thresholds,
            sigma: vec![opts.torque_floor; nv],
            calibrated: false,
            on: false,
            below_since: None,
        })
    }

    pub(super) fn reset(&mut self) {
        self.mean.fill(0.0);
        self.m2.fill(0.0);
        self.count = 0;
        self.t_start = None;
        self.calibrated = false;
        self.on = false;
        self.below_since = None;
    }

    /// The residual's calibrated offset (model error at rest), N m.
    pub(super) fn offset(&self) -> &[f64] {
        &self.mean
    }

    /// Each joint's detection threshold (N m): calibrated or given, and
    /// before the calibration ends the given ones or zero.
    pub(super) fn thresholds(&self) -> &[f64] {
        &self.thresholds
    }

    /// Whether the calibration is over.
    pub(super) fn calibrated(&self) -> bool {
        self.calibrated
    }

    /// Feeds the residual `r` (when torques are given) and decides contact.
    /// `flag` is the step's robot-level flag, if any.
    pub(super) fn update(
        &mut self,
        opts: &EstimatorOptions,
        t: f64,
        r: Option<&[f64]>,
        flag: Option<bool>,
    ) -> Result<bool> {
        if let Some(r) = r {
            let t0 = *self.t_start.get_or_insert(t);
            let quiet = match self.mode {
                Detection::Flags => flag == Some(false),
                Detection::Effort => true,
                Detection::Always => false,
            };
            if !self.calibrated && t - t0 <= opts.calibration_time && quiet {
                self.count += 1;
                let k = self.count as f64;
                for (j, &x) in r.iter().enumerate() {
                    let d = x - self.mean[j];
                    self.mean[j] += d / k;
                    self.m2[j] += d * (x - self.mean[j]);
                }
            } else if !self.calibrated && (t - t0 > opts.calibration_time || !quiet) {
                self.finish_calibration(opts);
            }
        }
        match self.mode {
            Detection::Always => Ok(true),
            Detection::Flags => flag.ok_or_else(|| {
                Error::invalid(
                    "in_contact",
                    "contact flags at every step (detect=flags)",
                    "none",
                )
            }),
            Detection::Effort => {
                let Some(r) = r else {
                    return Err(Error::invalid(
                        "tau",
                        "measured motor torques at every step (detect=effort)",
                        "none",
                    ));
                };
                if !self.calibrated {
                    return Ok(false);
                }
                let mut above = false;
                let mut inside = true;
                for (j, &x) in r.iter().enumerate() {
                    let d = (x - self.mean[j]).abs();
                    above |= d > self.thresholds[j];
                    inside &= d < opts.release_fraction * self.thresholds[j];
                }
                if !self.on {
                    self.on = above;
                    self.below_since = None;
                } else if inside {
                    let since = *self.below_since.get_or_insert(t);
                    if t - since >= opts.release_time {
                        self.on = false;
                        self.below_since = None;
                    }
                } else {
                    self.below_since = None;
                }
                Ok(self.on)
            }
        }
    }

    fn finish_calibration(&mut self, opts: &EstimatorOptions) {
        self.calibrated = true;
        let n = self.count.max(1) as f64;
        for j in 0..self.mean.len() {
            let sd = if self.count > 1 {
                (self.m2[j] / (n - 1.0)).sqrt()
            } else {
                0.0
            };
            self.sigma[j] = sd.max(opts.torque_floor);
            if opts.effort_thresholds.is_none() {
                self.thresholds[j] = (opts.threshold_sigma * sd).max(opts.torque_floor);
            }
        }
    }
}
