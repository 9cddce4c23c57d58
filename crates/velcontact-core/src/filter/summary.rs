//! The estimate: weighted mean, covariance, mode and moving weight of the
//! cloud, from per-chunk partial sums added in chunk order (the same bits
//! for any thread count).

use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;

use super::chunking::CHUNK;
use super::filter::{FilterEstimate, ParticleFilter};

/// The partial sums of the summary over particles `a..a + ws.len()` with
/// normalized weights `scale * ws`, about `x0` (so the second moments do
/// not cancel): `[sum w d (3), sum w d d^T (xx xy xz yy yz zz), sum moving
/// w, best w, best index]` for `d = x - x_0`.
#[inline(always)]
pub(super) fn chunk_moments(
    a: usize,
    xs: &[Vector3<f64>],
    ws: &[f64],
    scale: f64,
    mv: &[bool],
    x0: Vector3<f64>,
) -> [f64; 12] {
    let mut q = [0.0; 12];
    q[10] = f64::NEG_INFINITY;
    q[11] = a as f64;
    for (i, (x, &w)) in (a..).zip(xs[a..].iter().zip(ws)) {
        let w = w * scale;
        let d = x - x0;
        q[0] += d.x * w;
        q[1] += d.y * w;
        q[2] += d.z * w;
        q[3] += d.x * d.x * w;
        q[4] += d.x * d.y * w;
        q[5] += d.x * d.z * w;
        q[6] += d.y * d.y * w;
        q[7] += d.y * d.z * w;
        q[8] += d.z * d.z * w;
        if mv[i] {
            q[9] += w;
        }
        if w > q[10] {
            q[10] = w;
            q[11] = i as f64;
        }
    }
    q
}

impl ParticleFilter {
    /// Mean, covariance, mode and moving weight of the cloud, in parallel
    /// over fixed chunks whose partial sums are added in chunk order (the
    /// same bits for any thread count).
    pub(super) fn summarize(&mut self, ess: f64, likelihood: f64, injected: f64) -> FilterEstimate {
        let (xs, ws, mv) = (
            &self.state.particles,
            &self.state.weights,
            &self.state.moving,
        );
        let x0 = xs[0];
        let parts = &mut self.ws.partials;
        parts.clear();
        parts.resize(xs.len().div_ceil(CHUNK), [0.0; 12]);
        parts
            .par_iter_mut()
            .zip(ws.par_chunks(CHUNK))
            .enumerate()
            .for_each(|(c, (p, w))| *p = chunk_moments(c * CHUNK, xs, w, 1.0, mv, x0));
        self.summary(x0, ess, likelihood, injected)
    }

    /// The estimate from the partial sums of [`chunk_moments`] in
    /// `partials`, added in chunk order.
    pub(super) fn summary(
        &self,
        x0: Vector3<f64>,
        ess: f64,
        likelihood: f64,
        injected: f64,
    ) -> FilterEstimate {
        let parts = &self.ws.partials;
        let mut q = [0.0; 10];
        let (mut best, mut bw) = (0usize, f64::NEG_INFINITY);
        for p in parts.iter() {
            for k in 0..10 {
                q[k] += p[k];
            }
            if p[10] > bw {
                bw = p[10];
                best = p[11] as usize;
            }
        }
        let m = Vector3::new(q[0], q[1], q[2]);
        let mean = x0 + m;
        let moving = q[9];
        let cov =
            Matrix3::new(q[3], q[4], q[5], q[4], q[6], q[7], q[5], q[7], q[8]) - m * m.transpose();
        let largest = cov.symmetric_eigenvalues().max().max(0.0).sqrt();
        let tol = self.opts.converge_std.unwrap_or(self.opts.measurement_std);
        FilterEstimate {
            mean,
            covariance: cov,
            mode: self.state.particles[best],
            ess,
            converged: largest < tol,
            moving_fraction: moving,
            likelihood,
            injected,
        }
    }
}
