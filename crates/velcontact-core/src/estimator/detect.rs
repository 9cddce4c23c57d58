//! Contact detection: the given flags, the momentum observer's residual
//! against calibrated per-joint bands with hysteresis, or always.
//!
//! A joint's band is its calibrated threshold plus a timing band. The
//! observer integrates the motor torque over each step as a trapezoid,
//! which is off by half the step's torque change whichever a log holds:
//! the torque measured at the sample (applied over the step before it) or
//! the one commanded from it (applied over the step after). That error
//! enters the observer as `e_k = exp(-K dt) e_{k-1} + K dt/2 (tau_k -
//! tau_{k-1})` (signed, per joint): the residual is `r - e` if the efforts
//! are measured, `r + e` if commanded. Which one a log holds is fitted in
//! contact-free motion after the calibration, by least squares of the
//! residual on `e` (`s`, with its standard error from the fit's scatter,
//! at least the calibrated noise, counted once per observer time
//! constant), and the residual is taken as `r - s (e - e0)`, with `e0` the
//! calibration's mean of `e` (both the fit's `e` and its residual are
//! centered by the calibration's means): a smooth motion's timing error
//! is near constant through the calibration and lands in the offset as
//! `s e0`, and fitted against the uncentered `e` that share pulled `s`
//! toward zero (the benchmark's 3 ms torque delay read 0.6 +- 1.7 where
//! the same steps centered read 5.5). `s` beyond one is a
//! skew of more than a step, `(|s| - 1) dt / 2` s (the benchmark's 3 ms
//! torque delay reads about 5), up to 20 ms. The band keeps what the fit
//! leaves, `2 sd(s)` of `|e|`'s bound (all of it before the fit), plus
//! the fitted skew and [`EstimatorOptions::torque_delay`] of the torque's
//! change, decaying with the observer: `u_k = exp(-K dt) u_{k-1} + K T
//! |tau_k - tau_{k-1}|`. Without the band a controller's torque step of 3 N m read
//! as a contact of 0.33 N m on an exact model (the 0.05 N m floor's band)
//! at the start of every approach.
//!
//! Release tests the external torque itself, not the observer's lagging
//! estimate of it: over the last observer time constant `W = 1/K` a
//! constant `tau_ext = c` takes the estimate from `r(t - W)` to
//! `r(t) = c + (r(t - W) - c) exp(-K W)`, so
//! `c = (r(t) - exp(-K W) r(t - W)) / (1 - exp(-K W))`. A joint is inside
//! the release band when either `r` or `c` is (the estimate alone took
//! 45 ms to decay from 2 N m into the band of an exact model; `c` has 1.7
//! times the estimate's noise, and the estimate keeps noisy efforts inside),
//! and above the detection band when both are: `c` leads `r` while a
//! contact's torque rises, and reads zero while the estimate of a released
//! one decays, which the estimate alone read as a new contact.
//!
//! Effort detection's latency: the observer follows a step of external
//! torque `F` as `F (1 - exp(-K t))`, so it crosses a threshold `h < F`
//! after `-ln(1 - h / F) / K`, about `h / (F K)` for a force well above the
//! band: with the default `K = 100 /s` and a contact torque ten times the
//! threshold, 1 ms.

use std::collections::VecDeque;

use super::TIME_SLACK;
use super::history::History;
use super::options::{Detection, EstimatorOptions};
use crate::{Error, Result};

/// The largest skew (s) between the efforts and the joint states the
/// timing fit may find: a driver's is a few control cycles.
const MAX_SKEW: f64 = 0.02;

/// The share of the contact-free residual's variance the timing fit must
/// explain for a skew beyond a step to be believed. On the benchmark's
/// presses it explains 0.9 of it with exact efforts and 0.8 with a 3 ms
/// torque delay, and 0.001-0.02 with its model error (masses, a payload,
/// friction), where the fit, with the torque's change standing in for
/// the error, read an 18 ms skew.
const MIN_EXPLAINED: f64 = 0.5;

/// How long (s) a contact-free step waits before it enters the timing
/// fit: a contact's torque rises below the detection band for a while
/// (10 ms for a push rising at 200 N/s), and those steps, correlated
/// with the servo's answer to it, read as a 20 ms skew.
const FIT_HORIZON: f64 = 0.1;

/// How fast (s) a lift-off unloads a contact the log began in: its torque
/// falls from the calibrated offset to the model's within this time.
const LIFT_TIME: f64 = 0.05;

/// The timing fit before any data: the given timing, exact, or none.
fn given_timing(opts: &EstimatorOptions) -> (f64, f64) {
    opts.effort_timing
        .map_or((0.0, f64::INFINITY), |s| (s, 0.0))
}

/// Per-joint noise of the observer and the detection state.
#[derive(Clone, Debug)]
pub(super) struct Detector {
    mode: Detection,
    /// Welford's running mean and sum of squares over the calibration.
    mean: Vec<f64>,
    m2: Vec<f64>,
    /// The running mean of the timing error `e` over the calibration: the
    /// offset holds `s` times it, which the correction takes back.
    emean: Vec<f64>,
    count: usize,
    /// First time a torque was seen; calibration starts once the observer
    /// has settled after it.
    t_start: Option<f64>,
    /// Per joint (N m): the trapezoid's signed error `e`, its bound (the
    /// same filter on `|tau_k - tau_{k-1}|`) and the delay's bound.
    skew: Vec<f64>,
    half: Vec<f64>,
    lag: Vec<f64>,
    /// The fit of the residual on `e` over contact-free steps: sums of
    /// `r e`, `e e`, `r r` and the samples, and the fitted `s`, its
    /// standard error.
    fit: [f64; 4],
    /// Contact-free steps not yet in the fit: their sums and time.
    pending: VecDeque<[f64; 5]>,
    timing_fit: (f64, f64),
    /// The last step (s).
    dt: f64,
    tau_prev: Vec<f64>,
    t_prev: Option<f64>,
    /// The residual over the last observer time constant: the release's
    /// deconvolution.
    hist_r: History<f64>,
    /// The deconvolved torque over the last LIFT_TIME.
    hist_c: History<f64>,
    /// The deconvolved external torque (N m, raw, per joint).
    deconv: Vec<f64>,
    /// Each joint's timing band this step (N m), scratch.
    bands: Vec<f64>,
    /// Calibrated (or given) thresholds, N m.
    thresholds: Vec<f64>,
    /// Standard deviation of each joint's residual (N m), floored.
    pub(super) sigma: Vec<f64>,
    calibrated: bool,
    /// Since when the deconvolved torque has been above the detection
    /// band: the contact's estimated onset once it is detected.
    rise_since: Option<f64>,
    /// The offset was dropped as a contact the log began in.
    rebased: bool,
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
            emean: vec![0.0; nv],
            count: 0,
            t_start: None,
            skew: vec![0.0; nv],
            half: vec![0.0; nv],
            lag: vec![0.0; nv],
            fit: [0.0; 4],
            pending: VecDeque::new(),
            timing_fit: given_timing(opts),
            dt: 0.0,
            tau_prev: vec![0.0; nv],
            t_prev: None,
            hist_r: History::default(),
            hist_c: History::default(),
            deconv: vec![0.0; nv],
            bands: vec![0.0; nv],
            thresholds,
            sigma: vec![opts.torque_floor; nv],
            calibrated: false,
            rise_since: None,
            rebased: false,
            on: false,
            below_since: None,
        })
    }

    /// Sets the detection mode (`Auto` resolved at the first step).
    pub(super) fn set_mode(&mut self, mode: Detection) {
        self.mode = mode;
    }

    pub(super) fn reset(&mut self, opts: &EstimatorOptions) {
        self.mean.fill(0.0);
        self.m2.fill(0.0);
        self.emean.fill(0.0);
        self.count = 0;
        self.t_start = None;
        self.skew.fill(0.0);
        self.half.fill(0.0);
        self.lag.fill(0.0);
        self.fit = [0.0; 4];
        self.pending.clear();
        self.timing_fit = given_timing(opts);
        self.t_prev = None;
        self.hist_r.clear();
        self.hist_c.clear();
        self.calibrated = false;
        self.rise_since = None;
        self.rebased = false;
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

    /// When the contact now detected began, as far as the torque shows:
    /// the start of the run of steps whose deconvolved torque left the
    /// band (it leads the lagging estimate the detection also needs).
    pub(super) fn rise_since(&self) -> Option<f64> {
        self.rise_since
    }

    /// Whether the calibration is over.
    pub(super) fn calibrated(&self) -> bool {
        self.calibrated
    }

    /// The fitted share `s` of the trapezoid's error the residual carries
    /// (1: the efforts are measured at the sample, -1: commanded from it)
    /// and its standard error (infinite before any contact-free motion).
    pub(super) fn timing_fit(&self) -> (f64, f64) {
        self.timing_fit
    }

    /// Feeds the observer's raw residual `r` and the motor torques `tau`
    /// (when torques are given) and decides contact. `r` is corrected in
    /// place for the efforts' fitted timing. `flag` is the step's
    /// robot-level flag, if any.
    pub(super) fn update(
        &mut self,
        opts: &EstimatorOptions,
        t: f64,
        torques: Option<(&mut [f64], &[f64])>,
        flag: Option<bool>,
    ) -> Result<bool> {
        let mut torques = torques;
        if let Some((r, tau)) = torques.as_mut() {
            let quiet_now = match self.mode {
                Detection::Flags => flag == Some(false),
                Detection::Effort => !self.on,
                Detection::Always | Detection::Auto => false,
            };
            let t0 = *self.t_start.get_or_insert(t);
            // The fit takes contact-free steps from the calibration's
            // start (against its running mean) on.
            let settled = t - t0 + TIME_SLACK >= 5.0 / opts.observer_gain;
            self.track(opts, t, r, tau, quiet_now, settled);
            let r: &[f64] = r;
            let quiet = match self.mode {
                Detection::Flags => flag == Some(false),
                Detection::Effort => true,
                Detection::Always | Detection::Auto => false,
            };
            // The observer starts from zero and reaches a constant
            // torque's value within 0.7% after five time constants: its
            // rise is not noise.
            let end = opts.calibration_time + 5.0 / opts.observer_gain + TIME_SLACK;
            if !self.calibrated && t - t0 <= end && quiet {
                if settled {
                    self.count += 1;
                    let k = self.count as f64;
                    for (j, &x) in r.iter().enumerate() {
                        let d = x - self.mean[j];
                        self.mean[j] += d / k;
                        self.m2[j] += d * (x - self.mean[j]);
                        self.emean[j] += (self.skew[j] - self.emean[j]) / k;
                    }
                }
            } else if !self.calibrated && (t - t0 > end || !quiet) {
                self.finish_calibration(opts);
            }
        }
        match self.mode {
            Detection::Auto => Err(Error::invalid(
                "detect",
                "a detection chosen before the first step",
                "auto",
            )),
            Detection::Always => Ok(true),
            Detection::Flags => flag.ok_or_else(|| {
                Error::invalid(
                    "in_contact",
                    "contact flags at every step (detect=flags)",
                    "none",
                )
            }),
            Detection::Effort => {
                let Some((r, _)) = torques else {
                    return Err(Error::invalid(
                        "tau",
                        "measured motor torques at every step (detect=effort)",
                        "none",
                    ));
                };
                if !self.calibrated {
                    return Ok(false);
                }
                for j in 0..r.len() {
                    self.bands[j] = self.band(j, opts);
                }
                let mut above = false;
                let mut rising = false;
                let mut inside = true;
                for (j, &x) in r.iter().enumerate() {
                    let d = (x - self.mean[j]).abs();
                    let c = (self.deconv[j] - self.mean[j]).abs();
                    let u = self.bands[j];
                    let band = opts.release_fraction * self.thresholds[j] + u;
                    // Both the estimate and the torque undone of its lag:
                    // after a release the estimate's decay is no contact.
                    above |= d.min(c) > self.thresholds[j] + u;
                    rising |= c > self.thresholds[j] + u;
                    inside &= d < band || c < band;
                }
                if rising {
                    self.rise_since.get_or_insert(t);
                } else {
                    self.rise_since = None;
                }
                // The calibration's offset may be a contact the log began
                // in: once it has left, the model explains the torque with
                // none. Without this the lift-off read as a contact of the
                // offset's opposite, sure, to the end.
                let gone = self.started_in_contact();
                if !self.on && above && gone {
                    self.mean.fill(0.0);
                    self.emean.fill(0.0);
                    self.rebased = true;
                    return Ok(false);
                }
                if !self.on {
                    self.on = above;
                    self.below_since = None;
                } else if inside || gone {
                    let since = *self.below_since.get_or_insert(t);
                    if t - since + TIME_SLACK >= opts.release_time {
                        self.on = false;
                        self.below_since = None;
                        if gone && !inside {
                            self.mean.fill(0.0);
                            self.emean.fill(0.0);
                            self.rebased = true;
                        }
                    }
                } else {
                    self.below_since = None;
                }
                Ok(self.on)
            }
        }
    }

    /// Whether a departure from the calibrated offset is that offset
    /// going away, as a lift-off unloads: within LIFT_TIME the torque fell
    /// by half the offset or more on a joint whose offset is beyond its
    /// band, and every joint's torque (deconvolved, without the offset) is
    /// back within its band of zero. A model's error drifts with the pose
    /// instead (on the Panda with the benchmark's model error, a slow
    /// drift through zero read as a lift-off and dropped the model's
    /// offset). Uses this step's bands.
    fn started_in_contact(&self) -> bool {
        let n = self.deconv.len();
        let band = |j: usize| self.thresholds[j] + self.bands[j];
        if self.hist_c.is_empty() {
            return false;
        }
        let fell = (0..n).any(|j| {
            let m = self.mean[j];
            let was = self.hist_c.get(0, j, n).unwrap_or(self.deconv[j]);
            m.abs() > band(j) && (was - self.deconv[j]) * m.signum() > 0.5 * m.abs()
        });
        fell && (0..n).all(|j| self.deconv[j].abs() < band(j))
    }

    /// Whether the calibrated offset was found to be a contact that left
    /// (and was dropped).
    pub(super) fn rebased(&self) -> bool {
        self.rebased
    }

    /// Joint `j`'s timing band (N m): the trapezoid's error the fit
    /// leaves, and the delay's.
    fn band(&self, j: usize, opts: &EstimatorOptions) -> f64 {
        let (s, sd) = self.timing_fit;
        // What the fit leaves, never more than the whole error the
        // correction may have added (`|s|`) and the half step the
        // trapezoid leaves before any fit.
        let left = (2.0 * sd).min(1.0 + s.abs());
        // A fitted skew of more than a step is a delay: the correction
        // puts its error where an impulse would be, the delay spreads it
        // over that time.
        let skew = (s.abs() - 1.0).max(0.0) * 0.5 * self.dt;
        left * (self.half[j] + self.emean[j].abs()) + (skew + opts.torque_delay) * self.lag[j]
    }

    /// The timing error and bands, the timing fit on a contact-free step,
    /// the residual's correction, and the deconvolved torque.
    fn track(
        &mut self,
        opts: &EstimatorOptions,
        t: f64,
        r: &mut [f64],
        tau: &[f64],
        quiet: bool,
        settled: bool,
    ) {
        let k = opts.observer_gain;
        let n = r.len();
        if let Some(tp) = self.t_prev {
            let dt = t - tp;
            self.dt = dt;
            let decay = (-k * dt).exp();
            for j in 0..n {
                let dtau = tau[j] - self.tau_prev[j];
                self.skew[j] = decay * self.skew[j] + 0.5 * k * dt * dtau;
                self.half[j] = decay * self.half[j] + 0.5 * k * dt * dtau.abs();
                self.lag[j] = decay * self.lag[j] + k * dtau.abs();
            }
            if !quiet {
                // A contact's torque rose, undetected, before it was
                // found: the steps just before a detection are not
                // contact-free evidence.
                self.pending.clear();
            } else if opts.effort_timing.is_none() && (self.calibrated || settled) {
                let mut step = [0.0, 0.0, 0.0, n as f64, t];
                for j in 0..n {
                    let scale = 1.0 / self.sigma[j];
                    let x = (r[j] - self.mean[j]) * scale;
                    let e = (self.skew[j] - self.emean[j]) * scale;
                    step[0] += x * e;
                    step[1] += e * e;
                    step[2] += x * x;
                }
                self.pending.push_back(step);
            }
            let mut changed = false;
            while self
                .pending
                .front()
                .is_some_and(|p| p[4] <= t - FIT_HORIZON + TIME_SLACK)
            {
                let p = self.pending.pop_front().unwrap_or_default();
                for i in 0..4 {
                    self.fit[i] += p[i];
                }
                changed = true;
            }
            let [re, ee, rr, count] = self.fit;
            if changed && ee > 0.0 {
                let s = re / ee;
                // Residuals within one observer time constant are one
                // observation: the variance counts 1/(K dt) samples as
                // one. The scatter is at least the calibrated noise (1 in
                // these whitened units): an exact log claims no more than
                // its torque changes show.
                let v = ((rr - s * re) / count).max(1.0);
                let sd = (v / ee / (k * dt).min(1.0)).sqrt();
                let most = 1.0 + 2.0 * MAX_SKEW / dt;
                // A timing error is a function of the torque's change
                // alone: where the fit explains under MIN_EXPLAINED of the
                // residual's variance, a skew beyond a step is more likely
                // the model's error (friction, masses) following the
                // torque's change, and correcting by it adds that error
                // back; the fit is then held to the two ways a log is
                // timed, measured or commanded (-1 to 1).
                let explained = if rr > 0.0 { re * re / (ee * rr) } else { 0.0 };
                let most = if explained >= MIN_EXPLAINED {
                    most
                } else {
                    1.0
                };
                self.timing_fit = (s.clamp(-most, most), sd);
            }
        }
        self.t_prev = Some(t);
        self.tau_prev.copy_from_slice(tau);
        let s = self.timing_fit.0;
        if s != 0.0 {
            for j in 0..n {
                r[j] -= s * (self.skew[j] - self.emean[j]);
            }
        }
        // Keep the newest entry at or before t - 1/K, and all after.
        self.hist_r.push(t, r);
        self.hist_r.keep_from(t - 1.0 / k, n);
        let start = self.hist_r.oldest_time().unwrap_or(t);
        let span = t - start;
        if span <= 0.0 {
            self.deconv.copy_from_slice(r);
            return;
        }
        let a = (-k * span).exp();
        for j in 0..n {
            let old = self.hist_r.get(0, j, n).unwrap_or(r[j]);
            self.deconv[j] = (r[j] - a * old) / (1.0 - a);
        }
        // The deconvolved torque over the last LIFT_TIME: how fast it came
        // to where it is.
        self.hist_c.push(t, &self.deconv);
        self.hist_c.keep_from(t - LIFT_TIME, n);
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
