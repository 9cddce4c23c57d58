//! The joint-space mass matrix by the composite rigid body algorithm.

use nalgebra::DMatrix;

use super::{DynamicsData, joint_screw};
use crate::Result;
use crate::model::Model;
use crate::spatial::{Twist, transform_wrench};

/// The joint-space mass matrix `M(q)` (`dim x dim`) by the composite rigid
/// body algorithm, left in `data.mass`. For a floating base the leading
/// 6x6 block is the base's composite inertia, in the base frame.
pub fn mass_matrix<'d>(
    model: &Model,
    data: &'d mut DynamicsData,
    q: &[f64],
) -> Result<&'d DMatrix<f64>> {
    model.check_q("q", q)?;
    let off = if model.is_floating_base() { 6 } else { 0 };
    for jt in model.joints() {
        data.h_pb[jt.child_body] = jt.placement * jt.motion(jt.position(q));
    }
    for b in 0..model.num_bodies() {
        data.composite[b] = model.inertias[b];
    }
    for jt in model.joints().iter().rev() {
        let (b, p) = (jt.child_body, jt.parent_body);
        let add = data.composite[b].transformed(&data.h_pb[b]);
        data.composite[p].add(&add);
    }
    data.mass.fill(0.0);
    for (j, jt) in model.joints().iter().enumerate() {
        let b = jt.child_body;
        let (ci, mi) = jt.column();
        let s = joint_screw(model, j).to_vector() * mi;
        // F: the composite's reaction to the joint's unit motion, walked to the root.
        let mut f = data.composite[b].apply(&Twist::from_vector(&s));
        let mut body = b;
        let mut jj = j;
        loop {
            let jk = &model.joints()[jj];
            let (ck, mk) = jk.column();
            let sk = joint_screw(model, jj);
            let val = mk * (sk.linear.dot(&f.force) + sk.angular.dot(&f.torque));
            data.mass[(off + ci, off + ck)] += val;
            if ck != ci || jj != j {
                data.mass[(off + ck, off + ci)] += val;
            }
            // Up to the parent frame.
            f = transform_wrench(&data.h_pb[body], &f);
            body = jk.parent_body;
            if body == 0 {
                break;
            }
            jj = body - 1;
        }
        let f = f.to_vector();
        if off == 6 {
            for r in 0..6 {
                data.mass[(r, off + ci)] += f[r];
                data.mass[(off + ci, r)] += f[r];
            }
        }
    }
    if off == 6 {
        let base = data.composite[0].to_matrix();
        for r in 0..6 {
            for c in 0..6 {
                data.mass[(r, c)] = base[(r, c)];
            }
        }
    }
    Ok(&data.mass)
}
