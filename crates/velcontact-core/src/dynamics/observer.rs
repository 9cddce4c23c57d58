//! The generalized-momentum observer (De Luca and Mattone): estimates the
//! external joint torques from `q`, `qd`, the motor torques and the model.
//!
//! With `p = M(q) qd`, the dynamics give `p_dot = tau_m + tau_ext - h + M_dot qd`
//! (`h = C qd + g`, the bias forces; `M_dot = C + C^T`). The observer
//! `r(t) = K (p(t) - p(0) - int_0^t (tau_m - h + M_dot qd + r) ds)`
//! obeys `r_dot = K (tau_ext - r)`: a first-order filter of `tau_ext` with
//! time constant `1/K`. In discrete time `M_dot qd dt` is taken as
//! `(M_k - M_{k-1}) qd_k`, exact to first order in the step, and the motor
//! torque over a step as the mean of its two ends (trapezoidal): a log
//! may hold the torque measured at the sample (applied over the step
//! before it) or the one commanded from it (applied over the step after),
//! and either rule alone is off by the whole change of a step's torque
//! when the other is true, the trapezoid by half of it. That error, `K dt
//! |tau_k - tau_{k-1}| / 2` after a jump, decaying with `1/K`, is what
//! the estimator's timing band allows for.

use nalgebra::{DMatrix, DVector};

use super::{DynamicsData, GRAVITY, bias_forces, dim, mass_matrix};
use crate::model::Model;
use crate::{Error, Result};

/// A first-order momentum observer for one model (fixed base).
#[derive(Clone, Debug)]
pub struct MomentumObserver {
    gain: f64,
    data: DynamicsData,
    integral: DVector<f64>,
    p0: DVector<f64>,
    p: DVector<f64>,
    mdot_qd: DVector<f64>,
    m_prev: DMatrix<f64>,
    r: DVector<f64>,
    tau_prev: DVector<f64>,
    started: bool,
    t_prev: f64,
}

impl MomentumObserver {
    /// An observer with gain `K` (1/s); the estimate follows `tau_ext` with
    /// time constant `1/K`.
    pub fn new(model: &Model, gain: f64) -> Result<Self> {
        if !(gain > 0.0 && gain.is_finite()) {
            return Err(Error::InvalidArgument {
                what: "gain".into(),
                expected: "a positive gain in 1/s".into(),
                got: format!("{gain}"),
            });
        }
        if model.is_floating_base() {
            return Err(Error::InvalidArgument {
                what: "model".into(),
                expected: "a fixed-base model".into(),
                got: "a floating base".into(),
            });
        }
        let n = dim(model);
        Ok(Self {
            gain,
            data: DynamicsData::new(model),
            integral: DVector::zeros(n),
            p0: DVector::zeros(n),
            p: DVector::zeros(n),
            mdot_qd: DVector::zeros(n),
            m_prev: DMatrix::zeros(n, n),
            r: DVector::zeros(n),
            tau_prev: DVector::zeros(n),
            started: false,
            t_prev: 0.0,
        })
    }

    /// Forgets the state; the next update restarts the observer.
    pub fn reset(&mut self) {
        self.started = false;
    }

    /// Advances to time `t` (s) with the measured `q`, `qd` and motor torques
    /// `tau_m` (the model may differ from the true robot: that is the
    /// inertial-noise study). Returns the estimate of `tau_ext`; the first
    /// call starts the observer (estimate zero). Allocation-free.
    pub fn update(
        &mut self,
        model: &Model,
        t: f64,
        q: &[f64],
        qd: &[f64],
        tau_m: &[f64],
    ) -> Result<&[f64]> {
        let n = dim(model);
        crate::error::check_len("tau_m", tau_m, n)?;
        crate::error::check_finite("tau_m", tau_m)?;
        crate::error::check_len("qd", qd, n)?;
        crate::error::check_finite("qd", qd)?;
        if !t.is_finite() || (self.started && t <= self.t_prev) {
            return Err(Error::InvalidArgument {
                what: "t".into(),
                expected: format!("a time after {}", self.t_prev),
                got: format!("{t}"),
            });
        }
        let m = mass_matrix(model, &mut self.data, q)?;
        for i in 0..n {
            let (mut p, mut md) = (0.0, 0.0);
            for j in 0..n {
                p += m[(i, j)] * qd[j];
                md += (m[(i, j)] - self.m_prev[(i, j)]) * qd[j];
            }
            self.p[i] = p;
            self.mdot_qd[i] = md;
        }
        self.m_prev.copy_from(m);
        if !self.started {
            self.p0.copy_from(&self.p);
            self.integral.fill(0.0);
            self.r.fill(0.0);
            self.tau_prev.copy_from_slice(tau_m);
            self.started = true;
            self.t_prev = t;
            return Ok(self.r.as_slice());
        }
        let dt = t - self.t_prev;
        let h = bias_forces(model, &mut self.data, q, qd, None, &GRAVITY)?;
        for i in 0..n {
            // The M_dot qd term enters as (M_k - M_{k-1}) qd_k; the motor
            // torque as the step's trapezoid.
            let tau = 0.5 * (tau_m[i] + self.tau_prev[i]);
            self.integral[i] += (tau - h[i] + self.r[i]) * dt + self.mdot_qd[i];
        }
        self.tau_prev.copy_from_slice(tau_m);
        for i in 0..n {
            self.r[i] = self.gain * (self.p[i] - self.p0[i] - self.integral[i]);
        }
        self.t_prev = t;
        Ok(self.r.as_slice())
    }

    /// The current estimate of `tau_ext`.
    pub fn estimate(&self) -> &[f64] {
        self.r.as_slice()
    }
}
