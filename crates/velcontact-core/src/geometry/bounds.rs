//! Interval bounds of `a . V` over blocks of consecutive rows: what lets
//! Algorithm 1 skip whole blocks of samples whose normal velocity is far
//! from zero.

/// Interval bounds of the rows `a` over a block of consecutive face samples
/// (or of the cone rows of consecutive edge and corner samples), for
/// skipping blocks whose `a . V` is far from zero.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Block {
    pub lo: [f64; 6],
    pub hi: [f64; 6],
}

/// Face samples per block of the skipping hierarchy.
pub(crate) const BLOCK: usize = 64;
/// Blocks per superblock (the hierarchy's upper level).
pub(crate) const SUPER: usize = 16;

/// The interval bound `(lo, hi)` of `a . V` over a block, summed in the
/// order of the kernels' dot products (`a_0 V_0 + a_1 V_1 + ...`): rounding
/// is monotone, so it bounds their rounded values too.
#[inline]
pub(crate) fn block_bound(b: &Block, v: &[f64; 6]) -> (f64, f64) {
    let (mut lo, mut hi) = (0.0, 0.0);
    for k in 0..6 {
        let (x, y) = (b.lo[k] * v[k], b.hi[k] * v[k]);
        lo += x.min(y);
        hi += x.max(y);
    }
    (lo, hi)
}

/// Whether the interval bound of `a . V` over a block meets `(-eps, eps)`.
#[inline]
pub(crate) fn block_live(b: &Block, v: &[f64; 6], eps: f64) -> bool {
    let (lo, hi) = block_bound(b, v);
    lo < eps && hi > -eps
}
