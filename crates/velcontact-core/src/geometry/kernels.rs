//! The row kernels of Algorithm 1: `c_n = a . V` over the column-stored
//! rows of a [`Surface`] (faces, cone rows, pieces), counted, masked or
//! appended as hits. Shared by the candidate scan (`localize/velocity.rs`)
//! and the exact zero sets (`localize/zero_set.rs`), so both sum every
//! `c_n` in the same order and agree to the bit. Each kernel is a loop
//! free of branches that the compiler vectorizes, built again for AVX2
//! where the CPU has it (`simd_dispatch!`), without fused multiply-adds.

use super::Surface;
use super::surface_internals::BLOCK;

// The dot product `a_i . V` is written out in each of the three kernels
// (`accept_face`, `count_range`, `mask_block`) on purpose: with separate
// slice bindings LLVM drops the bounds checks and vectorizes; a shared
// helper over an array of slices measured 10-15% slower at 1e5 samples.
#[inline]
pub(crate) fn count_range(r: &[Vec<f64>; 6], va: &[f64; 6], a: usize, e: usize, eps: f64) -> usize {
    let (r0, r1, r2, r3, r4, r5) = (
        &r[0][a..e],
        &r[1][a..e],
        &r[2][a..e],
        &r[3][a..e],
        &r[4][a..e],
        &r[5][a..e],
    );
    let mut n = 0;
    for i in 0..r0.len() {
        let c = r0[i] * va[0]
            + r1[i] * va[1]
            + r2[i] * va[2]
            + r3[i] * va[3]
            + r4[i] * va[4]
            + r5[i] * va[5];
        n += usize::from(c.abs() < eps);
    }
    n
}

avx2_dispatch! {
    /// Algorithm 1's scan of the face samples without a gate: appends every
    /// face sample with `|a . V| < eps` (and its `c_n`) to `indices` and
    /// `normal_velocity`, skipping the blocks whose bounds exclude it.
    pub(crate) fn scan_faces(
        s: &Surface,
        va: &[f64; 6],
        eps: f64,
        hierarchy: bool,
        indices: &mut Vec<u32>,
        normal_velocity: &mut Vec<f64>,
    ) = scan_faces_impl;
}

#[inline(always)]
fn scan_faces_impl(
    s: &Surface,
    va: &[f64; 6],
    eps: f64,
    hierarchy: bool,
    indices: &mut Vec<u32>,
    normal_velocity: &mut Vec<f64>,
) {
    let nf = s.num_faces;
    if !hierarchy {
        for a in (0..nf).step_by(BLOCK) {
            scan_block(
                &s.rows,
                va,
                eps,
                a,
                (a + BLOCK).min(nf),
                indices,
                normal_velocity,
            );
        }
        return;
    }
    for (a, e) in s.live_blocks(va, eps) {
        scan_block(&s.rows, va, eps, a, e, indices, normal_velocity);
    }
}

/// The face samples `a..e` (at most one block) with `|a . V| < eps`:
/// `c_n` of the whole block first, in a loop free of branches that the
/// compiler vectorizes, then the few hits.
#[inline(always)]
fn scan_block(
    rows: &[Vec<f64>; 6],
    va: &[f64; 6],
    eps: f64,
    a: usize,
    e: usize,
    indices: &mut Vec<u32>,
    normal_velocity: &mut Vec<f64>,
) {
    let mut c = [0.0f64; BLOCK];
    let c = &mut c[..e - a];
    let r = |k: usize| &rows[k][a..e];
    let (r0, r1, r2, r3, r4, r5) = (r(0), r(1), r(2), r(3), r(4), r(5));
    for (j, c) in c.iter_mut().enumerate() {
        *c = dot6([r0[j], r1[j], r2[j], r3[j], r4[j], r5[j]], va);
    }
    // The hits as a bit mask (a compare and a movemask per vector), then
    // one iteration per hit rather than a branch per sample.
    let mut mask = 0u64;
    for (j, &cj) in c.iter().enumerate() {
        mask |= u64::from(cj.abs() < eps) << j;
    }
    append_hits(indices, normal_velocity, mask, |j| ((a + j) as u32, c[j]));
}

/// Appends the hits of `mask` (bit `j` set: the `j`-th sample of a chunk)
/// to `indices` and `normal_velocity`, `hit(j)` giving each one's
/// index and `c_n`. Through `extend` over a counted range, so each vector
/// is grown once and its length kept in a register (pushes one by one
/// stored and reloaded the length at every hit; copies through a buffer
/// called `memcpy`).
#[inline(always)]
pub(crate) fn append_hits(
    indices: &mut Vec<u32>,
    normal_velocity: &mut Vec<f64>,
    mask: u64,
    hit: impl Fn(usize) -> (u32, f64),
) {
    let n = mask.count_ones() as usize;
    let bits = move || {
        let mut m = mask;
        (0..n).map(move |_| {
            let j = m.trailing_zeros() as usize;
            m &= m - 1;
            j
        })
    };
    indices.extend(bits().map(|j| hit(j).0));
    normal_velocity.extend(bits().map(|j| hit(j).1));
}

avx2_dispatch! {
    /// Algorithm 1's test of the cone samples `j0..j1` (at most 64, indices
    /// among the cone samples) without a gate: the range `lo[j - j0]`,
    /// `hi[j - j0]` of `c_n = a . V` over each one's cone of rows, and the
    /// mask of those whose range meets `[-eps, eps]` (bit `j - j0`). Each
    /// `c_n` is summed in the order of [`dot_cols`], so the hits are those
    /// of the row-by-row test.
    pub(crate) fn cone_chunk(
        s: &Surface,
        va: &[f64; 6],
        eps: f64,
        j0: usize,
        j1: usize,
        lo: &mut [f64; 64],
        hi: &mut [f64; 64],
    ) -> u64 = cone_chunk_impl;
}

#[inline(always)]
fn cone_chunk_impl(
    s: &Surface,
    va: &[f64; 6],
    eps: f64,
    j0: usize,
    j1: usize,
    lo: &mut [f64; 64],
    hi: &mut [f64; 64],
) -> u64 {
    let n = j1 - j0;
    let p = |k: usize| &s.cones.pair[k][j0..j1];
    let (x0, x1, x2, x3, x4, x5) = (p(0), p(1), p(2), p(3), p(4), p(5));
    let (y0, y1, y2, y3, y4, y5) = (p(6), p(7), p(8), p(9), p(10), p(11));
    let (l, h) = (&mut lo[..n], &mut hi[..n]);
    // Every cone's first two rows, in a loop free of branches that the
    // compiler vectorizes.
    for j in 0..n {
        let x = dot6([x0[j], x1[j], x2[j], x3[j], x4[j], x5[j]], va);
        let y = dot6([y0[j], y1[j], y2[j], y3[j], y4[j], y5[j]], va);
        l[j] = if x < y { x } else { y };
        h[j] = if x < y { y } else { x };
    }
    // The further rows of the chunk's corners (cones of three or more faces).
    let cols = &s.cones.cols;
    let m0 = s.cones.more.partition_point(|&j| (j as usize) < j0);
    for &j in &s.cones.more[m0..] {
        let j = j as usize;
        if j >= j1 {
            break;
        }
        let (a0, a1) = (s.cones.start[j] as usize, s.cones.start[j + 1] as usize);
        for a in a0 + 2..a1 {
            let c = dot6(std::array::from_fn(|k| cols[k][a]), va);
            let q = j - j0;
            l[q] = if c < l[q] { c } else { l[q] };
            h[q] = if c > h[q] { c } else { h[q] };
        }
    }
    // The test is inclusive, as the row-by-row test is.
    let mut mask = 0u64;
    for j in 0..n {
        mask |= u64::from((l[j] <= eps) & (h[j] >= -eps)) << j;
    }
    mask
}

/// `a . v`, summed in order (`a_0 v_0 + a_1 v_1 + ...`), the order every
/// scan of Algorithm 1 uses, so that their `c_n` agree to the bit. Callers
/// read `a` from separate slice bindings, which keeps the loops free of
/// bounds checks and vectorized (see the note above `count_range`).
#[inline(always)]
fn dot6(a: [f64; 6], v: &[f64; 6]) -> f64 {
    a[0] * v[0] + a[1] * v[1] + a[2] * v[2] + a[3] * v[3] + a[4] * v[4] + a[5] * v[5]
}

avx2_dispatch! {
    /// `out[k - a] = cols[..][k] . v` for the rows `k` in `a..e` of a
    /// column-stored matrix (`out.len() == e - a`).
    pub(crate) fn dot_cols(
        cols: &[Vec<f64>; 6],
        v: &[f64; 6],
        a: usize,
        e: usize,
        out: &mut [f64],
    ) = dot_cols_impl;
}

#[inline(always)]
fn dot_cols_impl(cols: &[Vec<f64>; 6], v: &[f64; 6], a: usize, e: usize, out: &mut [f64]) {
    let (r0, r1, r2, r3, r4, r5) = (
        &cols[0][a..e],
        &cols[1][a..e],
        &cols[2][a..e],
        &cols[3][a..e],
        &cols[4][a..e],
        &cols[5][a..e],
    );
    let out = &mut out[..e - a];
    for (i, o) in out.iter_mut().enumerate() {
        *o = dot6([r0[i], r1[i], r2[i], r3[i], r4[i], r5[i]], v);
    }
}

/// Writes `|a . V| < eps` for the samples `a..e` (at most one block) into
/// `mask` and returns how many hold: one vectorizable pass.
#[inline]
pub(crate) fn mask_block(
    r: &[Vec<f64>; 6],
    va: &[f64; 6],
    a: usize,
    e: usize,
    eps: f64,
    mask: &mut [u8; BLOCK],
) -> usize {
    let (r0, r1, r2, r3, r4, r5) = (
        &r[0][a..e],
        &r[1][a..e],
        &r[2][a..e],
        &r[3][a..e],
        &r[4][a..e],
        &r[5][a..e],
    );
    let mut n = 0usize;
    for i in 0..r0.len() {
        let c = r0[i] * va[0]
            + r1[i] * va[1]
            + r2[i] * va[2]
            + r3[i] * va[3]
            + r4[i] * va[4]
            + r5[i] * va[5];
        let m = u8::from(c.abs() < eps);
        mask[i] = m;
        n += usize::from(m);
    }
    n
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::SamplingOptions;
    use crate::model::CollisionShape;
    use nalgebra::Isometry3;

    /// The AVX2 build of the face scan finds the same samples with the same
    /// bits as the baseline build, with and without the block hierarchy.
    #[test]
    fn face_scan_builds_agree() {
        let s = Surface::from_shape(
            &CollisionShape::Capsule {
                radius: 0.03,
                length: 0.2,
            },
            &Isometry3::identity(),
            &SamplingOptions {
                spacing: Some(0.002),
                ..Default::default()
            },
        )
        .unwrap();
        let mut rng = crate::rng::SplitMix64::new(3);
        for _ in 0..50 {
            let va: [f64; 6] = std::array::from_fn(|_| rng.normal());
            let eps = 0.05 * rng.uniform();
            for hierarchy in [true, false] {
                let (mut ia, mut ca, mut ib, mut cb) = (vec![], vec![], vec![], vec![]);
                scan_faces_impl(&s, &va, eps, hierarchy, &mut ia, &mut ca);
                scan_faces(&s, &va, eps, hierarchy, &mut ib, &mut cb);
                assert_eq!(ia, ib);
                let bits = |c: &[f64]| -> Vec<u64> { c.iter().map(|x| x.to_bits()).collect() };
                assert_eq!(bits(&ca), bits(&cb));
                assert!(!ia.is_empty());
            }
        }
    }

    /// The vectorized cone test (both builds) gives each cone's range of
    /// `c_n` to the bit, and the hits, of the row-by-row test: on a box
    /// (edges, and corners of three rows), the same box under planar motion
    /// (whose unobservable normals leave cones of one row) and a mesh's
    /// edges.
    #[test]
    fn cone_chunks_match_the_row_by_row_test() {
        let boxed = Surface::from_shape(
            &CollisionShape::Box {
                size: nalgebra::Vector3::new(0.2, 0.02, 0.02),
            },
            &Isometry3::translation(0.0, 0.0, 0.1),
            &SamplingOptions {
                spacing: Some(0.0029),
                ..Default::default()
            },
        )
        .unwrap();
        let mesh = crate::geometry::octahedron(0.05);
        let meshed = Surface::from_mesh(
            &mesh,
            &SamplingOptions {
                spacing: Some(0.003),
                ..Default::default()
            },
        )
        .unwrap();
        let mut rng = crate::rng::SplitMix64::new(5);
        for s in [boxed, meshed] {
            let ne = s.len() - s.num_faces;
            let mut rows = vec![0.0; s.cones.rows.len()];
            let mut hits = 0u32;
            for _ in 0..50 {
                let va: [f64; 6] = std::array::from_fn(|_| rng.normal());
                let eps = 0.02 * rng.uniform();
                dot_cols_impl(&s.cones.cols, &va, 0, rows.len(), &mut rows);
                for j0 in (0..ne).step_by(64) {
                    let j1 = (j0 + 64).min(ne);
                    let (mut lo, mut hi) = ([0.0; 64], [0.0; 64]);
                    let (mut lo2, mut hi2) = ([0.0; 64], [0.0; 64]);
                    let m = cone_chunk(&s, &va, eps, j0, j1, &mut lo, &mut hi);
                    let m2 = cone_chunk_impl(&s, &va, eps, j0, j1, &mut lo2, &mut hi2);
                    assert_eq!(m, m2);
                    let mut want = 0u64;
                    for j in j0..j1 {
                        let (a0, a1) = (s.cones.start[j] as usize, s.cones.start[j + 1] as usize);
                        let c = &rows[a0..a1];
                        let l = c.iter().copied().fold(f64::INFINITY, f64::min);
                        let h = c.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                        let q = j - j0;
                        assert_eq!(
                            (lo[q].to_bits(), hi[q].to_bits()),
                            (l.to_bits(), h.to_bits())
                        );
                        assert_eq!(
                            (lo2[q].to_bits(), hi2[q].to_bits()),
                            (l.to_bits(), h.to_bits())
                        );
                        want |= u64::from(l <= eps && h >= -eps) << q;
                    }
                    assert_eq!(m, want);
                    hits += m.count_ones();
                }
            }
            assert!(hits > 0);
        }
    }
}
