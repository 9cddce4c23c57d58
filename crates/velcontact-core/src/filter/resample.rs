//! Resampling: systematic (one uniform offset, evenly spaced pointers into
//! the cumulative weights: unbiased, low variance), walked in parallel over
//! fixed chunks of the new particles, with the injection of fresh ones
//! drawn from the candidates.

use nalgebra::Vector3;
use rayon::prelude::*;

use super::candidates::{Placer, WorldCandidates};
use super::chunking::{CHUNK, stream};
use super::filter::ParticleFilter;
use super::options::MotionModel;
use super::summary::chunk_moments;

impl ParticleFilter {
    /// Systematic resampling into `scratch_p` and `scratch_m` (the caller
    /// swaps them in): one uniform offset, evenly spaced pointers into the
    /// cumulative weights (unbiased, low variance), for all but the last
    /// `fresh` particles, which are drawn from `candidates` as at a reset.
    /// The weights are those of the measurement, per chunk
    /// (the workspace's `chunk_scale`); the summary's partial sums are
    /// taken from them in the same pass.
    pub(super) fn resample(
        &mut self,
        candidates: &WorldCandidates,
        fresh: usize,
        x0: Vector3<f64>,
    ) {
        let n = self.opts.num_particles;
        let mut r = stream(self.opts.seed, self.state.step, u64::MAX - 1);
        let u0 = r.uniform();
        let kept = n - fresh;
        // One parallel pass over fixed chunks of the new particles: a chunk
        // of kept ones finds its first source by bisection and walks on
        // from there, copying as it goes (the serial walk's sources); the
        // fresh ones are drawn from the candidates; and the weights become
        // uniform, once the chunk's own old weights are summarized.
        let (cum, scales) = (&self.ws.cum[..], &self.ws.chunk_scale[..]);
        // The cumulative normalized weight to particle `j`, nondecreasing
        // in `j` (within a chunk, a constant plus a constant times a
        // running sum; across, each chunk starts from the last one's end).
        let cum_at = |j: usize| {
            let (off, scale) = scales[j / CHUNK];
            off + scale * cum[j]
        };
        let (seed, step) = (self.opts.seed, self.state.step);
        let mixture = matches!(self.opts.motion_model, MotionModel::Mixture { .. });
        let moving_all = matches!(self.opts.motion_model, MotionModel::Moving);
        let placer = (fresh > 0).then(|| Placer::new(candidates, &mut self.ws.scratch_len));
        let (particles, moving) = (&self.state.particles, &self.state.moving);
        let (lw, w) = (-(n as f64).ln(), 1.0 / n as f64);
        let parts = &mut self.ws.partials;
        parts.clear();
        parts.resize(n.div_ceil(CHUNK), [0.0; 12]);
        self.ws
            .scratch_p
            .par_chunks_mut(CHUNK)
            .zip(self.ws.scratch_m.par_chunks_mut(CHUNK))
            .zip(self.state.logw.par_chunks_mut(CHUNK))
            .zip(self.state.weights.par_chunks_mut(CHUNK))
            .zip(parts.par_iter_mut())
            .enumerate()
            .with_max_len(1)
            .for_each(|(c, ((((xs, ms), lws), ws), p))| {
                let k0 = c * CHUNK;
                *p = chunk_moments(k0, particles, ws, scales[c].1, moving, x0);
                let copies = kept.saturating_sub(k0).min(xs.len());
                systematic_walk(&cum_at, n, kept, u0, k0..k0 + copies, |k, j| {
                    xs[k - k0] = particles[j];
                    ms[k - k0] = moving[j];
                });
                // The fresh ones, drawn from the candidates.
                if let Some(placer) = &placer {
                    let rest = xs[copies..].iter_mut().zip(&mut ms[copies..]);
                    let mut seg = usize::MAX;
                    for (k, (x, m)) in (k0 + copies..).zip(rest) {
                        let i = k - kept;
                        let mut r = stream(seed, step, (n + i) as u64);
                        *x = placer.place_from(i, fresh, &mut r, &mut seg);
                        *m = moving_all || (mixture && i % 2 == 1);
                    }
                }
                lws.fill(lw);
                ws.fill(w);
            });
    }
}

/// Systematic resampling of normalized `weights` with offset `u0` in
/// `[0, 1)`: calls `take(k, j)` for `k = 0..n`, meaning new particle `k` is
/// a copy of old particle `j`. The pointers are `(u0 + k) / n`, so particle
/// `j` is copied `floor` or `ceil` of `n w_j` times, `n w_j` on average over
/// `u0` (unbiased).
pub fn systematic_resample(weights: &[f64], u0: f64, take: impl FnMut(usize, usize)) {
    systematic_resample_n(weights, weights.len(), u0, take)
}

/// The pointers `ks` (a range of `0..m`) of [`systematic_resample_n`] over
/// `n` weights from their cumulative sums `cum(j)` (nondecreasing in `j`):
/// calls `take(k, j)`, in order of `k`, with the same `j` as the serial
/// walk over weights whose running sums are `cum(j)`, starting from a
/// bisection instead of from the first weight.
///
/// The serial walk gives pointer `k`, at `u(k) = (u0 + k) / m`, the first
/// `j` with `u(k) <= cum(j)` (the last weight if none). `u(k)` does not
/// decrease with `k` (each operation rounds monotonically), so the
/// pointers that source `j` and those before it take are a prefix
/// `0..e(j)` of `0..m`: `e(j)` is the first `k` with `u(k) > cum(j)` (`m`
/// for the last source), estimated as `floor(cum(j) m - u0) + 1` and then
/// moved to the exact answer by the same comparison the walk makes.
/// Source `j + 1` starts at `e(j)`. Walking the sources rather than the
/// pointers, each source's start is stored at its place in a buffer, later
/// sources of no pointer overwriting earlier ones at the same place, and a
/// running maximum over the buffer gives each pointer its source. Neither
/// loop has a branch that depends on how many copies a source gets (the
/// pointers' walk had one per pointer, mispredicted about as often as the
/// weights vary).
fn systematic_walk(
    cum: &impl Fn(usize) -> f64,
    n: usize,
    m: usize,
    u0: f64,
    ks: std::ops::Range<usize>,
    mut take: impl FnMut(usize, usize),
) {
    if n == 0 || ks.is_empty() {
        return;
    }
    let inv = 1.0 / m as f64;
    // Through `u32` (`ParticleFilter::new` keeps the particle count below
    // `u32::MAX`): the conversion to `f64` from it is one instruction, from
    // `usize` a sequence; the value is the same.
    debug_assert!(m <= u32::MAX as usize);
    let u = |k: usize| (u0 + k as u32 as f64) * inv;
    let mf = m as f64;
    // The first pointer not taken by sources up to `j`.
    let end = |j: usize| -> usize {
        if j + 1 >= n {
            return m;
        }
        let c = cum(j);
        let t = c * mf - u0;
        // `floor(t) + 1`, clamped to `0..=m` (`t` is finite: the weights
        // are normalized).
        let mut e = if t < 0.0 {
            0
        } else {
            ((t as u32 as usize) + 1).min(m)
        };
        // The estimate is off by at most a rounding, so each way is one
        // test, taken out of line when it fails (as a loop inline, the
        // compiler vectorized it, at a cost far above the walk's).
        if (e > 0 && u(e - 1) > c) || (e < m && u(e) <= c) {
            e = settle(e, m, c, &u);
        }
        e
    };
    const PIECE: usize = 512;
    let mut buf = [0usize; PIECE];
    let mut k0 = ks.start;
    while k0 < ks.end {
        let k1 = (k0 + PIECE).min(ks.end);
        // The source of pointer `k0`: the first `j` with `u(k0) <= cum(j)`.
        let uk = u(k0);
        let (mut lo, mut hi) = (0, n);
        while lo < hi {
            let mid = lo + (hi - lo) / 2;
            if cum(mid) < uk {
                lo = mid + 1;
            } else {
                hi = mid;
            }
        }
        let mut j = lo.min(n - 1);
        let len = k1 - k0;
        buf[..len].fill(0);
        buf[0] = j;
        loop {
            let e = end(j);
            if e >= k1 {
                break;
            }
            j += 1;
            buf[e - k0] = j;
        }
        let mut cur = 0;
        for (k, &b) in (k0..k1).zip(&buf[..len]) {
            cur = cur.max(b);
            take(k, cur);
        }
        k0 = k1;
    }
}

/// The first `k` in `0..m` with `u(k) > c`, from a guess `e` ([`systematic_walk`]).
#[cold]
#[inline(never)]
fn settle(mut e: usize, m: usize, c: f64, u: &impl Fn(usize) -> f64) -> usize {
    while e > 0 && u(e - 1) > c {
        e -= 1;
    }
    while e < m && u(e) <= c {
        e += 1;
    }
    e
}

/// [`systematic_resample`] drawing `m` particles (`k = 0..m`, pointers
/// `(u0 + k) / m`) from `weights`.
pub fn systematic_resample_n(
    weights: &[f64],
    m: usize,
    u0: f64,
    mut take: impl FnMut(usize, usize),
) {
    let n = weights.len();
    if n == 0 || m == 0 {
        return;
    }
    let (mut acc, mut j) = (weights[0], 0usize);
    let inv = 1.0 / m as f64;
    for k in 0..m {
        let u = (u0 + k as f64) * inv;
        while u > acc && j + 1 < n {
            j += 1;
            acc += weights[j];
        }
        take(k, j);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    #[test]
    fn chunked_walks_take_the_serial_walks_sources() {
        let mut r = SplitMix64::new(11);
        for (n, m) in [
            (1, 1),
            (5, 3),
            (1000, 1000),
            (3000, 2500),
            (4096, 4096),
            (5, 3000),
            (3000, 50),
        ] {
            // Skewed weights, some zero, as after a sharp measurement.
            let mut w: Vec<f64> = (0..n)
                .map(|_| {
                    let u = r.uniform();
                    if u < 0.2 { 0.0 } else { u.powi(8) }
                })
                .collect();
            if w.iter().all(|&x| x == 0.0) {
                w[0] = 1.0;
            }
            let s: f64 = w.iter().sum();
            w.iter_mut().for_each(|x| *x /= s);
            let mut cum = vec![0.0; n];
            let mut acc = 0.0;
            for (c, &x) in cum.iter_mut().zip(&w) {
                acc += x;
                *c = acc;
            }
            for u0 in [0.0, r.uniform(), 0.999_999] {
                let mut serial = vec![usize::MAX; m];
                systematic_resample_n(&w, m, u0, |k, j| serial[k] = j);
                // Ranges shorter and longer than the walk's buffer.
                for len in [7, 512, 1500] {
                    let mut chunked = vec![usize::MAX; m];
                    for k0 in (0..m).step_by(len) {
                        let ks = k0..(k0 + len).min(m);
                        systematic_walk(&|j| cum[j], n, m, u0, ks, |k, j| chunked[k] = j);
                    }
                    assert_eq!(chunked, serial, "n {n} m {m} u0 {u0} len {len}");
                }
            }
        }
    }
}
