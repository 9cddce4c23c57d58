//! The grouping of the particles by grid cell: each chunk finds its cells
//! during the motion pass ([`ChunkCells::count`]), then the chunks' cells
//! are merged in chunk order and every particle gets its place
//! ([`FilterWorkspace::group_by_cell`]). The measurement then reads each
//! cell's particles together, and the order carries over to the next
//! step, where it moves few of them.

use std::sync::atomic::Ordering::Relaxed;

use rayon::prelude::*;

use super::chunking::CHUNK;
use super::workspace::{ChunkCells, FilterWorkspace, QUARTERS, SLOT_SCRATCH};

impl ChunkCells {
    /// Finds the cells of `keys` (below `num_cells`) and their counts, and
    /// replaces each key by its cell's slot (`u32::MAX` stays: outside the
    /// grid).
    pub(super) fn count(&mut self, keys: &mut [u32], num_cells: usize) {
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

impl FilterWorkspace {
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
    pub(super) fn group_by_cell(&mut self, nc: usize) {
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
}
