//! The span of the twists a link can have, and which rows `a = [n; c x n]`
//! it gives a non-negligible normal velocity.

use nalgebra::{Vector3, Vector6};

/// The relative tolerance below which a normal velocity counts as
/// unobservable (see
/// [`Surface::mark_unobservable`](super::Surface::mark_unobservable)): 1%
/// of what the motion gives other samples, the tracker's default noise on `c_n`, so a face
/// that a URDF's rounded or perturbed origins (up to 1e-3 rad) tilt into
/// the motion still counts as unobservable.
pub const OBSERVABLE_TOL: f64 = 1e-2;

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
