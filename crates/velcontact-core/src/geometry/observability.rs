//! What a link's motion can observe: the span of the twists it can have,
//! and which samples (and which normals of a cone) that span gives a
//! non-negligible normal velocity.

use nalgebra::{Vector3, Vector6};

use super::piece_rows::PieceRows;
use super::surface::{OBSERVABLE_TOL, Surface};

/// An orthonormal basis of the twists a link can have, in the scaled
/// coordinates `[v; R w]` (point speed over a surface of radius `R`).
/// Invariant: an empty basis means every twist (no motion was given, or
/// the span is all of R^6).
#[derive(Clone, Debug)]
pub(crate) struct MotionSpan {
    basis: Vec<Vector6<f64>>,
    /// The `R` of the coordinates (m).
    scale: f64,
}

impl Default for MotionSpan {
    fn default() -> Self {
        Self::all()
    }
}

impl MotionSpan {
    /// Every twist.
    pub(crate) fn all() -> Self {
        Self {
            basis: Vec::new(),
            scale: 1.0,
        }
    }

    /// The span of `twists` scaled by `r`, without the directions whose
    /// singular value is below `tol` of the largest (a joint axis that a
    /// URDF's rounded `rpy` tilts by 5e-5 rad adds such a direction, which
    /// no real motion uses).
    pub(crate) fn from_twists(twists: &[Vector6<f64>], r: f64, tol: f64) -> Self {
        // The span of the scaled twists: eigenvectors of sum t t^T.
        let mut gram = nalgebra::Matrix6::<f64>::zeros();
        for t in twists {
            let ts = Vector6::new(t[0], t[1], t[2], r * t[3], r * t[4], r * t[5]);
            gram += ts * ts.transpose();
        }
        let eig = gram.symmetric_eigen();
        let lmax = eig.eigenvalues.iter().copied().fold(0.0, f64::max);
        let mut basis: Vec<Vector6<f64>> = Vec::new();
        if lmax > 0.0 {
            for k in 0..6 {
                // Singular values are the eigenvalues' square roots.
                if eig.eigenvalues[k] > tol * tol * lmax {
                    basis.push(eig.eigenvectors.column(k).into_owned());
                }
            }
        }
        if basis.len() == 6 {
            basis.clear();
        }
        Self { basis, scale: r }
    }

    /// Whether the row `a` can have a non-negligible `a . V` in the span:
    /// `|P a_s| > tol |a_s|`, `a_s = [n; (c x n) / R]`.
    pub(crate) fn observes(&self, a: &Vector6<f64>, tol: f64) -> bool {
        if self.basis.is_empty() {
            return true;
        }
        let r = self.scale;
        let a_s = Vector6::new(a[0], a[1], a[2], a[3] / r, a[4] / r, a[5] / r);
        let proj: f64 = self
            .basis
            .iter()
            .map(|b| b.dot(&a_s).powi(2))
            .sum::<f64>()
            .sqrt();
        proj > tol * a_s.norm().max(1e-300)
    }

    /// The unit normal of the plane of the span, when its angular parts all
    /// lie along one axis `n` and its linear parts are perpendicular to it
    /// (both to [`OBSERVABLE_TOL`] of the largest).
    pub(crate) fn plane(&self) -> Option<Vector3<f64>> {
        if self.basis.is_empty() {
            return None;
        }
        // The angular parts (scaled: `R w`) should span one axis.
        let mut ww = nalgebra::Matrix3::<f64>::zeros();
        let mut total = 0.0;
        for b in &self.basis {
            let w = Vector3::new(b[3], b[4], b[5]);
            ww += w * w.transpose();
            total += b.norm_squared();
        }
        let eig = ww.symmetric_eigen();
        let mut order = [0usize, 1, 2];
        order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
        let (l0, l1) = (eig.eigenvalues[order[0]], eig.eigenvalues[order[1]]);
        let tol2 = OBSERVABLE_TOL * OBSERVABLE_TOL;
        if l0 <= tol2 * total || l0.is_nan() || l1 > tol2 * l0 {
            return None;
        }
        let n = eig.eigenvectors.column(order[0]).into_owned().normalize();
        let off: f64 = self
            .basis
            .iter()
            .map(|b| Vector3::new(b[0], b[1], b[2]).dot(&n).powi(2))
            .sum();
        (off <= tol2 * total).then_some(n)
    }
}

impl Surface {
    /// Marks as unobservable the samples whose normal velocity is
    /// negligible for every twist the link can have: with the twists
    /// (e.g. the Jacobian's columns) measured in point speed over the
    /// surface (`[v; R w]`, `R` the surface's radius), the directions of
    /// their span whose singular value is below `tol` of the largest are
    /// dropped (a joint axis that a URDF's rounded `rpy` tilts by 5e-5 rad
    /// adds such a direction, which no real motion uses), and a sample is
    /// unobservable when its row reaches less than `tol` of its own size
    /// over what is left: `|P a_s| <= tol |a_s|`, `a_s = [n; (c x n) / R]`.
    /// The test is relative, so it survives URDF rounding ([`OBSERVABLE_TOL`]
    /// is the default of every builder). A planar
    /// mechanism's faces parallel to the plane have `c_n = 0` for every
    /// motion; they carry no information and are kept out of estimates. At
    /// edges and corners the unobservable normals are dropped from the cone
    /// (a box edge between such a face and a side face acts like the side
    /// face). The basis is kept for the exact zero sets. Returns how many
    /// samples were marked.
    pub fn mark_unobservable(&mut self, twists: &[Vector6<f64>], tol: f64) -> usize {
        let r = self.radius.max(self.spacing).max(1e-12);
        self.motion = MotionSpan::from_twists(twists, r, tol);
        let mut count = 0;
        for i in 0..self.num_faces {
            let seen = self.motion.observes(&self.row(i), tol);
            self.observable[i] = seen;
            count += usize::from(!seen);
        }
        // Prune unobservable normals from the cones.
        let (mut start, mut rows, mut normals) = (vec![0u32], Vec::new(), Vec::new());
        for j in 0..self.len() - self.num_faces {
            let (a, b) = (
                self.cones.start[j] as usize,
                self.cones.start[j + 1] as usize,
            );
            let keep: Vec<usize> = (a..b)
                .filter(|&k| self.motion.observes(&self.cones.rows[k], tol))
                .collect();
            let i = self.num_faces + j;
            if keep.is_empty() {
                self.observable[i] = false;
                count += 1;
                rows.extend_from_slice(&self.cones.rows[a..b]);
                normals.extend_from_slice(&self.cones.normals[a..b]);
            } else {
                self.observable[i] = true;
                rows.extend(keep.iter().map(|&k| self.cones.rows[k]));
                normals.extend(keep.iter().map(|&k| self.cones.normals[k]));
            }
            start.push(rows.len() as u32);
        }
        self.cones.start = start;
        self.cones.rows = rows;
        self.cones.normals = normals;
        self.build_cone_cols();
        self.build_piece_rows();
        self.stats.unobservable = count;
        count
    }

    /// The unit normal of the plane the link moves in, when every twist it
    /// can have (the span [`Surface::mark_unobservable`] kept) is planar:
    /// its angular parts all lie along one axis `n` and its linear parts
    /// are perpendicular to it (both to [`OBSERVABLE_TOL`] of the largest,
    /// in point speed over the surface). `None` for spatial motion, a
    /// floating base, or a surface whose motion was never given. The
    /// planar tracker localizes a planar link; a spatial one leaves curves
    /// that the particle filter collapses (Sec. VI-B).
    pub fn motion_plane(&self) -> Option<Vector3<f64>> {
        self.motion.plane()
    }

    /// Whether the row `a` can have a non-negligible `a . V` under the
    /// link's motion (see [`MotionSpan::observes`]).
    pub(crate) fn row_observable(&self, a: &Vector6<f64>, tol: f64) -> bool {
        self.motion.observes(a, tol)
    }

    /// Rebuilds the corner rows of the flat pieces for the current motion.
    pub(crate) fn build_piece_rows(&mut self) {
        let motion = &self.motion;
        self.piece_rows = PieceRows::build(&self.pieces, |a| motion.observes(a, OBSERVABLE_TOL));
    }
}
