//! [`ParticleFilter`]: its state, the reset, and the step that runs the
//! phases in order (motion, grouping and measurement, recovery,
//! normalization, resampling, summary), each in the file named for it.

use nalgebra::{Isometry3, Matrix3, Vector3};
use rayon::prelude::*;

use super::candidates::{Placer, WorldCandidates};
use super::chunking::stream;
use super::options::{FilterOptions, MotionModel};
use super::workspace::FilterWorkspace;
use crate::{Error, Result};

/// Grid cell of the per-step candidate index, in `measurement_std`: the
/// 4-sigma cap, so the segments within the cap of any point of a cell are
/// in the 27 cells around it.
pub(super) const GRID_CELL: f64 = 4.0;

/// The filter's estimate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FilterEstimate {
    /// Weighted mean of the particles (world, m).
    pub mean: Vector3<f64>,
    /// Weighted covariance (m^2).
    pub covariance: Matrix3<f64>,
    /// The particle of largest weight.
    pub mode: Vector3<f64>,
    /// Effective sample size before resampling.
    pub ess: f64,
    /// Whether the cloud's largest standard deviation is below `converge_std`.
    pub converged: bool,
    /// Fraction of weight on the moving hypothesis (mixture model).
    pub moving_fraction: f64,
    /// The measurement's likelihood under the prediction,
    /// `sum_i w_i exp(-d_i^2 / 2 sigma^2)` (1 at a reset): how well the
    /// candidate set agreed with the particles.
    pub likelihood: f64,
    /// Fraction of the particles drawn afresh from the candidate set at this
    /// step (see [`FilterOptions::alpha_slow`]).
    pub injected: f64,
}

/// What the filter carries from one step to the next: everything its
/// results depend on besides the options.
#[derive(Clone, Debug)]
pub(super) struct FilterState {
    /// Particles (world, m), grouped by grid cell since the last step.
    pub(super) particles: Vec<Vector3<f64>>,
    /// Per particle: whether it holds the moving hypothesis.
    pub(super) moving: Vec<bool>,
    /// Normalized log-weights.
    pub(super) logw: Vec<f64>,
    /// Normalized weights.
    pub(super) weights: Vec<f64>,
    /// Steps since the reset; keys the random streams.
    pub(super) step: u64,
    /// The last estimate (`None` before the first reset).
    pub(super) estimate: Option<FilterEstimate>,
    /// Long- and short-term averages of the measurement likelihood
    /// (augmented MCL; 0 until the first measurement after a reset).
    pub(super) w_slow: f64,
    pub(super) w_fast: f64,
    /// Steps in a row with no particle within the gate.
    pub(super) misses: u32,
}

/// A particle filter over candidate sets (Sec. VI-B).
#[derive(Clone, Debug)]
pub struct ParticleFilter {
    pub(super) opts: FilterOptions,
    pub(super) state: FilterState,
    pub(super) ws: FilterWorkspace,
}

impl ParticleFilter {
    /// A filter with `opts`; call [`ParticleFilter::reset`] before stepping.
    pub fn new(opts: FilterOptions) -> Result<Self> {
        opts.validate()?;
        let n = opts.num_particles;
        Ok(Self {
            opts,
            state: FilterState {
                particles: vec![Vector3::zeros(); n],
                moving: vec![false; n],
                logw: vec![0.0; n],
                weights: vec![1.0 / n as f64; n],
                step: 0,
                estimate: None,
                w_slow: 0.0,
                w_fast: 0.0,
                misses: 0,
            },
            ws: FilterWorkspace::new(n),
        })
    }

    /// The options.
    pub fn options(&self) -> &FilterOptions {
        &self.opts
    }

    /// Particles (world, m). Their order is not kept from step to step:
    /// each step groups them by grid cell, and resampling copies them.
    pub fn particles(&self) -> &[Vector3<f64>] {
        &self.state.particles
    }

    /// Normalized weights, in the order of [`ParticleFilter::particles`].
    pub fn weights(&self) -> &[f64] {
        &self.state.weights
    }

    /// Whether each particle holds the moving hypothesis, in the order of
    /// [`ParticleFilter::particles`].
    pub fn moving(&self) -> &[bool] {
        &self.state.moving
    }

    /// The last estimate (`None` before the first reset).
    pub fn estimate(&self) -> Option<&FilterEstimate> {
        self.state.estimate.as_ref()
    }

    /// Initializes the particles on the first candidate set (the time of
    /// impact): spread evenly by arc length along the set's segments
    /// (stratified), or on its points in turn when it has none. Weights
    /// become uniform.
    pub fn reset(&mut self, candidates: &WorldCandidates) -> Result<FilterEstimate> {
        if candidates.points.is_empty() {
            return Err(Error::invalid(
                "points_world",
                "at least one candidate point",
                "none",
            ));
        }
        candidates.check()?;
        self.state.step = 0;
        self.place_all(candidates, u64::MAX);
        let n = self.opts.num_particles;
        let e = self.summarize(n as f64, 1.0, 0.0);
        self.state.estimate = Some(e);
        Ok(e)
    }

    /// Places every particle on `candidates` (stratified by arc length) with
    /// uniform weights; `stream_step` keys the random streams.
    pub(super) fn place_all(&mut self, candidates: &WorldCandidates, stream_step: u64) {
        let n = self.opts.num_particles;
        let seed = self.opts.seed;
        let mixture = matches!(self.opts.motion_model, MotionModel::Mixture { .. });
        let moving_all = matches!(self.opts.motion_model, MotionModel::Moving);
        let placer = Placer::new(candidates, &mut self.ws.scratch_len);
        let st = &mut self.state;
        st.particles
            .par_iter_mut()
            .zip(st.moving.par_iter_mut())
            .enumerate()
            .for_each(|(i, (x, m))| {
                let (mut r, mut seg) = (stream(seed, stream_step, i as u64), usize::MAX);
                *x = placer.place_from(i, n, &mut r, &mut seg);
                *m = moving_all || (mixture && i % 2 == 1);
            });
        let lw = -(n as f64).ln();
        st.logw.iter_mut().for_each(|w| *w = lw);
        st.weights.iter_mut().for_each(|w| *w = 1.0 / n as f64);
        // The likelihood averages start from the next measurement.
        st.w_slow = 0.0;
        st.w_fast = 0.0;
        st.misses = 0;
    }

    /// One step: motion, then measurement against `candidates` (world),
    /// then resampling if needed. `link_motion` is `H_W,L(t) H_W,L(t-1)^-1`,
    /// the link's displacement since the last step, used by the moving
    /// hypothesis (identity when `None`). With no candidates the step only
    /// applies the motion (the weights carry over).
    ///
    /// Runs on the current rayon pool ([`crate::on_pool`]: from a thread
    /// outside any pool, the whole step, with its four parallel passes,
    /// moves onto the global pool at once). A control loop does better to
    /// run on a thread of the pool, e.g. one built from the loop's thread
    /// with `ThreadPoolBuilder::use_current_thread`: the step then starts
    /// in place, without the hand-over to the pool and back.
    pub fn step(
        &mut self,
        candidates: &WorldCandidates,
        link_motion: Option<&Isometry3<f64>>,
    ) -> Result<FilterEstimate> {
        crate::on_pool(|| self.step_in_pool(candidates, link_motion))
    }

    /// [`ParticleFilter::step`] on a thread of the pool that runs it.
    fn step_in_pool(
        &mut self,
        candidates: &WorldCandidates,
        link_motion: Option<&Isometry3<f64>>,
    ) -> Result<FilterEstimate> {
        if self.state.estimate.is_none() {
            return Err(Error::invalid(
                "filter",
                "reset() before step()",
                "a filter never reset",
            ));
        }
        candidates.check()?;
        let n = self.opts.num_particles;
        self.ws.prepare(n);
        self.state.step += 1;
        let have = !candidates.points.is_empty();
        // Motion (eq. 13), with each particle's grid cell (`motion.rs`).
        let cells = self.move_particles(candidates, link_motion);
        // Grouping by cell and measurement (eq. 14) (`measure.rs`).
        self.measure(have, cells);
        if let Some(e) = self.restart_if_lost(candidates, have) {
            return Ok(e);
        }
        let (shift, ess) = self.normalizer();
        let likelihood = if have { shift.exp() } else { 1.0 };
        let fresh = self.injection(have, likelihood);
        let x0 = self.state.particles[0];
        let resample = fresh > 0 || ess < self.opts.resample_threshold * n as f64;
        if resample {
            // Into the workspace's scratch, swapped in after the summary
            // (`resample.rs`).
            self.resample(candidates, fresh, x0);
        } else {
            self.normalize(shift, x0);
        }
        let e = self.summary(x0, ess, likelihood, fresh as f64 / n as f64);
        if resample {
            std::mem::swap(&mut self.state.particles, &mut self.ws.scratch_p);
            std::mem::swap(&mut self.state.moving, &mut self.ws.scratch_m);
        }
        self.state.estimate = Some(e);
        Ok(e)
    }

    /// Moves every particle to `f(particle)`, in parallel: for instance onto
    /// the link's surface, where the contact is
    /// ([`crate::geometry::SurfaceProjector`], mapped through the link's
    /// pose). Weights are kept; the estimate is updated.
    pub fn project_particles(&mut self, f: impl Fn(&Vector3<f64>) -> Vector3<f64> + Sync) {
        self.state.particles.par_iter_mut().for_each(|x| *x = f(x));
        if let Some(e) = self.state.estimate {
            let e = self.summarize(e.ess, e.likelihood, e.injected);
            self.state.estimate = Some(e);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The workspace holds nothing the results depend on: a filter whose
    /// workspace is dropped between steps gives the same bits.
    #[test]
    fn a_fresh_workspace_changes_nothing() {
        let set = |k: usize| WorldCandidates {
            points: (0..50)
                .map(|i| {
                    let s = i as f64 / 49.0 + 0.01 * k as f64;
                    Vector3::new(0.02 * (6.0 * s).cos(), 0.02 * (6.0 * s).sin(), 0.1 * s)
                })
                .collect(),
            segments: (0..49).map(|i| [i, i + 1]).collect(),
        };
        let opts = FilterOptions {
            num_particles: 1500,
            motion_model: MotionModel::Mixture { switch_prob: 0.1 },
            ..Default::default()
        };
        let (mut a, mut b) = (
            ParticleFilter::new(opts).unwrap(),
            ParticleFilter::new(opts).unwrap(),
        );
        a.reset(&set(0)).unwrap();
        b.reset(&set(0)).unwrap();
        for k in 1..40 {
            b.ws = FilterWorkspace::default();
            let (ea, eb) = (
                a.step(&set(k), None).unwrap(),
                b.step(&set(k), None).unwrap(),
            );
            assert_eq!(ea, eb, "step {k}");
        }
        assert_eq!(a.particles(), b.particles());
        assert_eq!(a.weights(), b.weights());
        assert_eq!(a.moving(), b.moving());
    }
}
