//! Inverse dynamics and bias forces by the recursive Newton-Euler algorithm.

use nalgebra::{Isometry3, Vector3};

use super::{DynamicsData, check, cross_force, dim, joint_screw};
use crate::Result;
use crate::model::Model;
use crate::spatial::{Twist, Wrench, transform_twist_inverse, transform_wrench};

/// Inverse dynamics (RNEA): the generalized forces for `qd`, `qdd`
/// (`dim(model)` each, base entries first for a floating base) at `q`, with
/// the base at `base_pose` (`H_world,base`; sets gravity's direction) under
/// `gravity` (world frame, m/s^2). The result is left in `data.tau`.
#[allow(clippy::too_many_arguments)]
pub fn rnea<'d>(
    model: &Model,
    data: &'d mut DynamicsData,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    base_pose: Option<&Isometry3<f64>>,
    gravity: &Vector3<f64>,
) -> Result<&'d [f64]> {
    model.check_q("q", q)?;
    check(model, "qd", qd)?;
    check(model, "qdd", qdd)?;
    let off = if model.is_floating_base() { 6 } else { 0 };
    let base = base_pose.copied().unwrap_or_else(Isometry3::identity);
    let g_base = base.rotation.inverse_transform_vector(gravity);
    // Base: its twist and acceleration, minus gravity (the classic trick).
    data.v[0] = if off == 6 {
        Twist::from_slice(&qd[..6])
    } else {
        Twist::zero()
    };
    data.a[0] = if off == 6 {
        Twist::from_slice(&qdd[..6])
    } else {
        Twist::zero()
    };
    data.a[0].linear -= g_base;
    for (j, jt) in model.joints().iter().enumerate() {
        let (b, p) = (jt.child_body, jt.parent_body);
        let h = jt.placement * jt.motion(jt.position(q));
        data.h_pb[b] = h;
        let (col, m) = jt.column();
        let s = joint_screw(model, j) * m;
        let vj = s * qd[off + col];
        data.v[b] = transform_twist_inverse(&h, &data.v[p]) + vj;
        data.a[b] =
            transform_twist_inverse(&h, &data.a[p]) + s * qdd[off + col] + data.v[b].cross(&vj);
    }
    for b in 0..model.num_bodies() {
        let ib = &model.inertias[b];
        let mv = ib.apply(&data.v[b]);
        let fa = ib.apply(&data.a[b]);
        let c = cross_force(&data.v[b], &mv);
        data.f[b] = Wrench::new(fa.force + c.force, fa.torque + c.torque);
    }
    data.tau.iter_mut().for_each(|t| *t = 0.0);
    for (j, jt) in model.joints().iter().enumerate().rev() {
        let (b, p) = (jt.child_body, jt.parent_body);
        let (col, m) = jt.column();
        let s = joint_screw(model, j);
        data.tau[off + col] +=
            m * (s.linear.dot(&data.f[b].force) + s.angular.dot(&data.f[b].torque));
        let fp = transform_wrench(&data.h_pb[b], &data.f[b]);
        data.f[p].force += fp.force;
        data.f[p].torque += fp.torque;
    }
    if off == 6 {
        let f0 = data.f[0].to_vector();
        data.tau[..6].copy_from_slice(f0.as_slice());
    }
    Ok(&data.tau)
}

/// Bias forces `C(q, qd) qd + g(q)`: [`rnea`] with zero acceleration (from
/// a static zero buffer when it is long enough, so nothing is allocated).
pub fn bias_forces<'d>(
    model: &Model,
    data: &'d mut DynamicsData,
    q: &[f64],
    qd: &[f64],
    base_pose: Option<&Isometry3<f64>>,
    gravity: &Vector3<f64>,
) -> Result<&'d [f64]> {
    const ZEROS: [f64; 64] = [0.0; 64];
    let n = dim(model);
    if n <= ZEROS.len() {
        return rnea(model, data, q, qd, &ZEROS[..n], base_pose, gravity);
    }
    let zeros = vec![0.0; n];
    rnea(model, data, q, qd, &zeros, base_pose, gravity)
}
