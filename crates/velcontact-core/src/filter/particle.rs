//! The particle filter.

use nalgebra::{Isometry3, Matrix3, Point3, Vector3};
use std::sync::atomic::{AtomicU32, Ordering::Relaxed};

use rayon::prelude::*;

use super::grid::{CellList, GridLayout, LANES, SegmentGrid};
use crate::rng::{NORMAL_LANES, SplitMix64};
use crate::{Error, Result};

/// Grid cell of the per-step candidate index, in `measurement_std`: the
/// 4-sigma cap, so the segments within the cap of any point of a cell are
/// in the 27 cells around it.
const GRID_CELL: f64 = 4.0;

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

/// Options of a [`ParticleFilter`].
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
    /// row, the filter starts again on the last set. This is what lets it recover when it was started on
    /// candidate sets still carrying the motion from before the impact.
    /// `alpha_fast = 0` turns both off. Defaults 0.001 and 0.1, as in ROS's
    /// `amcl`.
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

/// One step's candidate set in the world frame: points, optionally joined
/// by segments (index pairs) into polylines.
#[derive(Clone, Debug, Default)]
pub struct CandidateSet {
    /// Candidate points (world, m).
    pub points: Vec<Vector3<f64>>,
    /// Index pairs of points joined by the candidate curve.
    pub segments: Vec<[u32; 2]>,
}

impl CandidateSet {
    /// Empties the set, keeping its buffers.
    pub fn clear(&mut self) {
        self.points.clear();
        self.segments.clear();
    }
}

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

/// A particle filter over candidate sets (Sec. VI-B).
#[derive(Clone, Debug)]
pub struct ParticleFilter {
    opts: FilterOptions,
    particles: Vec<Vector3<f64>>,
    moving: Vec<bool>,
    logw: Vec<f64>,
    weights: Vec<f64>,
    step: u64,
    estimate: Option<FilterEstimate>,
    w_slow: f64,
    w_fast: f64,
    misses: u32,
    // Scratch, reused every step.
    grid: SegmentGrid,
    /// Per chunk of [`CHUNK`] particles: the statistics of its weights.
    chunk_stats: Vec<ChunkStats>,
    /// Per chunk: the cumulative normalized weight before it, and the
    /// factor from its weights to normalized ones.
    chunk_scale: Vec<(f64, f64)>,
    scratch_len: Vec<f64>,
    /// The next particles, hypotheses and log-weights (grouped by cell,
    /// or resampled), swapped with the current ones.
    scratch_p: Vec<Vector3<f64>>,
    scratch_m: Vec<bool>,
    scratch_lw: Vec<f64>,
    /// Per particle: its grid cell, then its cell's slot in its chunk's
    /// [`ChunkCells`] (`u32::MAX` outside the grid, both times).
    keys: Vec<u32>,
    /// Per place in the grouping by cell: the particle that goes there.
    src: Places,
    /// Per fixed chunk of particles, its cells (see [`ChunkCells`]).
    chunk_cells: Vec<ChunkCells>,
    /// Per particle, the running sum of its chunk's weights up to it (for
    /// resampling, with [`ParticleFilter::chunk_scale`]).
    cum: Vec<f64>,
    /// Occupied cells: key and the range of their particles after the
    /// grouping.
    cells: Vec<(u32, u32, u32)>,
    /// Per grid cell: the step that last saw it occupied, and its slot.
    cell_epoch: Vec<u32>,
    cell_slot: Vec<u32>,
    epoch: u32,
    /// Per-chunk partial sums of [`chunk_moments`].
    partials: Vec<[f64; 12]>,
}

/// One chunk's weights `w_i = exp(lw_i - max)` after a measurement: their
/// largest log-weight `max`, sum and sum of squares, and whether any of its
/// particles was within the cap of the candidates.
#[derive(Clone, Copy, Debug, Default)]
struct ChunkStats {
    max: f64,
    sum: f64,
    sq: f64,
    any: bool,
}

/// Places of the grouping by cell, written in parallel at scattered places
/// (hence atomic; relaxed stores and loads are plain moves).
#[derive(Debug)]
struct Places(Vec<AtomicU32>);

impl Clone for Places {
    fn clone(&self) -> Self {
        Self(
            self.0
                .iter()
                .map(|a| AtomicU32::new(a.load(Relaxed)))
                .collect(),
        )
    }
}

/// Particles per chunk of every parallel pass. The chunks are fixed, and
/// their partial results are combined in chunk order, so the bits do not
/// depend on the thread count. The passes of a step hand each chunk to
/// rayon as a task of its own (`with_max_len(1)`), not the few runs of
/// chunks its splitting would make: when a thread is held up (this
/// machine's cores are shared), the others take the chunks it has not
/// started, and the step's slow tail shrinks (2-4% of the mean step at
/// 1e4 on two threads, measured in one process alternating both ways).
const CHUNK: usize = 512;

/// One chunk's grid cells for [`ParticleFilter::group_by_cell`].
#[derive(Clone, Debug)]
struct ChunkCells {
    /// Cells in the order first met, with their particle counts.
    cells: Vec<(u32, u32)>,
    /// Particles outside the grid.
    outside: u32,
    /// Per slot (the cells', then one for the particles outside the grid),
    /// per quarter of the chunk ([`QUARTERS`]): the count of the quarters
    /// before it, then, from the merge, the place in the global order of
    /// its first particle there.
    quarter: Vec<[u32; QUARTERS]>,
    /// Per particle of the chunk: its rank among its quarter's particles
    /// of the same slot.
    rank: Vec<u32>,
}

/// Quarters of a chunk counted side by side by [`ChunkCells::count_with`].
const QUARTERS: usize = 4;

impl Default for ChunkCells {
    fn default() -> Self {
        Self {
            cells: Vec::with_capacity(CHUNK),
            outside: 0,
            quarter: Vec::with_capacity(CHUNK + 1),
            rank: vec![0; CHUNK],
        }
    }
}

impl ChunkCells {
    /// Finds the cells of `keys` (below `num_cells`) and their counts, and
    /// replaces each key by its cell's slot (`u32::MAX` stays: outside the
    /// grid).
    fn count(&mut self, keys: &mut [u32], num_cells: usize) {
        SLOT_SCRATCH.with_borrow_mut(|slot| {
            if slot.len() < num_cells {
                slot.resize(num_cells, u32::MAX);
            }
            self.count_with(keys, slot)
        });
    }

    /// [`ChunkCells::count`] with `slot`, each cell's slot in this chunk
    /// (`u32::MAX` for none yet), all `u32::MAX` on entry and on return. A
    /// direct table, not a hash: a key's slot is one load, and no branch
    /// depends on whether a key repeats the last (about one particle in
    /// seven steps into a neighbouring cell each step, in no predictable
    /// order). A new cell is the only branch, taken a few times a chunk.
    ///
    /// Then the counts, and each particle's rank in its slot: particles of
    /// the same cell mostly follow each other (the grouping keeps them
    /// together), so one counter per slot would be a chain of increments of
    /// the same memory, one store-to-load forwarding each. The chunk's four
    /// quarters are counted side by side instead, each with its own
    /// counters, and a particle's place in its cell is its quarter's
    /// offset there plus its rank: the same stable order.
    fn count_with(&mut self, keys: &mut [u32], slot: &mut [u32]) {
        self.cells.clear();
        for key in keys.iter_mut() {
            let k = *key;
            if k == u32::MAX {
                continue;
            }
            let mut s = slot[k as usize];
            if s == u32::MAX {
                s = self.cells.len() as u32;
                slot[k as usize] = s;
                self.cells.push((k, 0));
            }
            *key = s;
        }
        // Empty the table for the next chunk.
        for &(k, _) in &self.cells {
            slot[k as usize] = u32::MAX;
        }
        let out = self.cells.len();
        self.quarter.clear();
        self.quarter.resize(out + 1, [0; QUARTERS]);
        let n = keys.len();
        let ql = n.div_ceil(QUARTERS);
        let (quarter, rank) = (&mut self.quarter, &mut self.rank[..n]);
        for i in 0..ql {
            for q in 0..QUARTERS {
                let at = q * ql + i;
                if at < n {
                    let k = keys[at];
                    let s = if k == u32::MAX { out } else { k as usize };
                    let h = &mut quarter[s][q];
                    rank[at] = *h;
                    *h += 1;
                }
            }
        }
        // Counts, and the quarters' offsets in their slots.
        for (s, qc) in self.quarter.iter_mut().enumerate() {
            let mut acc = 0;
            for c in qc.iter_mut() {
                (*c, acc) = (acc, acc + *c);
            }
            if s < out {
                self.cells[s].1 = acc;
            } else {
                self.outside = acc;
            }
        }
    }
}

thread_local! {
    /// Each thread's table from cell key to slot for [`ChunkCells::count`]
    /// (`u32::MAX` for none), emptied after each chunk: one table that
    /// stays in cache, grown with the grid.
    static SLOT_SCRATCH: std::cell::RefCell<Vec<u32>> = const { std::cell::RefCell::new(Vec::new()) };
}

fn stream(seed: u64, step: u64, i: u64) -> SplitMix64 {
    let mut s = SplitMix64::new(
        seed ^ step.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ i.wrapping_mul(0xD1B5_4A32_D192_ED03),
    );
    s.next_u64();
    s
}

/// The partial sums of the summary over particles `a..a + ws.len()` with
/// normalized weights `scale * ws`, about `x0` (so the second moments do
/// not cancel): `[sum w d (3), sum w d d^T (xx xy xz yy yz zz), sum moving
/// w, best w, best index]` for `d = x - x_0`.
#[inline(always)]
fn chunk_moments(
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

impl ParticleFilter {
    /// A filter with `opts`; call [`ParticleFilter::reset`] before stepping.
    pub fn new(opts: FilterOptions) -> Result<Self> {
        let pos = |what: &str, v: f64| -> Result<()> {
            if v > 0.0 && v.is_finite() {
                Ok(())
            } else {
                Err(Error::InvalidArgument {
                    what: what.into(),
                    expected: "a positive length in m".into(),
                    got: format!("{v}"),
                })
            }
        };
        if opts.num_particles == 0 {
            return Err(Error::InvalidArgument {
                what: "num_particles".into(),
                expected: format!("1 to {}", crate::limits::MAX_PARTICLES),
                got: opts.num_particles.to_string(),
            });
        }
        crate::limits::check(
            crate::limits::particles(&format!("num_particles {}", opts.num_particles)),
            opts.num_particles as f64,
        )?;
        pos("motion_std", opts.motion_std)?;
        pos("measurement_std", opts.measurement_std)?;
        if let Some(m) = opts.moving_std {
            pos("moving_std", m)?;
        }
        for (what, a) in [
            ("alpha_slow", opts.alpha_slow),
            ("alpha_fast", opts.alpha_fast),
        ] {
            if !(0.0..=1.0).contains(&a) {
                return Err(Error::InvalidArgument {
                    what: what.into(),
                    expected: "a rate in [0, 1]".into(),
                    got: format!("{a}"),
                });
            }
        }
        if !(opts.resample_threshold >= 0.0 && opts.resample_threshold <= 1.0) {
            return Err(Error::InvalidArgument {
                what: "resample_threshold".into(),
                expected: "a fraction in [0, 1]".into(),
                got: format!("{}", opts.resample_threshold),
            });
        }
        if let MotionModel::Mixture { switch_prob } = opts.motion_model {
            if !(0.0..=1.0).contains(&switch_prob) {
                return Err(Error::InvalidArgument {
                    what: "switch_prob".into(),
                    expected: "a probability".into(),
                    got: format!("{switch_prob}"),
                });
            }
        }
        let n = opts.num_particles;
        Ok(Self {
            opts,
            particles: vec![Vector3::zeros(); n],
            moving: vec![false; n],
            logw: vec![0.0; n],
            weights: vec![1.0 / n as f64; n],
            step: 0,
            estimate: None,
            w_slow: 0.0,
            w_fast: 0.0,
            misses: 0,
            grid: SegmentGrid::default(),
            chunk_stats: Vec::with_capacity(n.div_ceil(CHUNK)),
            chunk_scale: Vec::with_capacity(n.div_ceil(CHUNK)),
            scratch_len: Vec::new(),
            scratch_p: vec![Vector3::zeros(); n],
            scratch_m: vec![false; n],
            scratch_lw: vec![0.0; n],
            keys: vec![0; n],
            src: Places((0..n).map(|_| AtomicU32::new(0)).collect()),
            chunk_cells: (0..n.div_ceil(CHUNK))
                .map(|_| ChunkCells::default())
                .collect(),
            cum: vec![0.0; n],
            cells: Vec::with_capacity(n + 1),
            cell_epoch: Vec::new(),
            cell_slot: Vec::new(),
            epoch: 0,
            partials: Vec::with_capacity(n.div_ceil(CHUNK)),
        })
    }

    /// The options.
    pub fn options(&self) -> &FilterOptions {
        &self.opts
    }

    /// Particles (world, m). Their order is not kept from step to step:
    /// each step groups them by grid cell, and resampling copies them.
    pub fn particles(&self) -> &[Vector3<f64>] {
        &self.particles
    }

    /// Normalized weights, in the order of [`ParticleFilter::particles`].
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// Whether each particle holds the moving hypothesis, in the order of
    /// [`ParticleFilter::particles`].
    pub fn moving(&self) -> &[bool] {
        &self.moving
    }

    /// The last estimate (`None` before the first reset).
    pub fn estimate(&self) -> Option<&FilterEstimate> {
        self.estimate.as_ref()
    }

    /// Initializes the particles on the first candidate set (the time of
    /// impact): spread evenly by arc length along the set's segments
    /// (stratified), or on its points in turn when it has none. Weights
    /// become uniform.
    pub fn reset(&mut self, candidates: &CandidateSet) -> Result<FilterEstimate> {
        if candidates.points.is_empty() {
            return Err(Error::InvalidArgument {
                what: "points_world".into(),
                expected: "at least one candidate point".into(),
                got: "none".into(),
            });
        }
        check_set(candidates)?;
        self.step = 0;
        self.place_all(candidates, u64::MAX);
        let n = self.opts.num_particles;
        let e = self.summarize(n as f64, 1.0, 0.0);
        self.estimate = Some(e);
        Ok(e)
    }

    /// Places every particle on `candidates` (stratified by arc length) with
    /// uniform weights; `stream_step` keys the random streams.
    fn place_all(&mut self, candidates: &CandidateSet, stream_step: u64) {
        let n = self.opts.num_particles;
        let seed = self.opts.seed;
        let mixture = matches!(self.opts.motion_model, MotionModel::Mixture { .. });
        let moving_all = matches!(self.opts.motion_model, MotionModel::Moving);
        let placer = Placer::new(candidates, &mut self.scratch_len);
        self.particles
            .par_iter_mut()
            .zip(self.moving.par_iter_mut())
            .enumerate()
            .for_each(|(i, (x, m))| {
                let (mut r, mut seg) = (stream(seed, stream_step, i as u64), usize::MAX);
                *x = placer.place_from(i, n, &mut r, &mut seg);
                *m = moving_all || (mixture && i % 2 == 1);
            });
        let lw = -(n as f64).ln();
        self.logw.iter_mut().for_each(|w| *w = lw);
        self.weights.iter_mut().for_each(|w| *w = 1.0 / n as f64);
        // The likelihood averages start from the next measurement.
        self.w_slow = 0.0;
        self.w_fast = 0.0;
        self.misses = 0;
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
    /// in place, without the hand-over to the pool and back (about 10% of a
    /// step of 1e4 particles on two threads here).
    pub fn step(
        &mut self,
        candidates: &CandidateSet,
        link_motion: Option<&Isometry3<f64>>,
    ) -> Result<FilterEstimate> {
        crate::on_pool(|| self.step_in_pool(candidates, link_motion))
    }

    /// [`ParticleFilter::step`] on a thread of the pool that runs it.
    fn step_in_pool(
        &mut self,
        candidates: &CandidateSet,
        link_motion: Option<&Isometry3<f64>>,
    ) -> Result<FilterEstimate> {
        if self.estimate.is_none() {
            return Err(Error::InvalidArgument {
                what: "filter".into(),
                expected: "reset() before step()".into(),
                got: "a filter never reset".into(),
            });
        }
        check_set(candidates)?;
        self.step += 1;
        let (seed, step) = (self.opts.seed, self.step);
        let s_mo = self.opts.motion_std;
        let s_mv = self.opts.moving_std.unwrap_or(3.0 * s_mo);
        let switch = match self.opts.motion_model {
            MotionModel::Mixture { switch_prob } => switch_prob,
            _ => 0.0,
        };
        let motion = link_motion.copied().unwrap_or_else(Isometry3::identity);
        // The grid of cap-sized cells over the candidates' segments: where
        // its cells are first, then the segments into them while the
        // particles move and find their cells (the bucketing is serial, and
        // would otherwise leave the other threads waiting).
        let me = self.opts.measurement_std;
        let cap2 = 16.0 * me * me;
        let layout = self.grid.layout(candidates, GRID_CELL * me, 4.0 * me);
        let nc = layout.num_cells();
        let inv2 = 0.5 / (me * me);
        let have = !candidates.points.is_empty();
        let n_f = self.opts.num_particles as f64;
        // Motion, each particle's grid cell, and each chunk's cells.
        let mv = Motion {
            seed,
            step,
            switch,
            motion,
            s_mo,
            s_mv,
        };
        let grid = &mut self.grid;
        let (xs, ms, keys, chunk_cells) = (
            &mut self.particles,
            &mut self.moving,
            &mut self.keys,
            &mut self.chunk_cells,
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
        // The measurement. With candidates, the particles are grouped by
        // cell (in the order the cells are first met, so the same for any
        // thread count; those outside the grid last) and that order becomes
        // theirs: the grouping then moves few of them from one step to the
        // next, since they move little, and every later pass reads them in
        // place. Each chunk of the grouped particles gathers its particles,
        // builds the candidate list of each cell it holds and measures that
        // cell's particles against it (eq. 14), and updates their
        // log-weights. Then, either way, each chunk's weights
        // `exp(lw - max)` about its own largest log-weight, their sums and
        // running sums ([`ChunkStats`], `cum`).
        self.chunk_stats.clear();
        self.chunk_stats
            .resize(self.particles.len().div_ceil(CHUNK), ChunkStats::default());
        if have {
            self.group_by_cell(nc);
            let inside = self.cells.last().map_or(0, |c| c.2 as usize);
            let grid = &self.grid;
            // All of one length, so that one bounds check covers the
            // three gathers of a particle.
            let xs = &self.particles[..];
            let (ms, lw0) = (&self.moving[..xs.len()], &self.logw[..xs.len()]);
            let (cells, src) = (&self.cells, &self.src.0[..xs.len()]);
            self.scratch_p
                .par_chunks_mut(CHUNK)
                .zip(self.scratch_m.par_chunks_mut(CHUNK))
                .zip(self.scratch_lw.par_chunks_mut(CHUNK))
                .zip(self.weights.par_chunks_mut(CHUNK))
                .zip(self.cum.par_chunks_mut(CHUNK))
                .zip(self.chunk_stats.par_iter_mut())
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
            std::mem::swap(&mut self.particles, &mut self.scratch_p);
            std::mem::swap(&mut self.moving, &mut self.scratch_m);
            std::mem::swap(&mut self.logw, &mut self.scratch_lw);
        } else {
            self.logw
                .par_chunks(CHUNK)
                .zip(self.weights.par_chunks_mut(CHUNK))
                .zip(self.cum.par_chunks_mut(CHUNK))
                .zip(self.chunk_stats.par_iter_mut())
                .for_each(|(((lw, w), cum), st)| {
                    let max = lw.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                    *st = chunk_weights(lw, w, cum, max, false);
                });
        }
        let any_within = self.chunk_stats.iter().any(|s| s.any);
        // Recovery, total: for `RESTART_AFTER` steps in a row no particle
        // was within the gate (4 sigma) of the candidates, so the belief
        // cannot explain the measurements at all (the filter was started on
        // sets still carrying the pre-impact motion, or the contact jumped):
        // start again on this set. A single outlying set is not enough: the
        // capped likelihood leaves the weights unchanged by it.
        const RESTART_AFTER: u32 = 3;
        if have && !any_within {
            self.misses += 1;
        } else if have {
            self.misses = 0;
        }
        if self.misses >= RESTART_AFTER && self.opts.alpha_fast > 0.0 {
            self.misses = 0;
            self.place_all(candidates, step);
            let e = self.summarize(n_f, (-0.5 * cap2 / (me * me)).exp(), 1.0);
            self.estimate = Some(e);
            return Ok(e);
        }
        // Normalize, from the chunks' statistics in chunk order: with `M`
        // the largest log-weight, chunk `c`'s weights times
        // `exp(max_c - M) / S` are the normalized ones, where `S` is the sum
        // over the chunks of `sum_c exp(max_c - M)` (`sum_c` the chunk's
        // sum); the log-weights are normalized by `M + ln S`, and
        // `ESS = 1 / sum w^2 = S^2 / sum_c sq_c exp(2 (max_c - M))`.
        let stats = &self.chunk_stats;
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
        self.chunk_scale.clear();
        for st in stats {
            let scale = (st.max - mx).exp() / sum;
            self.chunk_scale.push((off, scale));
            off += st.sum * scale;
        }
        // The log-weights were normalized before the step, so `shift` is the
        // log of the predictive likelihood of this measurement.
        let likelihood = if have { shift.exp() } else { 1.0 };
        let mut inject = 0.0;
        if have && self.opts.alpha_fast > 0.0 {
            if self.w_slow == 0.0 {
                self.w_slow = likelihood;
                self.w_fast = likelihood;
            }
            self.w_slow += self.opts.alpha_slow * (likelihood - self.w_slow);
            self.w_fast += self.opts.alpha_fast * (likelihood - self.w_fast);
            inject = (1.0 - self.w_fast / self.w_slow).max(0.0);
        }
        let n = self.opts.num_particles;
        let fresh = ((inject * n as f64).round() as usize).min(n);
        let x0 = self.particles[0];
        let resample = fresh > 0 || ess < self.opts.resample_threshold * n as f64;
        if resample {
            self.resample(candidates, fresh, x0);
        } else {
            // Normalized weights and log-weights, and the summary's partial
            // sums, in one pass.
            let (xs, mv, scales) = (&self.particles, &self.moving, &self.chunk_scale);
            let parts = &mut self.partials;
            parts.clear();
            parts.resize(xs.len().div_ceil(CHUNK), [0.0; 12]);
            self.weights
                .par_chunks_mut(CHUNK)
                .zip(self.logw.par_chunks_mut(CHUNK))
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
        let e = self.summary(x0, ess, likelihood, fresh as f64 / n as f64);
        if resample {
            std::mem::swap(&mut self.particles, &mut self.scratch_p);
            std::mem::swap(&mut self.moving, &mut self.scratch_m);
        }
        self.estimate = Some(e);
        Ok(e)
    }

    /// Groups the particles by grid cell, from `keys`: `src` holds, for
    /// each place of the grouping, the particle that goes there, and
    /// `cells` each occupied cell's key and range. A counting sort, stable,
    /// with the cells in the order they are first met; those outside the
    /// grid last. In parallel over fixed chunks of particles, so the result
    /// does not depend on the thread count: each chunk has found its cells
    /// and counts in the motion pass ([`ChunkCells::count`]); here the
    /// chunks' cells are merged in chunk order into the global cells, with
    /// each chunk's place in each of them (serial, over cells, not
    /// particles), then each chunk writes its particles' places (in
    /// parallel). No serial pass reads a per-particle array that the other
    /// cores wrote.
    fn group_by_cell(&mut self, nc: usize) {
        if self.cell_epoch.len() < nc {
            self.cell_epoch.resize(nc, 0);
            self.cell_slot.resize(nc, 0);
        }
        self.epoch = self.epoch.wrapping_add(1);
        if self.epoch == 0 {
            self.cell_epoch.iter_mut().for_each(|e| *e = 0);
            self.epoch = 1;
        }
        let e = self.epoch;
        // The global cells in the order first met, their ranges, and each
        // chunk's place in each of its cells, per quarter.
        self.cells.clear();
        for cc in &self.chunk_cells {
            for &(key, count) in &cc.cells {
                let k = key as usize;
                if self.cell_epoch[k] != e {
                    self.cell_epoch[k] = e;
                    self.cell_slot[k] = self.cells.len() as u32;
                    self.cells.push((key, 0, 0));
                }
                self.cells[self.cell_slot[k] as usize].2 += count;
            }
        }
        let mut acc = 0u32;
        for c in self.cells.iter_mut() {
            c.1 = acc;
            acc += c.2;
            c.2 = c.1;
        }
        let mut out = acc;
        for cc in self.chunk_cells.iter_mut() {
            for (&(key, count), q) in cc.cells.iter().zip(cc.quarter.iter_mut()) {
                let c = &mut self.cells[self.cell_slot[key as usize] as usize];
                q.iter_mut().for_each(|o| *o += c.2);
                c.2 += count;
            }
            if let Some(q) = cc.quarter.last_mut() {
                q.iter_mut().for_each(|o| *o += out);
            }
            out += cc.outside;
        }
        // Each particle's place: its slot's place in its quarter, plus its
        // rank there.
        let src = &self.src.0;
        self.keys
            .par_chunks(CHUNK)
            .zip(self.chunk_cells.par_iter())
            .enumerate()
            .with_max_len(1)
            .for_each(|(c, (keys, cc))| {
                let (out, ql) = (cc.cells.len(), keys.len().div_ceil(QUARTERS));
                for (q, (keys, rank)) in keys.chunks(ql).zip(cc.rank.chunks(ql)).enumerate() {
                    let i0 = c * CHUNK + q * ql;
                    for (i, (&slot, &r)) in (i0..).zip(keys.iter().zip(rank)) {
                        let s = if slot == u32::MAX { out } else { slot as usize };
                        src[(cc.quarter[s][q] + r) as usize].store(i as u32, Relaxed);
                    }
                }
            });
    }

    /// Systematic resampling into `scratch_p` and `scratch_m` (the caller
    /// swaps them in): one uniform offset, evenly spaced pointers into the
    /// cumulative weights (unbiased, low variance), for all but the last
    /// `fresh` particles, which are drawn from `candidates` as at a reset.
    /// The weights are those of the measurement, per chunk
    /// ([`ParticleFilter::chunk_scale`]); the summary's partial sums are
    /// taken from them in the same pass.
    fn resample(&mut self, candidates: &CandidateSet, fresh: usize, x0: Vector3<f64>) {
        let n = self.opts.num_particles;
        let mut r = stream(self.opts.seed, self.step, u64::MAX - 1);
        let u0 = r.uniform();
        let kept = n - fresh;
        // One parallel pass over fixed chunks of the new particles: a chunk
        // of kept ones finds its first source by bisection and walks on
        // from there, copying as it goes (the serial walk's sources); the
        // fresh ones are drawn from the candidates; and the weights become
        // uniform, once the chunk's own old weights are summarized.
        let (cum, scales) = (&self.cum[..], &self.chunk_scale[..]);
        // The cumulative normalized weight to particle `j`, nondecreasing
        // in `j` (within a chunk, a constant plus a constant times a
        // running sum; across, each chunk starts from the last one's end).
        let cum_at = |j: usize| {
            let (off, scale) = scales[j / CHUNK];
            off + scale * cum[j]
        };
        let (seed, step) = (self.opts.seed, self.step);
        let mixture = matches!(self.opts.motion_model, MotionModel::Mixture { .. });
        let moving_all = matches!(self.opts.motion_model, MotionModel::Moving);
        let placer = (fresh > 0).then(|| Placer::new(candidates, &mut self.scratch_len));
        let (particles, moving) = (&self.particles, &self.moving);
        let (lw, w) = (-(n as f64).ln(), 1.0 / n as f64);
        let parts = &mut self.partials;
        parts.clear();
        parts.resize(n.div_ceil(CHUNK), [0.0; 12]);
        self.scratch_p
            .par_chunks_mut(CHUNK)
            .zip(self.scratch_m.par_chunks_mut(CHUNK))
            .zip(self.logw.par_chunks_mut(CHUNK))
            .zip(self.weights.par_chunks_mut(CHUNK))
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

    /// Mean, covariance, mode and moving weight of the cloud, in parallel
    /// over fixed chunks whose partial sums are added in chunk order (the
    /// same bits for any thread count).
    fn summarize(&mut self, ess: f64, likelihood: f64, injected: f64) -> FilterEstimate {
        let (xs, ws, mv) = (&self.particles, &self.weights, &self.moving);
        let x0 = xs[0];
        let parts = &mut self.partials;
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
    fn summary(
        &self,
        x0: Vector3<f64>,
        ess: f64,
        likelihood: f64,
        injected: f64,
    ) -> FilterEstimate {
        let parts = &self.partials;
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
            mode: self.particles[best],
            ess,
            converged: largest < tol,
            moving_fraction: moving,
            likelihood,
            injected,
        }
    }

    /// Moves every particle to `f(particle)`, in parallel: for instance onto
    /// the link's surface, where the contact is
    /// ([`crate::geometry::SurfaceProjector`], mapped through the link's
    /// pose). Weights are kept; the estimate is updated.
    pub fn project_particles(&mut self, f: impl Fn(&Vector3<f64>) -> Vector3<f64> + Sync) {
        self.particles.par_iter_mut().for_each(|x| *x = f(x));
        if let Some(e) = self.estimate {
            let e = self.summarize(e.ess, e.likelihood, e.injected);
            self.estimate = Some(e);
        }
    }

    /// Separate modes of the particle cloud (several contacts on one link):
    /// the peaks of its weight density under a flat kernel of `radius` (m),
    /// found by mean shift, each particle joining the nearest peak within
    /// `radius`. Returns `(centre, weight)` for modes above `min_weight`,
    /// heaviest first; the centre is the weighted mean of its particles.
    ///
    /// Particles are tried as seeds by weight (ties by index), skipping any
    /// within `radius` of an earlier seed or of a found peak; each seed
    /// climbs to a peak (`c <- ` the weighted mean of the particles within
    /// `radius` of `c`, until it moves less than `radius / 100`, at most
    /// 50 times), which is new unless within `radius` of a found one.
    /// Climbing makes the modes independent of the particles' order: a
    /// cluster is found whole from a seed on its edge, where taking the
    /// seed as the centre would split it. Each climbing step looks only at
    /// the particles within `radius` of `c` along the axis of the cloud's
    /// largest extent (sorted along it once).
    ///
    /// A `radius` that is not a positive length gives no modes.
    pub fn modes(&self, radius: f64, min_weight: f64) -> Vec<(Vector3<f64>, f64)> {
        if !(radius > 0.0 && radius.is_finite()) {
            return Vec::new();
        }
        let (xs, ws) = (&self.particles, &self.weights);
        let r2 = radius * radius;
        // Sorts by an order-preserving integer key of an `f64`, then index.
        let sorted = |key: &dyn Fn(usize) -> f64| {
            let mut v: Vec<(u64, u32)> = (0..xs.len())
                .map(|i| {
                    let b = key(i).to_bits();
                    let k = if b >> 63 == 1 { !b } else { b | 1 << 63 };
                    (k, i as u32)
                })
                .collect();
            v.sort_unstable();
            v
        };
        let order = sorted(&|i| -ws[i]);
        let (lo, hi) = xs.iter().fold(
            (
                Vector3::repeat(f64::INFINITY),
                Vector3::repeat(f64::NEG_INFINITY),
            ),
            |(lo, hi), x| (lo.inf(x), hi.sup(x)),
        );
        let ax = (hi - lo).imax();
        let band: Vec<(f64, u32)> = sorted(&|i| xs[i][ax])
            .into_iter()
            .map(|(_, i)| (xs[i as usize][ax], i))
            .collect();
        // Calls `f(i)` for the particles within `radius` of `c`.
        let within = |c: &Vector3<f64>, f: &mut dyn FnMut(usize)| {
            let from = band.partition_point(|b| b.0 < c[ax] - radius);
            for &(v, i) in &band[from..] {
                if v > c[ax] + radius {
                    break;
                }
                if (xs[i as usize] - c).norm_squared() <= r2 {
                    f(i as usize);
                }
            }
        };
        // Particles within `radius` of a seed or a peak: no more seeds.
        let mut covered = vec![false; xs.len()];
        let mut peaks: Vec<Vector3<f64>> = Vec::new();
        for i in order.into_iter().map(|(_, i)| i as usize) {
            if ws[i] <= 0.0 || covered[i] {
                continue;
            }
            let mut c = xs[i];
            within(&c, &mut |j| covered[j] = true);
            for _ in 0..50 {
                let (mut s, mut w) = (Vector3::zeros(), 0.0);
                within(&c, &mut |j| {
                    s += xs[j] * ws[j];
                    w += ws[j];
                });
                if w <= 0.0 {
                    break;
                }
                let next = s / w;
                let step2 = (next - c).norm_squared();
                c = next;
                if step2 <= 1e-4 * r2 {
                    break;
                }
            }
            if !peaks.iter().any(|p| (p - c).norm_squared() <= r2) {
                within(&c, &mut |j| covered[j] = true);
                peaks.push(c);
            }
        }
        // Each particle to its nearest peak within `radius`.
        let mut nearest = vec![(f64::INFINITY, usize::MAX); xs.len()];
        for (k, p) in peaks.iter().enumerate() {
            within(p, &mut |j| {
                let d2 = (xs[j] - p).norm_squared();
                if d2 < nearest[j].0 {
                    nearest[j] = (d2, k);
                }
            });
        }
        let mut sums = vec![(Vector3::zeros(), 0.0); peaks.len()];
        for ((x, &w), &(_, k)) in xs.iter().zip(ws).zip(&nearest) {
            if k != usize::MAX {
                sums[k].0 += x * w;
                sums[k].1 += w;
            }
        }
        let mut out: Vec<(Vector3<f64>, f64)> = sums
            .into_iter()
            .filter(|m| m.1 > 0.0 && m.1 >= min_weight)
            .map(|m| (m.0 / m.1, m.1))
            .collect();
        out.sort_by(|a, b| b.1.total_cmp(&a.1));
        out
    }
}

/// `exp(x)` for `x <= 0`, within 3e-16 relative of the true value, as
/// plain arithmetic that vectorizes (the libm call does not), and 0 below
/// -708 (where `exp` nears the smallest normal number). Cody-Waite range
/// reduction `x = k ln 2 + r`, `|r| <= ln 2 / 2`, with `k` rounded through
/// the `1.5 * 2^52` shifter (whose low bits then hold `k`), the Taylor
/// polynomial of degree 13 for `e^r`, and `2^k` built from its bits. No
/// fused multiply-add, so every build gives the same bits.
#[inline(always)]
fn exp_neg(x: f64) -> f64 {
    const SHIFT: f64 = 6_755_399_441_055_744.0;
    // ln 2 split as in fdlibm: the high part has 32 trailing zero bits,
    // so `k * LN2_HI` is exact for the `k` here.
    const LN2_HI: f64 = f64::from_bits(0x3FE6_2E42_FEE0_0000);
    const LN2_LO: f64 = f64::from_bits(0x3DEA_39EF_3579_3C76);
    let xc = x.max(-708.0);
    let t = xc * std::f64::consts::LOG2_E + SHIFT;
    let kf = t - SHIFT;
    let k = (t.to_bits() as i64).wrapping_sub(SHIFT.to_bits() as i64);
    let r = (xc - kf * LN2_HI) - kf * LN2_LO;
    // 1/13!, ..., 1/2!, then 1 + r (1 + r (1/2 + ...)).
    const C: [f64; 12] = [
        1.0 / 6_227_020_800.0,
        1.0 / 479_001_600.0,
        1.0 / 39_916_800.0,
        1.0 / 3_628_800.0,
        1.0 / 362_880.0,
        1.0 / 40_320.0,
        1.0 / 5_040.0,
        1.0 / 720.0,
        1.0 / 120.0,
        1.0 / 24.0,
        1.0 / 6.0,
        0.5,
    ];
    let mut p = C[0];
    for c in &C[1..] {
        p = p * r + c;
    }
    let p = (p * r + 1.0) * r + 1.0;
    let scale = f64::from_bits((k.wrapping_add(1023) as u64) << 52);
    if x < -708.0 { 0.0 } else { p * scale }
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

thread_local! {
    /// Each thread's candidate list and its scratch (16 KiB), made once
    /// (zeroing them for each run of cells cost a tenth of the
    /// measurement). Borrowed outside the AVX2 kernel: a closure does not
    /// inherit its caller's target features.
    static LIST: std::cell::RefCell<Box<CellList>> = std::cell::RefCell::new(Box::default());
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

fn check_set(c: &CandidateSet) -> Result<()> {
    crate::error::check_finite_points("candidates_world", c.points.iter().map(|p| p.as_slice()))?;
    let n = c.points.len() as u32;
    if let Some((i, s)) = c
        .segments
        .iter()
        .enumerate()
        .find(|(_, s)| s[0] >= n || s[1] >= n)
    {
        return Err(Error::InvalidArgument {
            what: format!("segments[{i}]"),
            expected: format!("point indices below {n}"),
            got: format!("{s:?}"),
        });
    }
    Ok(())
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

/// Draws points on a candidate set evenly by arc length along its segments
/// (stratified: the `i`-th of `m` draws falls in the `i`-th of `m` equal
/// stretches), or on its points in turn when it has no segments.
struct Placer<'a> {
    set: &'a CandidateSet,
    cum: &'a [f64],
    total: f64,
}

impl<'a> Placer<'a> {
    fn new(set: &'a CandidateSet, cum: &'a mut Vec<f64>) -> Self {
        cum.clear();
        let mut total = 0.0;
        for sg in &set.segments {
            total += (set.points[sg[1] as usize] - set.points[sg[0] as usize]).norm();
            cum.push(total);
        }
        Self { set, cum, total }
    }

    /// The `i`-th of `m` draws. Its segment is found by bisection when
    /// `seg` is `usize::MAX`, else by walking on from `seg` (a segment at
    /// or before it: draws in increasing `i` walk on from the last one's);
    /// `seg` is left at it.
    fn place_from(&self, i: usize, m: usize, r: &mut SplitMix64, seg: &mut usize) -> Vector3<f64> {
        let (pts, segs) = (&self.set.points, &self.set.segments);
        if segs.is_empty() || self.total <= 0.0 {
            return pts[i % pts.len()];
        }
        let u = (i as f64 + r.uniform()) / m as f64 * self.total;
        // The first segment whose cumulative length reaches `u`, as a
        // bisection would find it.
        let k = if *seg == usize::MAX {
            self.cum.partition_point(|&c| c < u).min(segs.len() - 1)
        } else {
            let mut k = (*seg).min(segs.len() - 1);
            while k + 1 < segs.len() && self.cum[k] < u {
                k += 1;
            }
            k
        };
        *seg = k;
        let start = if k == 0 { 0.0 } else { self.cum[k - 1] };
        let len = self.cum[k] - start;
        let (a, b) = (pts[segs[k][0] as usize], pts[segs[k][1] as usize]);
        a + (b - a)
            * if len > 0.0 {
                ((u - start) / len).clamp(0.0, 1.0)
            } else {
                0.5
            }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_neg_is_exp() {
        let mut r = SplitMix64::new(9);
        let mut worst = 0.0f64;
        for k in 0..200_000 {
            // Uniform in [-708, 0], and near 0 and the halfway points of
            // the range reduction.
            let x = match k % 3 {
                0 => -708.0 * r.uniform(),
                1 => -1e-3 * r.uniform(),
                _ => -(0.5 + (k % 1000) as f64) * std::f64::consts::LN_2 + 1e-12 * r.uniform(),
            };
            let (got, want) = (exp_neg(x), x.exp());
            worst = worst.max((got - want).abs() / want);
        }
        assert!(worst < 4e-16, "worst relative error {worst:e}");
        assert_eq!(exp_neg(0.0), 1.0);
        assert_eq!(exp_neg(-708.5), 0.0);
        assert_eq!(exp_neg(-1e300), 0.0);
        assert!(exp_neg(-708.0) > 0.0);
    }

    #[test]
    fn modes_do_not_depend_on_the_particles_order() {
        // Two clusters with equal weights (as after resampling), 600
        // particles of 1.5 mm spread about `a` and 400 about `b`, 40 mm
        // away. Taking the first particle met as a mode's centre splits a
        // cluster when that particle is on its edge; here it is 4 mm out.
        let (a, b) = (
            Vector3::new(0.01, 0.02, 0.03),
            Vector3::new(0.05, 0.02, 0.03),
        );
        let mut r = SplitMix64::new(3);
        let mut xs: Vec<Vector3<f64>> = (0..1000)
            .map(|i| (if i < 600 { a } else { b }) + Vector3::from(r.normal3()) * 1.5e-3)
            .collect();
        xs[0] = a + Vector3::new(4e-3, 0.0, 0.0);
        let mut f = ParticleFilter::new(FilterOptions {
            num_particles: 1000,
            ..Default::default()
        })
        .unwrap();
        for order in 0..4 {
            if order > 0 {
                // A shuffle (Fisher-Yates), the edge particle kept first.
                for i in (2..xs.len()).rev() {
                    let j = 1 + (r.next_u64() % i as u64) as usize;
                    xs.swap(i, j);
                }
            }
            f.particles.copy_from_slice(&xs);
            let m = f.modes(5e-3, 0.01);
            assert_eq!(m.len(), 2, "order {order}: {m:?}");
            assert!((m[0].0 - a).norm() < 3e-4, "order {order}: {m:?}");
            assert!((m[1].0 - b).norm() < 3e-4, "order {order}: {m:?}");
            assert!((m[0].1 - 0.6).abs() < 0.01, "order {order}: {m:?}");
        }
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(f.modes(bad, 0.0).is_empty(), "radius {bad}");
        }
    }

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
