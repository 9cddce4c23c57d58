//! What a link's motion can observe: the span of the twists it can have,
//! and which samples (and which normals of a cone) that span gives a
//! non-negligible normal velocity.

use nalgebra::{Vector3, Vector6};

use super::motion_span::{MotionSpan, OBSERVABLE_TOL};
use super::piece_rows::PieceRows;
use super::surface::Surface;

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
