//! The two-level interval bounds over a surface's face rows: blocks of
//! [`BLOCK`] consecutive face samples and superblocks of [`SUPER`] blocks,
//! which let Algorithm 1 skip whole runs of samples whose normal velocity
//! `a . V` is far from zero.

use super::bounds::{BLOCK, Block, SUPER, block_live};

// A superblock's live blocks are bits of a `u32`.
const _: () = assert!(SUPER <= 32);

/// Bounds of the face rows `a = [n; c x n]`, block by block and superblock
/// by superblock. Invariant: block `b` bounds face samples
/// `b * BLOCK..min((b + 1) * BLOCK, num_faces)`, and superblock `s` bounds
/// blocks `s * SUPER..`; rebuilt whenever the rows change.
#[derive(Clone, Debug, Default)]
pub(crate) struct FaceBlocks {
    blocks: Vec<Block>,
    superblocks: Vec<Block>,
    /// `blocks` one array per bound (`lo` of component `k` at `k`, `hi` at
    /// `6 + k`), for testing a superblock's blocks in one vectorized pass.
    cols: [Vec<f64>; 12],
    num_faces: usize,
}

impl FaceBlocks {
    /// The bounds of the first `num_faces` entries of `rows`.
    pub(crate) fn build(rows: &[Vec<f64>; 6], num_faces: usize) -> Self {
        let mut blocks = Vec::with_capacity(num_faces.div_ceil(BLOCK));
        for start in (0..num_faces).step_by(BLOCK) {
            let end = (start + BLOCK).min(num_faces);
            let mut b = Block {
                lo: [f64::INFINITY; 6],
                hi: [f64::NEG_INFINITY; 6],
            };
            for k in 0..6 {
                for &v in &rows[k][start..end] {
                    b.lo[k] = b.lo[k].min(v);
                    b.hi[k] = b.hi[k].max(v);
                }
            }
            blocks.push(b);
        }
        let mut cols: [Vec<f64>; 12] = Default::default();
        for k in 0..6 {
            cols[k] = blocks.iter().map(|b| b.lo[k]).collect();
            cols[6 + k] = blocks.iter().map(|b| b.hi[k]).collect();
        }
        let superblocks = blocks
            .chunks(SUPER)
            .map(|c| {
                let mut u = Block {
                    lo: [f64::INFINITY; 6],
                    hi: [f64::NEG_INFINITY; 6],
                };
                for b in c {
                    for k in 0..6 {
                        u.lo[k] = u.lo[k].min(b.lo[k]);
                        u.hi[k] = u.hi[k].max(b.hi[k]);
                    }
                }
                u
            })
            .collect();
        Self {
            blocks,
            superblocks,
            cols,
            num_faces,
        }
    }

    /// The blocks' bounds, in sample order.
    pub(crate) fn blocks(&self) -> &[Block] {
        &self.blocks
    }

    /// The face samples `start..end` that block `bi` bounds.
    #[inline(always)]
    pub(crate) fn samples(&self, bi: usize) -> (usize, usize) {
        (bi * BLOCK, ((bi + 1) * BLOCK).min(self.num_faces))
    }

    /// The ranges `start..end` of the blocks whose bounds of `a . V` reach
    /// into `(-eps, eps)`, skipping superblocks first. An iterator rather
    /// than a callback, so that the caller's kernel stays in the caller and
    /// is built with its target features; it inlines, so the test of a
    /// superblock's blocks is built with them too.
    #[inline(always)]
    pub(crate) fn live(&self, va: &[f64; 6], eps: f64) -> LiveBlocks<'_> {
        LiveBlocks {
            b: self,
            va: *va,
            eps,
            next_super: 0,
            first: 0,
            mask: 0,
        }
    }
}

/// The live blocks of face samples, superblock by superblock (see
/// [`FaceBlocks::live`]).
pub(crate) struct LiveBlocks<'a> {
    b: &'a FaceBlocks,
    va: [f64; 6],
    eps: f64,
    next_super: usize,
    /// The first block of the current superblock, and its live blocks as
    /// bits.
    first: usize,
    mask: u32,
}

impl LiveBlocks<'_> {
    /// The live blocks among `b0..b1` (at most [`SUPER`]) as bits: the
    /// bounds of [`super::bounds::block_bound`], summed in its order, over
    /// the blocks' columns in a loop free of branches that the compiler
    /// vectorizes.
    #[inline(always)]
    fn mask(&self, b0: usize, b1: usize) -> u32 {
        let c = &self.b.cols;
        let (v, eps) = (&self.va, self.eps);
        let mut mask = 0u32;
        for j in b0..b1 {
            let (mut lo, mut hi) = (0.0, 0.0);
            for k in 0..6 {
                let (x, y) = (c[k][j] * v[k], c[6 + k][j] * v[k]);
                lo += if x < y { x } else { y };
                hi += if x < y { y } else { x };
            }
            mask |= u32::from((lo < eps) & (hi > -eps)) << (j - b0);
        }
        mask
    }
}

impl Iterator for LiveBlocks<'_> {
    type Item = (usize, usize);

    #[inline(always)]
    fn next(&mut self) -> Option<(usize, usize)> {
        while self.mask == 0 {
            let si = self.next_super;
            if si >= self.b.superblocks.len() {
                return None;
            }
            self.next_super += 1;
            if block_live(&self.b.superblocks[si], &self.va, self.eps) {
                self.first = si * SUPER;
                let end = (self.first + SUPER).min(self.b.blocks.len());
                self.mask = self.mask(self.first, end);
            }
        }
        let bi = self.first + self.mask.trailing_zeros() as usize;
        self.mask &= self.mask - 1;
        Some(self.b.samples(bi))
    }
}
