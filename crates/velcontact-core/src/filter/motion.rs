//! The motion step (eq. 13): each particle's Gaussian step, after the
//! link's motion for the moving hypothesis, and its new grid cell, while
//! the candidates' segments are bucketed into the grid.

use nalgebra::{Isometry3, Point3, Vector3};
use rayon::prelude::*;

use super::candidates::WorldCandidates;
use super::chunking::{CHUNK, stream};
use super::filter::{GRID_CELL, ParticleFilter};
use super::grid::GridLayout;
use super::options::MotionModel;
use crate::rng::{NORMAL_LANES, SplitMix64};

impl ParticleFilter {
    /// Moves every particle (eq. 13, and the moving hypothesis by
    /// `link_motion`, identity when `None`), finds each one's cell of the
    /// grid of cap-sized cells over `candidates`, and each chunk's cells
    /// ([`ChunkCells::count`](super::workspace::ChunkCells)); returns the
    /// grid's cell count. Where the grid's cells are is found first, then
    /// the segments are put into them while the particles move (the
    /// bucketing is serial, and would otherwise leave the other threads
    /// waiting).
    pub(super) fn move_particles(
        &mut self,
        candidates: &WorldCandidates,
        link_motion: Option<&Isometry3<f64>>,
    ) -> usize {
        let s_mo = self.opts.motion_std;
        let mv = Motion {
            seed: self.opts.seed,
            step: self.state.step,
            switch: match self.opts.motion_model {
                MotionModel::Mixture { switch_prob } => switch_prob,
                _ => 0.0,
            },
            motion: link_motion.copied().unwrap_or_else(Isometry3::identity),
            s_mo,
            s_mv: self.opts.moving_std.unwrap_or(3.0 * s_mo),
        };
        let me = self.opts.measurement_std;
        let ws = &mut self.ws;
        let layout = ws.grid.layout(candidates, GRID_CELL * me, 4.0 * me);
        let nc = layout.num_cells();
        let have = !candidates.points.is_empty();
        let grid = &mut ws.grid;
        let (xs, ms, keys, chunk_cells) = (
            &mut self.state.particles,
            &mut self.state.moving,
            &mut ws.keys,
            &mut ws.chunk_cells,
        );
        rayon::join(
            || {
                xs.par_chunks_mut(CHUNK)
                    .zip(ms.par_chunks_mut(CHUNK))
                    .zip(keys.par_chunks_mut(CHUNK))
                    .zip(chunk_cells.par_iter_mut())
                    .enumerate()
                    .with_max_len(1)
                    .for_each(|(c, (((xs, ms), keys), cc))| {
                        move_dispatch(&mv, &layout, c * CHUNK, xs, ms, keys);
                        if have {
                            cc.count(keys, nc);
                        }
                    })
            },
            || grid.bucket(),
        );
        nc
    }
}

/// The motion step's parameters (see [`ParticleFilter::step`]).
struct Motion {
    seed: u64,
    step: u64,
    switch: f64,
    motion: Isometry3<f64>,
    s_mo: f64,
    s_mv: f64,
}

simd_dispatch! {
    ["avx2", "avx512f", "avx512dq", "avx512vl"]
    /// [`move_run`], built for AVX-512 (64-bit multiplies and table
    /// gathers in vector registers) when the CPU has it, else as is.
    fn move_dispatch(
        mv: &Motion,
        grid: &GridLayout,
        base: usize,
        xs: &mut [Vector3<f64>],
        ms: &mut [bool],
        keys: &mut [u32],
    ) = move_run;
}

/// The motion of particles `base..base + xs.len()` (eq. 13, and the
/// moving hypothesis), and their grid cells. Without hypothesis switches,
/// the Gaussian steps of [`NORMAL_LANES`] particles are drawn together
/// ([`SplitMix64::normal3_lanes`]), in blocks of 64 particles; the
/// particles of a block whose draws left the ziggurat's fast path (3.6%)
/// are drawn again alone after it, so that the block's loop calls nothing
/// (a call would spill its registers). Either way each particle gets the
/// bits of its own stream's [`SplitMix64::normal3`].
#[inline(always)]
fn move_run(
    mv: &Motion,
    grid: &GridLayout,
    base: usize,
    xs: &mut [Vector3<f64>],
    ms: &mut [bool],
    keys: &mut [u32],
) {
    let mut j = 0;
    if mv.switch == 0.0 {
        let full = xs.len() / NORMAL_LANES * NORMAL_LANES;
        let mut out = [[0.0; 3]; NORMAL_LANES];
        for b in (0..full).step_by(64) {
            let mut missed = 0u64;
            for j in (b..(b + 64).min(full)).step_by(NORMAL_LANES) {
                let mut gens: [SplitMix64; NORMAL_LANES] =
                    std::array::from_fn(|l| stream(mv.seed, mv.step, (base + j + l) as u64));
                let miss = SplitMix64::normal3_lanes(&mut gens, &mut out);
                for (l, n) in out.iter().enumerate() {
                    let k = j + l;
                    let (x, key) = move_by(mv, grid, &xs[k], ms[k], n);
                    // A select, not a branch: a lane off the fast path
                    // keeps its place for the second pass.
                    xs[k] = if miss >> l & 1 == 0 { x } else { xs[k] };
                    keys[k] = key;
                }
                missed |= (miss as u64) << (j - b);
            }
            while missed != 0 {
                let k = b + missed.trailing_zeros() as usize;
                missed &= missed - 1;
                keys[k] = move_one(mv, grid, base + k, &mut xs[k], &mut ms[k]);
            }
        }
        j = full;
    }
    for k in j..xs.len() {
        keys[k] = move_one(mv, grid, base + k, &mut xs[k], &mut ms[k]);
    }
}

/// Particle `x`'s motion with its Gaussian draws `n`, and its new grid
/// cell, without a hypothesis switch: the link's motion first if it is
/// moving, then the step of its hypothesis' deviation.
#[inline(always)]
fn move_by(
    mv: &Motion,
    grid: &GridLayout,
    x: &Vector3<f64>,
    moving: bool,
    n: &[f64; 3],
) -> (Vector3<f64>, u32) {
    let (x, s) = if moving {
        ((mv.motion * Point3::from(*x)).coords, mv.s_mv)
    } else {
        (*x, mv.s_mo)
    };
    let x = x + Vector3::from(*n) * s;
    (x, grid.key(&x))
}

/// One particle's motion from its own stream: the hypothesis switch (the
/// stream's first draw, with switches), then [`move_by`] with the stream's
/// [`SplitMix64::normal3`]; returns its grid cell. A function, not a closure in
/// [`move_run`]: a closure does not inherit its caller's target features.
#[inline(always)]
fn move_one(mv: &Motion, grid: &GridLayout, i: usize, x: &mut Vector3<f64>, m: &mut bool) -> u32 {
    let mut r = stream(mv.seed, mv.step, i as u64);
    if mv.switch > 0.0 && r.uniform() < mv.switch {
        *m = !*m;
    }
    let key;
    (*x, key) = move_by(mv, grid, x, *m, &r.normal3());
    key
}
