//! Algorithm 1: the candidate set `{c : |a(c) . V| < eps}`, its sign test
//! at first contact (eq. 9), the statistical gate, and exact zero sets.

use nalgebra::{Matrix6, Vector3, Vector6};
use rayon::prelude::*;

use super::cluster::{Cluster, ClusterScratch, cluster_samples, cluster_zero_set};
use super::zero_set::{ZeroSet, extract_with};
use crate::geometry::Surface;
use crate::geometry::kernels::{
    append_hits, cone_chunk, count_range, dot_cols, mask_block, scan_faces,
};
use crate::geometry::surface_internals::{BLOCK, block_bound, block_live};
use crate::spatial::Twist;
use crate::{Error, Result};

/// Options of a [`VelocityLocalizer`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LocalizerOptions {
    /// Algorithm 1's fixed threshold `eps` (m/s). `None`: a threshold
    /// relative to the motion, `relative_eps * spacing * (|w| + |v_max| / R)`
    /// with `|v_max| = |v| + |w| R` the largest point speed over the surface
    /// of radius `R`; the band `|c_n| < eps` is then about
    /// `2 relative_eps` sample spacings wide at any link speed.
    pub eps: Option<f64>,
    /// The statistical gate's `k`: with a twist covariance `Sigma_V`, accept
    /// `|c_n| <= k sqrt(a^T Sigma_V a)`. Used whenever a covariance is
    /// given; default 3.
    pub gate_sigma: Option<f64>,
    /// Extract the exact zero set (and cluster it) rather than clustering
    /// the thresholded samples.
    pub exact: bool,
    /// Factor of the relative threshold (default 0.75).
    pub relative_eps: f64,
    /// Below this largest point speed (m/s) the motion is treated as zero.
    pub zero_speed: f64,
    /// Use the block bounds to skip samples far from the zero set (same
    /// result as a full scan).
    pub hierarchy: bool,
    /// The margin of eq. 9's sign test, as a fraction of the largest point
    /// speed before contact (default 0.01): a point is kept only when it
    /// approached the obstacle at `c_n(t0-) > approach_margin * v_max(t0-)`.
    /// A point whose normal velocity before contact was within the noise of
    /// zero was grazing, not striking; without a margin, points that merely
    /// slid past (the sides of a falling body) pass the test.
    pub approach_margin: f64,
}

impl Default for LocalizerOptions {
    fn default() -> Self {
        Self {
            eps: None,
            gate_sigma: None,
            exact: true,
            relative_eps: 0.75,
            zero_speed: 1e-9,
            hierarchy: true,
            approach_margin: 0.01,
        }
    }
}

/// What kind of motion the twist is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum MotionStatus {
    /// A motion that localizes.
    #[default]
    Ok,
    /// (Near-)zero twist: no point has a meaningful normal velocity; the
    /// candidate set is empty.
    ZeroMotion,
    /// (Near-)pure translation: every point of every face parallel to `v`
    /// qualifies; the set is whole faces and does not localize.
    TranslationOnly,
}

/// A candidate set for one twist. Reused across calls: buffers keep their
/// capacity, so a steady loop allocates nothing.
#[derive(Clone, Debug, Default)]
pub struct Candidates {
    /// Indices of the candidate samples (observable ones).
    pub indices: Vec<u32>,
    /// `c_n` (m/s) of each candidate sample (0 for an edge or corner whose
    /// cone straddles zero).
    pub normal_velocity: Vec<f64>,
    /// Candidate samples that no motion of the link can observe, reported
    /// apart and kept out of clusters.
    pub unobservable: Vec<u32>,
    /// The exact zero set (when `exact` and the surface has exact pieces).
    pub zero_set: ZeroSet,
    /// Connected clusters of the candidates (of the zero set when exact).
    pub clusters: Vec<Cluster>,
    /// Kind of motion.
    pub status: MotionStatus,
    /// The threshold used (m/s); NaN under the statistical gate.
    pub threshold: f64,
    /// Whether `zero_set` was extracted (the clusters are then its own).
    exact: bool,
    scratch: ClusterScratch,
    remap: Vec<u32>,
    vals: Vec<f64>,
    cone_c: Vec<f64>,
    cone_b: Vec<f64>,
    pts: Vec<Vector3<f64>>,
    nrm: Vec<Vector3<f64>>,
}

impl Candidates {
    /// Candidate points (link frame).
    pub fn points<'a>(&'a self, surface: &'a Surface) -> impl Iterator<Item = Vector3<f64>> + 'a {
        self.indices.iter().map(|&i| surface.points()[i as usize])
    }

    fn clear(&mut self) {
        self.indices.clear();
        self.normal_velocity.clear();
        self.unobservable.clear();
        self.zero_set.clear();
        self.clusters.clear();
        self.status = MotionStatus::Ok;
        self.threshold = f64::NAN;
        self.exact = false;
    }
}

/// What the passes of one [`VelocityLocalizer::candidates_into`] call
/// share: the twist and the twist before the impact as arrays, eq. 9's
/// margin, the statistical gate (covariance, sigmas) if any, and the
/// threshold.
struct Pass<'a> {
    va: [f64; 6],
    before: Option<Vector6<f64>>,
    vb: Option<[f64; 6]>,
    margin: f64,
    gate: Option<(&'a Matrix6<f64>, f64)>,
    eps: f64,
}

/// Velocity-based contact localization on one link surface (Sec. IV).
#[derive(Clone, Debug)]
pub struct VelocityLocalizer {
    surface: Surface,
    options: LocalizerOptions,
}

#[inline]
fn quad(a: &Vector6<f64>, cov: &Matrix6<f64>) -> f64 {
    (a.transpose() * cov * a)[(0, 0)].max(0.0)
}

impl VelocityLocalizer {
    /// A localizer over `surface` (which it owns; clone a surface to share it).
    pub fn new(surface: Surface, options: LocalizerOptions) -> Result<Self> {
        if let Some(e) = options.eps {
            if !(e > 0.0 && e.is_finite()) {
                return Err(Error::InvalidArgument {
                    what: "eps".into(),
                    expected: "a positive threshold in m/s".into(),
                    got: format!("{e}"),
                });
            }
        }
        if let Some(k) = options.gate_sigma {
            if !(k > 0.0 && k.is_finite()) {
                return Err(Error::InvalidArgument {
                    what: "gate_sigma".into(),
                    expected: "a positive number of standard deviations".into(),
                    got: format!("{k}"),
                });
            }
        }
        if !(0.0..1.0).contains(&options.approach_margin) {
            return Err(Error::InvalidArgument {
                what: "approach_margin".into(),
                expected: "a fraction in [0, 1)".into(),
                got: format!("{}", options.approach_margin),
            });
        }
        Ok(Self { surface, options })
    }

    /// The margin (m/s) eq. 9 asks of `c_n(t0-)` for the pre-contact twist
    /// `before`: `approach_margin` times its largest point speed.
    pub fn approach_threshold(&self, before: &Twist) -> f64 {
        let r = self.surface.radius().max(self.surface.spacing());
        self.options.approach_margin * (before.linear.norm() + before.angular.norm() * r)
    }

    /// The surface.
    pub fn surface(&self) -> &Surface {
        &self.surface
    }

    /// The options.
    pub fn options(&self) -> &LocalizerOptions {
        &self.options
    }

    /// The threshold (m/s) Algorithm 1 uses for `twist` without a covariance.
    pub fn threshold_for(&self, twist: &Twist) -> f64 {
        match self.options.eps {
            Some(e) => e,
            None => {
                let r = self.surface.radius().max(self.surface.spacing());
                let w = twist.angular.norm();
                let vmax = twist.linear.norm() + w * r;
                self.options.relative_eps * self.surface.spacing() * (w + vmax / r)
            }
        }
    }

    /// Computes the candidate set of body twist `twist` (`[v; w]`, link
    /// frame) into `out`.
    ///
    /// * `twist_before`: the twist just before first contact; when given,
    ///   only points with `c_n(t0-) > m` stay (eq. 9: the contact point was
    ///   moving into the object), with `m` the
    ///   [`VelocityLocalizer::approach_threshold`].
    /// * `twist_cov`: the twist's 6x6 covariance; when given, the
    ///   statistical gate `|c_n| <= k sigma` replaces the threshold.
    pub fn candidates_into(
        &self,
        twist: &Twist,
        twist_before: Option<&Twist>,
        twist_cov: Option<&Matrix6<f64>>,
        out: &mut Candidates,
    ) -> Result<()> {
        self.candidates_unclustered_into(twist, twist_before, twist_cov, out)?;
        self.cluster_pass(out);
        Ok(())
    }

    /// [`VelocityLocalizer::candidates_into`] without its last pass, the
    /// clustering: `out.clusters` is left empty, for a caller that reads
    /// only the candidates (the indices, the zero set) or clusters later
    /// with [`VelocityLocalizer::cluster`], which gives the same clusters.
    pub fn candidates_unclustered_into(
        &self,
        twist: &Twist,
        twist_before: Option<&Twist>,
        twist_cov: Option<&Matrix6<f64>>,
        out: &mut Candidates,
    ) -> Result<()> {
        crate::error::check_finite("twist", twist.to_vector().as_slice())?;
        if let Some(tb) = twist_before {
            crate::error::check_finite("twist_before", tb.to_vector().as_slice())?;
        }
        if let Some(c) = twist_cov {
            crate::error::check_finite("twist_cov", c.as_slice())?;
        }
        out.clear();
        let s = &self.surface;
        let r = s.radius().max(s.spacing());
        let w = twist.angular.norm();
        let vmax = twist.linear.norm() + w * r;
        if vmax <= self.options.zero_speed {
            out.status = MotionStatus::ZeroMotion;
            return Ok(());
        }
        if w * r <= 1e-9 * vmax {
            out.status = MotionStatus::TranslationOnly;
        }
        let v = twist.to_vector();
        let before = twist_before.map(|t| t.to_vector());
        let pass = Pass {
            va: [v[0], v[1], v[2], v[3], v[4], v[5]],
            vb: before.map(|b| [b[0], b[1], b[2], b[3], b[4], b[5]]),
            before,
            margin: twist_before.map_or(0.0, |t| self.approach_threshold(t)),
            gate: twist_cov.map(|c| (c, self.options.gate_sigma.unwrap_or(3.0))),
            eps: self.threshold_for(twist),
        };
        out.threshold = if pass.gate.is_some() {
            f64::NAN
        } else {
            pass.eps
        };
        self.face_pass(&pass, out);
        self.cone_pass(&pass, out);
        self.zero_set_pass(twist, twist_before, &pass, vmax, out);
        Ok(())
    }

    /// Algorithm 1 over the face samples: the threshold's scan (through
    /// the block hierarchy) or the statistical gate, then the unobservable
    /// samples set aside and eq. 9 applied.
    #[inline]
    fn face_pass(&self, p: &Pass<'_>, out: &mut Candidates) {
        let s = &self.surface;
        let (va, before, margin, gate, eps) = (p.va, p.before, p.margin, p.gate, p.eps);
        let rows = &s.rows;
        let nf = s.num_faces;
        // Face sample `i`, whose `c_n` = `c` is within the threshold: a
        // candidate, unless unobservable or failing eq. 9.
        let keep = |i: usize, c: f64, out: &mut Candidates| {
            if !s.observable[i] {
                out.unobservable.push(i as u32);
                return;
            }
            if let Some(b) = &before {
                if s.row(i).dot(b) <= margin {
                    return;
                }
            }
            out.indices.push(i as u32);
            out.normal_velocity.push(c);
        };
        if gate.is_none() {
            scan_faces(
                s,
                &va,
                eps,
                self.options.hierarchy,
                &mut out.indices,
                &mut out.normal_velocity,
            );
            if before.is_some() || s.stats.unobservable > 0 {
                // The hits that need a further test, filtered in place.
                let mut w = 0;
                for r in 0..out.indices.len() {
                    let (i, c) = (out.indices[r], out.normal_velocity[r]);
                    if !s.observable[i as usize] {
                        out.unobservable.push(i);
                        continue;
                    }
                    if let Some(b) = &before {
                        if s.row(i as usize).dot(b) <= margin {
                            continue;
                        }
                    }
                    out.indices[w] = i;
                    out.normal_velocity[w] = c;
                    w += 1;
                }
                out.indices.truncate(w);
                out.normal_velocity.truncate(w);
            }
        } else if let Some((cov, k)) = gate {
            // The statistical gate `|c_n| <= k sigma`, sample by sample.
            for i in 0..nf {
                let c = rows[0][i] * va[0]
                    + rows[1][i] * va[1]
                    + rows[2][i] * va[2]
                    + rows[3][i] * va[3]
                    + rows[4][i] * va[4]
                    + rows[5][i] * va[5];
                if c.abs() <= k * quad(&s.row(i), cov).sqrt() {
                    keep(i, c, out);
                }
            }
        }
    }

    /// Algorithm 1 over the edge and corner samples, by their normal cones.
    #[inline]
    fn cone_pass(&self, p: &Pass<'_>, out: &mut Candidates) {
        let s = &self.surface;
        let (va, before, vb, margin, gate, eps) = (p.va, p.before, p.vb, p.margin, p.gate, p.eps);
        let nf = s.num_faces;
        // Edges and corners: some normal of the cone has |c_n| within the
        // threshold. Chunk by chunk of 64 samples: those whose bounds meet
        // the threshold get their rows' `c_n` in one vectorized pass, then
        // each cone's range.
        let mut cvals = std::mem::take(&mut out.cone_c);
        let mut bvals = std::mem::take(&mut out.cone_b);
        let nrows = s.cones.rows.len();
        for buf in [&mut cvals, &mut bvals] {
            // Entries are written before they are read: resized only when
            // the size changes, so that a steady loop does not clear them.
            if buf.len() != nrows {
                buf.clear();
                buf.resize(nrows, 0.0);
            }
        }
        // The cones within the threshold as a bit mask per 64 samples (no
        // branch per sample: which edges qualify is not predictable), then
        // one iteration per hit.
        let ne = s.len() - nf;
        let plain = before.is_none() && s.stats.unobservable == 0;
        let (mut los, mut his) = ([0.0f64; 64], [0.0f64; 64]);
        for j0 in (0..ne).step_by(64) {
            let j1 = (j0 + 64).min(ne);
            // No cone row of the chunk within the threshold: no hit (the
            // test is inclusive, as the cone test is).
            let (blo, bhi) = block_bound(&s.cones.blocks[j0 / 64], &va);
            if gate.is_none() && self.options.hierarchy && !(blo <= eps && bhi >= -eps) {
                continue;
            }
            // `c_n` reported for a hit: 0 when the cone straddles zero, else
            // the end nearer to it.
            let reported = |lo: f64, hi: f64| {
                if lo <= 0.0 && hi >= 0.0 {
                    0.0
                } else if lo > 0.0 {
                    lo
                } else {
                    hi
                }
            };
            if plain && gate.is_none() {
                // Every hit is kept: the chunk's cone ranges and hits in one
                // vectorized pass, the hits appended at once.
                let mask = cone_chunk(s, &va, eps, j0, j1, &mut los, &mut his);
                append_hits(&mut out.indices, &mut out.normal_velocity, mask, |q| {
                    ((nf + j0 + q) as u32, reported(los[q], his[q]))
                });
                continue;
            }
            // `c_n` (and `c_n(t0-)`) of the chunk's cone rows, in one
            // vectorized pass over the columns.
            let (r0, r1) = (s.cones.start[j0] as usize, s.cones.start[j1] as usize);
            dot_cols(&s.cones.cols, &va, r0, r1, &mut cvals[r0..r1]);
            if let Some(vb) = &vb {
                dot_cols(&s.cones.cols, vb, r0, r1, &mut bvals[r0..r1]);
            }
            let mut mask = 0u64;
            for j in j0..j1 {
                let (a0, a1) = (s.cones.start[j] as usize, s.cones.start[j + 1] as usize);
                // Edges have two normals (a well-predicted branch); corners
                // more.
                let (lo, hi) = if a1 == a0 + 2 {
                    let (x, y) = (cvals[a0], cvals[a0 + 1]);
                    (if x < y { x } else { y }, if x < y { y } else { x })
                } else {
                    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
                    for &c in &cvals[a0..a1] {
                        lo = if c < lo { c } else { lo };
                        hi = if c > hi { c } else { hi };
                    }
                    (lo, hi)
                };
                let thr = match gate {
                    None => eps,
                    Some((cov, k)) => {
                        let sig = s.cones.rows[a0..a1]
                            .iter()
                            .fold(0.0f64, |m, a| m.max(quad(a, cov).sqrt()));
                        k * sig
                    }
                };
                los[j - j0] = lo;
                his[j - j0] = hi;
                mask |= u64::from((lo <= thr) & (hi >= -thr)) << (j - j0);
            }
            while mask != 0 {
                let q = mask.trailing_zeros() as usize;
                mask &= mask - 1;
                let (j, lo, hi) = (j0 + q, los[q], his[q]);
                let i = nf + j;
                let any_before = before.is_none() || {
                    let (a0, a1) = (s.cones.start[j] as usize, s.cones.start[j + 1] as usize);
                    bvals[a0..a1].iter().any(|&x| x > margin)
                };
                if s.observable[i] {
                    if any_before {
                        out.indices.push(i as u32);
                        out.normal_velocity.push(reported(lo, hi));
                    }
                } else {
                    out.unobservable.push(i as u32);
                }
            }
        }
        out.cone_c = cvals;
        out.cone_b = bvals;
    }

    /// The exact zero set of `c_n` with eq. 9 and its clusters, or, without
    /// exact pieces, the clusters of the candidate samples.
    #[inline]
    fn zero_set_pass(
        &self,
        twist: &Twist,
        twist_before: Option<&Twist>,
        p: &Pass<'_>,
        vmax: f64,
        out: &mut Candidates,
    ) {
        let s = &self.surface;
        let margin = p.margin;
        if self.options.exact && s.exact_available() && out.status == MotionStatus::Ok {
            let tiny = 1e-12 * vmax;
            extract_with(
                s,
                twist,
                tiny,
                &mut out.zero_set,
                &mut out.vals,
                &mut out.remap,
            );
            if let Some(tb) = twist_before {
                filter_zero_set_before(
                    &mut out.zero_set,
                    tb,
                    margin,
                    &mut out.vals,
                    &mut out.remap,
                );
            }
            out.exact = true;
        }
    }

    /// The clusters of `out`: of its exact zero set when it has one, else of
    /// its candidate samples (the last pass of
    /// [`VelocityLocalizer::candidates_into`]).
    #[inline]
    fn cluster_pass(&self, out: &mut Candidates) {
        let s = &self.surface;
        out.clusters.clear();
        if out.exact {
            cluster_zero_set(
                &out.zero_set,
                0.5 * s.spacing(),
                &mut out.scratch,
                &mut out.clusters,
            );
        } else if !out.indices.is_empty() {
            let idx = std::mem::take(&mut out.indices);
            cluster_samples(
                s,
                &idx,
                &mut out.scratch,
                &mut out.clusters,
                &mut out.pts,
                &mut out.nrm,
            );
            out.indices = idx;
        }
    }

    /// Fills `out.clusters` for candidates from
    /// [`VelocityLocalizer::candidates_unclustered_into`] (a no-op's worth
    /// of work to redo on clustered ones: the same clusters again).
    pub fn cluster(&self, out: &mut Candidates) {
        self.cluster_pass(out);
    }

    /// [`VelocityLocalizer::candidates_into`] into a new [`Candidates`].
    pub fn candidates(
        &self,
        twist: &Twist,
        twist_before: Option<&Twist>,
        twist_cov: Option<&Matrix6<f64>>,
    ) -> Result<Candidates> {
        let mut c = Candidates::default();
        self.candidates_into(twist, twist_before, twist_cov, &mut c)?;
        Ok(c)
    }

    /// Candidate sets of `T` twists, in parallel (no sign test).
    pub fn candidates_batch(&self, twists: &[Twist]) -> Result<Vec<Candidates>> {
        twists
            .par_iter()
            .map(|t| self.candidates(t, None, None))
            .collect()
    }

    /// The number of samples with `|a . V| < eps` (no sign test, no
    /// clusters): the bare inner loop of Algorithm 1, for benchmarks and
    /// callers that only count.
    pub fn count_within(&self, twist: &Twist, eps: f64) -> usize {
        let s = &self.surface;
        let v = twist.to_vector();
        let va: [f64; 6] = [v[0], v[1], v[2], v[3], v[4], v[5]];
        let r = &s.rows;
        let mut n = 0;
        if self.options.hierarchy {
            for (a, e) in s.live_blocks(&va, eps) {
                n += count_range(r, &va, a, e, eps);
            }
        } else {
            n = count_range(r, &va, 0, s.num_faces, eps);
        }
        n
    }
}

/// Keeps the parts of the zero set with `c_n(t0-) > margin` (eq. 9),
/// cutting segments where the test changes.
fn filter_zero_set_before(
    zs: &mut ZeroSet,
    tb: &Twist,
    margin: f64,
    vals: &mut Vec<f64>,
    remap: &mut Vec<u32>,
) {
    zs.retain_cut(
        |p, n| n.dot(&(tb.linear + tb.angular.cross(p))) - margin,
        vals,
        remap,
    );
}

impl VelocityLocalizer {
    /// The indices of the face and cone samples with `|a . V| < eps` (no
    /// sign test, no clusters), in sample order.
    pub fn indices_within(&self, twist: &Twist, eps: f64) -> Vec<u32> {
        let mut out = Vec::new();
        self.indices_within_into(twist, eps, &mut out);
        out
    }

    /// [`VelocityLocalizer::indices_within`] into a reused buffer (cleared
    /// first): allocation-free once the buffer has grown.
    pub fn indices_within_into(&self, twist: &Twist, eps: f64, out: &mut Vec<u32>) {
        out.clear();
        let s = &self.surface;
        let v = twist.to_vector();
        let va: [f64; 6] = [v[0], v[1], v[2], v[3], v[4], v[5]];
        let mut mask = [0u8; BLOCK];
        let mut visit = |a: usize, e: usize| {
            if mask_block(&s.rows, &va, a, e, eps, &mut mask) > 0 {
                // Candidates are few: skip the mask eight samples at a time.
                for (k, chunk) in mask[..e - a].chunks(8).enumerate() {
                    if chunk.iter().any(|&m| m != 0) {
                        for (j, &m) in chunk.iter().enumerate() {
                            if m != 0 {
                                out.push((a + 8 * k + j) as u32);
                            }
                        }
                    }
                }
            }
        };
        if self.options.hierarchy {
            for (a, e) in s.live_blocks(&va, eps) {
                visit(a, e);
            }
        } else {
            for a in (0..s.num_faces).step_by(BLOCK) {
                visit(a, (a + BLOCK).min(s.num_faces));
            }
        }
        for j in 0..s.len() - s.num_faces {
            let (a0, a1) = (s.cones.start[j] as usize, s.cones.start[j + 1] as usize);
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for a in &s.cones.rows[a0..a1] {
                let c = a.dot(&v);
                lo = lo.min(c);
                hi = hi.max(c);
            }
            if lo < eps && hi > -eps {
                out.push((s.num_faces + j) as u32);
            }
        }
    }
}

impl VelocityLocalizer {
    /// [`VelocityLocalizer::count_within`] split over rayon tasks of 256
    /// blocks each (one twist, many samples: use it from about 1e5 samples).
    pub fn count_within_par(&self, twist: &Twist, eps: f64) -> usize {
        let s = &self.surface;
        let v = twist.to_vector();
        let va: [f64; 6] = [v[0], v[1], v[2], v[3], v[4], v[5]];
        let hierarchy = self.options.hierarchy;
        let blocks = &s.face_blocks;
        blocks
            .blocks()
            .par_chunks(256)
            .enumerate()
            .map(|(ci, chunk)| {
                let mut n = 0;
                for (k, b) in chunk.iter().enumerate() {
                    if hierarchy && !block_live(b, &va, eps) {
                        continue;
                    }
                    let (start, end) = blocks.samples(ci * 256 + k);
                    n += count_range(&s.rows, &va, start, end, eps);
                }
                n
            })
            .sum()
    }
}
