//! Every scratch buffer of the particle filter, in one place.
//!
//! [`FilterWorkspace`] and the thread-local scratches below hold nothing
//! from one step to the next that the results depend on: they can be
//! freed at any time (a default workspace) without changing a bit of
//! them, and exist so that a step allocates nothing once the buffers have
//! grown (the `no_alloc` test). The filter's state proper (particles,
//! hypotheses, weights, the likelihood averages) lives in
//! [`FilterState`](super::filter::FilterState).

use std::sync::atomic::{AtomicU32, Ordering::Relaxed};

use nalgebra::Vector3;

use super::chunking::CHUNK;
use super::grid::{CellList, SegmentGrid};

/// The filter's per-step scratch (see the module's docs).
#[derive(Clone, Debug, Default)]
pub(super) struct FilterWorkspace {
    /// The per-step grid of the candidates' segments.
    pub(super) grid: SegmentGrid,
    /// Per chunk of [`CHUNK`] particles: the statistics of its weights.
    pub(super) chunk_stats: Vec<ChunkStats>,
    /// Per chunk: the cumulative normalized weight before it, and the
    /// factor from its weights to normalized ones.
    pub(super) chunk_scale: Vec<(f64, f64)>,
    /// Cumulative segment lengths of the candidate set being drawn on.
    pub(super) scratch_len: Vec<f64>,
    /// The next particles, hypotheses and log-weights (grouped by cell,
    /// or resampled), swapped with the current ones.
    pub(super) scratch_p: Vec<Vector3<f64>>,
    pub(super) scratch_m: Vec<bool>,
    pub(super) scratch_lw: Vec<f64>,
    /// Per particle: its grid cell, then its cell's slot in its chunk's
    /// [`ChunkCells`] (`u32::MAX` outside the grid, both times).
    pub(super) keys: Vec<u32>,
    /// Per place in the grouping by cell: the particle that goes there.
    pub(super) src: Places,
    /// Per fixed chunk of particles, its cells (see [`ChunkCells`]).
    pub(super) chunk_cells: Vec<ChunkCells>,
    /// Per particle, the running sum of its chunk's weights up to it (for
    /// resampling, with [`FilterWorkspace::chunk_scale`]).
    pub(super) cum: Vec<f64>,
    /// Occupied cells: key and the range of their particles after the
    /// grouping.
    pub(super) cells: Vec<(u32, u32, u32)>,
    /// Per grid cell: the grouping that last saw it occupied (an epoch
    /// stamp, so the table need not be cleared), and its slot.
    pub(super) cell_epoch: Vec<u32>,
    pub(super) cell_slot: Vec<u32>,
    pub(super) epoch: u32,
    /// Per-chunk partial sums of the summary (`summary::chunk_moments`).
    pub(super) partials: Vec<[f64; 12]>,
}

impl FilterWorkspace {
    /// A workspace sized for `n` particles.
    pub(super) fn new(n: usize) -> Self {
        let mut ws = Self {
            chunk_stats: Vec::with_capacity(n.div_ceil(CHUNK)),
            chunk_scale: Vec::with_capacity(n.div_ceil(CHUNK)),
            cells: Vec::with_capacity(n + 1),
            partials: Vec::with_capacity(n.div_ceil(CHUNK)),
            ..Self::default()
        };
        ws.prepare(n);
        ws
    }

    /// Sizes the per-particle buffers for `n` particles; a no-op (no
    /// allocation) once they are.
    pub(super) fn prepare(&mut self, n: usize) {
        if self.scratch_p.len() != n {
            self.scratch_p.resize(n, Vector3::zeros());
            self.scratch_m.resize(n, false);
            self.scratch_lw.resize(n, 0.0);
            self.keys.resize(n, 0);
            self.cum.resize(n, 0.0);
            self.src.0.resize_with(n, || AtomicU32::new(0));
        }
        if self.chunk_cells.len() != n.div_ceil(CHUNK) {
            self.chunk_cells
                .resize_with(n.div_ceil(CHUNK), ChunkCells::default);
        }
    }
}

/// One chunk's weights `w_i = exp(lw_i - max)` after a measurement: their
/// largest log-weight `max`, sum and sum of squares, and whether any of its
/// particles was within the cap of the candidates.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct ChunkStats {
    pub(super) max: f64,
    pub(super) sum: f64,
    pub(super) sq: f64,
    pub(super) any: bool,
}

/// Places of the grouping by cell, written in parallel at scattered places
/// (hence atomic; relaxed stores and loads are plain moves).
#[derive(Debug, Default)]
pub(super) struct Places(pub(super) Vec<AtomicU32>);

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

/// Quarters of a chunk counted side by side by `ChunkCells::count_with`
/// (`group.rs`).
pub(super) const QUARTERS: usize = 4;

/// One chunk's grid cells for the grouping by cell (`group.rs`).
#[derive(Clone, Debug)]
pub(super) struct ChunkCells {
    /// Cells in the order first met, with their particle counts.
    pub(super) cells: Vec<(u32, u32)>,
    /// Particles outside the grid.
    pub(super) outside: u32,
    /// Per slot (the cells', then one for the particles outside the grid),
    /// per quarter of the chunk ([`QUARTERS`]): the count of the quarters
    /// before it, then, from the merge, the place in the global order of
    /// its first particle there.
    pub(super) quarter: Vec<[u32; QUARTERS]>,
    /// Per particle of the chunk: its rank among its quarter's particles
    /// of the same slot.
    pub(super) rank: Vec<u32>,
}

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

thread_local! {
    /// Each thread's table from cell key to slot for `ChunkCells::count`
    /// (`u32::MAX` for none), emptied after each chunk: one table that
    /// stays in cache, grown with the grid.
    pub(super) static SLOT_SCRATCH: std::cell::RefCell<Vec<u32>> =
        const { std::cell::RefCell::new(Vec::new()) };

    /// Each thread's candidate list and its scratch (16 KiB), made once
    /// (zeroing them for each run of cells cost a tenth of the
    /// measurement). Borrowed outside the AVX2 kernel: a closure does not
    /// inherit its caller's target features.
    pub(super) static LIST: std::cell::RefCell<Box<CellList>> =
        std::cell::RefCell::new(Box::default());
}
