//! Forward kinematics.

use nalgebra::Isometry3;

use super::Data;
use crate::Result;
use crate::model::Model;

/// Computes `H_world,body` for every body at configuration `q` (length
/// `nq`, rad or m), with the root at `base_pose` (`H_world,base`, identity
/// when `None`; for a fixed base it is the mounting pose).
///
/// One pass over the joints, parents first:
/// `H_W,child = H_W,parent * placement * exp(theta S)`.
/// Errors on a wrong length or a non-finite `q`; allocates nothing.
pub fn forward_kinematics(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    base_pose: Option<&Isometry3<f64>>,
) -> Result<()> {
    data.check(model)?;
    model.check_q("q", q)?;
    forward_kinematics_unchecked(model, data, q, base_pose);
    Ok(())
}

/// [`forward_kinematics`] without the checks, for callers that validated.
pub(crate) fn forward_kinematics_unchecked(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    base_pose: Option<&Isometry3<f64>>,
) {
    data.body_poses[0] = base_pose.copied().unwrap_or_else(Isometry3::identity);
    for j in &model.joints {
        let theta = j.position(q);
        let pose = data.body_poses[j.parent_body] * j.placement * j.motion(theta);
        data.body_poses[j.child_body] = pose;
    }
    data.fk_valid = true;
}
