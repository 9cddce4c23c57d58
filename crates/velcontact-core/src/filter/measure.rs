//! The measurement (eq. 14): each particle's log-weight less its capped
//! squared distance to the candidates over `2 sigma^2`, the weights'
//! normalization over fixed chunks, and recovery from a lost belief
//! (augmented MCL's injection, and a restart after `RESTART_AFTER` steps
//! with no particle within the gate).

use std::sync::atomic::Ordering::Relaxed;

use nalgebra::Vector3;
use rayon::prelude::*;

use super::candidates::WorldCandidates;
use super::chunking::CHUNK;
use super::filter::{FilterEstimate, ParticleFilter};
use super::grid::{CellList, LANES, SegmentGrid};
use super::summary::chunk_moments;
use super::workspace::{ChunkStats, LIST};
use crate::math::exp_neg;

/// Steps in a row with no particle within the gate (4 sigma) of the
/// candidates before the filter starts again on the last set.
const RESTART_AFTER: u32 = 3;

/// The squared cap of the measurement's distance, `(4 sigma)^2`: beyond
/// it a particle's likelihood no longer falls (eq. 14's floor).
#[inline]
fn cap2(me: f64) -> f64 {
    16.0 * me * me
}

impl ParticleFilter {
    /// The measurement of the moved particles. With candidates
    /// (`have`), the particles are grouped by cell (in the order the cells
    /// are first met, so the same for any thread count; those outside the
    /// grid last) and that order becomes theirs: the grouping then moves
    /// few of them from one step to the next, since they move little, and
    /// every later pass reads them in place. Each chunk of the grouped
    /// particles gathers its particles, builds the candidate list of each
    /// cell it holds and measures that cell's particles against it (eq.
    /// 14), and updates their log-weights. Then, either way, each chunk's
    /// weights `exp(lw - max)` about its own largest log-weight, their sums
    /// and running sums ([`ChunkStats`], `cum`). `nc` is the grid's cell
    /// count.
    pub(super) fn measure(&mut self, have: bool, nc: usize) {
        let me = self.opts.measurement_std;
        let cap2 = cap2(me);
        let inv2 = 0.5 / (me * me);
        let ws = &mut self.ws;
        let st = &mut self.state;
        ws.chunk_stats.clear();
        ws.chunk_stats
            .resize(st.particles.len().div_ceil(CHUNK), ChunkStats::default());
        if have {
            ws.group_by_cell(nc);
            let inside = ws.cells.last().map_or(0, |c| c.2 as usize);
            let grid = &ws.grid;
            // All of one length, so that one bounds check covers the
            // three gathers of a particle.
            let xs = &st.particles[..];
            let (ms, lw0) = (&st.moving[..xs.len()], &st.logw[..xs.len()]);
            let (cells, src) = (&ws.cells, &ws.src.0[..xs.len()]);
            ws.scratch_p
                .par_chunks_mut(CHUNK)
                .zip(ws.scratch_m.par_chunks_mut(CHUNK))
                .zip(ws.scratch_lw.par_chunks_mut(CHUNK))
                .zip(st.weights.par_chunks_mut(CHUNK))
                .zip(ws.cum.par_chunks_mut(CHUNK))
                .zip(ws.chunk_stats.par_iter_mut())
                .enumerate()
                .with_max_len(1)
                .for_each(|(c, (((((nx, nm), nlw), w), cum), st))| {
                    let a = c * CHUNK;
                    let places = src[a..a + nx.len()].iter();
                    for (s, ((x, m), lw)) in
                        places.zip(nx.iter_mut().zip(nm.iter_mut()).zip(nlw.iter_mut()))
                    {
                        let j = s.load(Relaxed) as usize;
                        (*x, *m, *lw) = (xs[j], ms[j], lw0[j]);
                    }
                    let (any, max) = LIST.with_borrow_mut(|list| {
                        measure_dispatch(grid, cells, a, inside, nx, nlw, cap2, inv2, list)
                    });
                    *st = chunk_weights(nlw, w, cum, max, any);
                });
            std::mem::swap(&mut st.particles, &mut ws.scratch_p);
            std::mem::swap(&mut st.moving, &mut ws.scratch_m);
            std::mem::swap(&mut st.logw, &mut ws.scratch_lw);
        } else {
            st.logw
                .par_chunks(CHUNK)
                .zip(st.weights.par_chunks_mut(CHUNK))
                .zip(ws.cum.par_chunks_mut(CHUNK))
                .zip(ws.chunk_stats.par_iter_mut())
                .for_each(|(((lw, w), cum), st)| {
                    let max = lw.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                    *st = chunk_weights(lw, w, cum, max, false);
                });
        }
    }

    /// Recovery, total: for [`RESTART_AFTER`] steps in a row no particle
    /// was within the gate (4 sigma) of the candidates, so the belief
    /// cannot explain the measurements at all (the filter was started on
    /// sets still carrying the pre-impact motion, or the contact jumped):
    /// starts again on `candidates` and returns the estimate. A single
    /// outlying set is not enough: the capped likelihood leaves the
    /// weights unchanged by it.
    pub(super) fn restart_if_lost(
        &mut self,
        candidates: &WorldCandidates,
        have: bool,
    ) -> Option<FilterEstimate> {
        let any_within = self.ws.chunk_stats.iter().any(|s| s.any);
        if have && !any_within {
            self.state.misses += 1;
        } else if have {
            self.state.misses = 0;
        }
        if self.state.misses < RESTART_AFTER || self.opts.alpha_fast <= 0.0 {
            return None;
        }
        let me = self.opts.measurement_std;
        let cap2 = cap2(me);
        self.state.misses = 0;
        self.place_all(candidates, self.state.step);
        let n_f = self.opts.num_particles as f64;
        let e = self.summarize(n_f, (-0.5 * cap2 / (me * me)).exp(), 1.0);
        self.state.estimate = Some(e);
        Some(e)
    }

    /// The normalization, from the chunks' statistics in chunk order: with
    /// `M` the largest log-weight, chunk `c`'s weights times
    /// `exp(max_c - M) / S` are the normalized ones, where `S` is the sum
    /// over the chunks of `sum_c exp(max_c - M)` (`sum_c` the chunk's sum);
    /// the log-weights are normalized by `shift = M + ln S`, and
    /// `ESS = 1 / sum w^2 = S^2 / sum_c sq_c exp(2 (max_c - M))`. Fills
    /// each chunk's offset and scale (`chunk_scale`); returns
    /// `(shift, ess)`. The log-weights were normalized before the step, so
    /// `shift` is the log of the measurement's predictive likelihood.
    pub(super) fn normalizer(&mut self) -> (f64, f64) {
        let stats = &self.ws.chunk_stats;
        let mx = stats
            .iter()
            .map(|s| s.max)
            .fold(f64::NEG_INFINITY, f64::max);
        let (mut sum, mut sq) = (0.0, 0.0);
        for st in stats {
            let f = (st.max - mx).exp();
            sum += st.sum * f;
            sq += st.sq * f * f;
        }
        let shift = mx + sum.ln();
        let ess = sum * sum / sq;
        let mut off = 0.0;
        self.ws.chunk_scale.clear();
        for st in stats {
            let scale = (st.max - mx).exp() / sum;
            self.ws.chunk_scale.push((off, scale));
            off += st.sum * scale;
        }
        (shift, ess)
    }

    /// Recovery, partial (augmented MCL): updates the likelihood averages
    /// `w_slow` and `w_fast` with this step's `likelihood` and returns the
    /// number of particles to draw afresh, `(1 - w_fast / w_slow) n`.
    pub(super) fn injection(&mut self, have: bool, likelihood: f64) -> usize {
        let mut inject = 0.0;
        let st = &mut self.state;
        if have && self.opts.alpha_fast > 0.0 {
            if st.w_slow == 0.0 {
                st.w_slow = likelihood;
                st.w_fast = likelihood;
            }
            st.w_slow += self.opts.alpha_slow * (likelihood - st.w_slow);
            st.w_fast += self.opts.alpha_fast * (likelihood - st.w_fast);
            inject = (1.0 - st.w_fast / st.w_slow).max(0.0);
        }
        let n = self.opts.num_particles;
        ((inject * n as f64).round() as usize).min(n)
    }

    /// Without resampling: the normalized weights and log-weights (less
    /// `shift`), and the summary's partial sums about `x0`, in one pass.
    pub(super) fn normalize(&mut self, shift: f64, x0: Vector3<f64>) {
        let (xs, mv) = (&self.state.particles, &self.state.moving);
        let scales = &self.ws.chunk_scale;
        let parts = &mut self.ws.partials;
        parts.clear();
        parts.resize(xs.len().div_ceil(CHUNK), [0.0; 12]);
        self.state
            .weights
            .par_chunks_mut(CHUNK)
            .zip(self.state.logw.par_chunks_mut(CHUNK))
            .zip(parts.par_iter_mut())
            .enumerate()
            .with_max_len(1)
            .for_each(|(c, ((w, lw), p))| {
                let scale = scales[c].1;
                for (w, lw) in w.iter_mut().zip(lw.iter_mut()) {
                    *w *= scale;
                    *lw -= shift;
                }
                *p = chunk_moments(c * CHUNK, xs, w, 1.0, mv, x0);
            });
    }
}

avx2_dispatch! {
    /// [`exp_run`], for AVX2 when the CPU has it.
    fn exp_dispatch(lw: &[f64], w: &mut [f64], max: f64) = exp_run;
}

/// `w = exp(lw - max)` ([`exp_neg`]).
#[inline(always)]
fn exp_run(lw: &[f64], w: &mut [f64], max: f64) {
    for (w, &lw) in w.iter_mut().zip(lw) {
        *w = exp_neg(lw - max);
    }
}

/// One chunk's weights `w = exp(lw - max)` from its log-weights `lw`, with
/// their running sums in `cum`, and its [`ChunkStats`].
fn chunk_weights(lw: &[f64], w: &mut [f64], cum: &mut [f64], max: f64, any: bool) -> ChunkStats {
    exp_dispatch(lw, w, max);
    let (mut sum, mut sq) = (0.0, 0.0);
    for (&w, c) in w.iter().zip(cum.iter_mut()) {
        sum += w;
        sq += w * w;
        *c = sum;
    }
    ChunkStats { max, sum, sq, any }
}

avx2_dispatch! {
    /// [`measure_chunk`], for AVX2 when the CPU has it.
    #[allow(clippy::too_many_arguments)]
    fn measure_dispatch(
        grid: &SegmentGrid,
        cells: &[(u32, u32, u32)],
        a: usize,
        inside: usize,
        xs: &[Vector3<f64>],
        lw: &mut [f64],
        cap2: f64,
        inv2: f64,
        list: &mut CellList,
    ) -> (bool, f64) = measure_chunk;
}

/// The measurement (eq. 14) of the grouped particles `xs` at places
/// `a..a + xs.len()`: each log-weight in `lw` less `d^2 / (2 sigma^2)`
/// (`inv2 = 1 / (2 sigma^2)`) for the capped squared distance `d^2` to the
/// candidates. `cells` are the occupied cells with their ranges of places,
/// which end at `inside`; the places from there are outside the grid, at
/// the cap. Per cell, its particles in the chunk are measured eight at a
/// time against its candidate list ([`CellList::capped_d2_points`], in
/// single precision relative to the cell's centre, whose arithmetic over
/// the eight lanes vectorizes); fewer than four are queried directly,
/// which is cheaper than a list. Returns whether any particle is
/// within the cap, and the largest updated log-weight.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn measure_chunk(
    grid: &SegmentGrid,
    cells: &[(u32, u32, u32)],
    a: usize,
    inside: usize,
    xs: &[Vector3<f64>],
    lw: &mut [f64],
    cap2: f64,
    inv2: f64,
    list: &mut CellList,
) -> (bool, f64) {
    let (mut any, mut mx) = (false, f64::NEG_INFINITY);
    let b = a + xs.len();
    let first = cells.partition_point(|c| c.2 as usize <= a);
    for &(key, start, end) in &cells[first..] {
        if start as usize >= b {
            break;
        }
        let r = (start as usize).max(a) - a..(end as usize).min(b) - a;
        let (px, lw) = (&xs[r.clone()], &mut lw[r]);
        let mut update = |lw: &mut f64, d: f64| {
            any |= d < cap2;
            *lw -= d * inv2;
            mx = mx.max(*lw);
        };
        if px.len() >= 4 && grid.cell_list(key, cap2, list) {
            // Eight particles at a time; a short last group repeats its
            // last particle in the spare lanes.
            for (at, lw) in (0..px.len()).step_by(LANES).zip(lw.chunks_mut(LANES)) {
                let p = std::array::from_fn(|l| &px[(at + l).min(px.len() - 1)]);
                for (lw, d) in lw.iter_mut().zip(list.capped_d2_points(p, cap2)) {
                    update(lw, d);
                }
            }
        } else {
            for (x, lw) in px.iter().zip(lw.iter_mut()) {
                update(lw, grid.capped_d2(x, cap2));
            }
        }
    }
    // Outside the grid: at the cap.
    for lw in &mut lw[inside.clamp(a, b) - a..] {
        *lw -= cap2 * inv2;
        mx = mx.max(*lw);
    }
    (any, mx)
}
