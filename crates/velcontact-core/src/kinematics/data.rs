//! The mutable workspace of the kinematics algorithms.

use nalgebra::{DMatrix, DVector, Isometry3, Matrix6xX};

use crate::model::{LinkId, Model};
use crate::{Error, Result};

/// Scratch and results of the kinematics algorithms for one [`Model`]
/// (Pinocchio's `Data`). Create one per thread with [`Data::new`]; it is
/// sized once and reused, so no call allocates afterwards.
#[derive(Clone, Debug)]
pub struct Data {
    pub(crate) nq: usize,
    pub(crate) num_bodies: usize,
    pub(crate) num_loop_rows: usize,
    pub(crate) num_passive: usize,
    /// `H_world,body` per body, filled by `forward_kinematics`.
    pub(crate) body_poses: Vec<Isometry3<f64>>,
    /// Whether `body_poses` holds a configuration.
    pub(crate) fk_valid: bool,
    /// The last Jacobian computed, `6 x nv`.
    pub(crate) jacobian: Matrix6xX<f64>,
    // Loop-closure scratch.
    pub(crate) lc_jac: DMatrix<f64>,
    pub(crate) lc_res: DVector<f64>,
    pub(crate) lc_normal: DMatrix<f64>,
    pub(crate) lc_rhs: DVector<f64>,
    pub(crate) q_trial: Vec<f64>,
}

impl Data {
    /// A workspace sized for `model`.
    pub fn new(model: &Model) -> Self {
        let m = 3 * model.loops.len();
        let np = model.passive.len();
        Self {
            nq: model.nq(),
            num_bodies: model.num_bodies(),
            num_loop_rows: m,
            num_passive: np,
            body_poses: vec![Isometry3::identity(); model.num_bodies()],
            fk_valid: false,
            jacobian: Matrix6xX::zeros(model.nv()),
            lc_jac: DMatrix::zeros(m, model.nv()),
            lc_res: DVector::zeros(m),
            lc_normal: DMatrix::zeros(np, np),
            lc_rhs: DVector::zeros(np),
            q_trial: vec![0.0; model.nq()],
        }
    }

    /// Whether this workspace is sized for `model` (same `nq`, bodies and
    /// loop closures).
    pub fn is_for(&self, model: &Model) -> bool {
        self.nq == model.nq()
            && self.num_bodies == model.num_bodies()
            && self.num_loop_rows == 3 * model.loops.len()
            && self.num_passive == model.passive.len()
    }

    /// Checks that this workspace was made for `model`'s shape.
    pub(crate) fn check(&self, model: &Model) -> Result<()> {
        if !self.is_for(model) {
            return Err(Error::InvalidArgument {
                what: "data".into(),
                expected: format!(
                    "a Data made for this model (nq {}, {} bodies)",
                    model.nq(),
                    model.num_bodies()
                ),
                got: format!(
                    "one made for nq {}, {} bodies; call Data::new(&model)",
                    self.nq, self.num_bodies
                ),
            });
        }
        Ok(())
    }

    pub(crate) fn require_fk(&self) -> Result<()> {
        if self.fk_valid {
            Ok(())
        } else {
            Err(Error::InvalidArgument {
                what: "data".into(),
                expected: "forward_kinematics to have run".into(),
                got: "a fresh Data".into(),
            })
        }
    }

    /// `H_world,body` of every body from the last [`forward_kinematics`](super::forward_kinematics).
    pub fn body_poses(&self) -> &[Isometry3<f64>] {
        &self.body_poses
    }

    /// `H_world,link` from the last [`forward_kinematics`](super::forward_kinematics)
    /// (identity placement before any has run).
    #[inline]
    pub fn link_pose(&self, model: &Model, link: LinkId) -> Isometry3<f64> {
        let l = model.link(link);
        self.body_poses[l.body] * l.placement
    }

    /// `H_base,link`: the link in the base (root) frame.
    #[inline]
    pub fn link_pose_in_base(&self, model: &Model, link: LinkId) -> Isometry3<f64> {
        self.body_poses[0].inv_mul(&self.link_pose(model, link))
    }

    /// The Jacobian of the last [`compute_link_jacobian`](super::compute_link_jacobian)
    /// (or [`link_twist`](super::link_twist)), `6 x nv`, rows `[linear; angular]`.
    pub fn jacobian(&self) -> &Matrix6xX<f64> {
        &self.jacobian
    }
}
