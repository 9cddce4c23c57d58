//! Body Jacobians (eq. 1), point Jacobians and link twists (eq. 5).

use nalgebra::{Isometry3, Matrix3, Matrix3xX, Vector3};

use super::Data;
use super::fk::forward_kinematics_unchecked;
use crate::model::{LinkId, Model};
use crate::spatial::{Twist, transform_twist_inverse};
use crate::{Error, Result};

/// The frame a Jacobian's rows are expressed in (Pinocchio's
/// `ReferenceFrame`). All three map `qd` to a twist `[v; w]` of the link
/// relative to the base.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum ReferenceFrame {
    /// The link frame: `v` is the velocity of the link origin, both parts in
    /// link coordinates. This is the body Jacobian `J_i` of eq. 1.
    #[default]
    Local,
    /// World (base-frame) axes at the link origin: `v` is the velocity of
    /// the link origin, both parts in world coordinates.
    LocalWorldAligned,
    /// The spatial Jacobian: `v` is the velocity of the body point that
    /// passes through the world origin, in world coordinates.
    World,
}

/// Visits the joints from `link`'s body up to the root, with the
/// world-frame axis and origin of each and its `(q index, multiplier)`.
#[inline]
fn for_each_support_joint(
    model: &Model,
    body_poses: &[Isometry3<f64>],
    link: LinkId,
    mut f: impl FnMut(bool, Vector3<f64>, Vector3<f64>, usize, f64),
) {
    let mut b = model.link(link).body;
    while b != 0 {
        let j = &model.joints[b - 1];
        let h = &body_poses[b];
        let axis_w = h.rotation * j.axis.as_ref();
        let (col, m) = j.column();
        f(j.is_rotational(), axis_w, h.translation.vector, col, m);
        b = j.parent_body;
    }
}

/// Computes the Jacobian of `link` relative to the base in `frame` and
/// stores it in [`Data::jacobian`] (`6 x nv`, rows `[linear; angular]`).
/// Needs [`forward_kinematics`](super::forward_kinematics) at the same `q`.
///
/// Column of a revolute joint with world axis `a` through `p_j`, for the
/// link origin `p_L` and rotation `R_WL`:
/// * `LocalWorldAligned`: `[a x (p_L - p_j); a]`,
/// * `Local`: the same rotated by `R_WL^T` (eq. 1's `J_i`),
/// * `World`: `[p_j x a; a]`.
///
/// A prismatic joint gives `[a; 0]`. A mimic joint adds `multiplier` times
/// its column to its leader's column.
pub fn compute_link_jacobian<'d>(
    model: &Model,
    data: &'d mut Data,
    link: LinkId,
    frame: ReferenceFrame,
) -> Result<&'d nalgebra::Matrix6xX<f64>> {
    data.check(model)?;
    data.require_fk()?;
    fill_jacobian(model, data, link, frame);
    Ok(&data.jacobian)
}

pub(crate) fn fill_jacobian(model: &Model, data: &mut Data, link: LinkId, frame: ReferenceFrame) {
    let pose = data.link_pose(model, link);
    let p_l = pose.translation.vector;
    let rt: Matrix3<f64> = pose.rotation.to_rotation_matrix().into_inner().transpose();
    let jac = &mut data.jacobian;
    jac.fill(0.0);
    for_each_support_joint(model, &data.body_poses, link, |rot, a, p_j, col, m| {
        let (mut v, mut w) = if rot {
            let origin = if frame == ReferenceFrame::World {
                Vector3::zeros()
            } else {
                p_l
            };
            (a.cross(&(origin - p_j)), a)
        } else {
            (a, Vector3::zeros())
        };
        if frame == ReferenceFrame::Local {
            v = rt * v;
            w = rt * w;
        }
        let mut c = jac.column_mut(col);
        for k in 0..3 {
            c[k] += m * v[k];
            c[k + 3] += m * w[k];
        }
    });
}

/// The earlier form of the frame argument of [`link_point_jacobian`], a
/// `world_aligned` flag: `true` is [`ReferenceFrame::LocalWorldAligned`],
/// `false` [`ReferenceFrame::Local`].
impl From<bool> for ReferenceFrame {
    fn from(world_aligned: bool) -> Self {
        if world_aligned {
            ReferenceFrame::LocalWorldAligned
        } else {
            ReferenceFrame::Local
        }
    }
}

/// Writes into `out` (`3 x nv`) the Jacobian of the velocity of the point
/// `point` fixed to `link` (link coordinates, m): `c_dot = J_p qd` with
/// `J_p = J_v - hat(c) J_w` in the link frame (eq. 6, `frame`
/// [`ReferenceFrame::Local`]), or `R_WL J_p` in world coordinates
/// ([`ReferenceFrame::LocalWorldAligned`], and [`ReferenceFrame::World`],
/// which for a point's velocity is the same vector). `frame` also takes the
/// earlier `world_aligned: bool`. Needs `forward_kinematics`; overwrites
/// [`Data::jacobian`].
pub fn link_point_jacobian(
    model: &Model,
    data: &mut Data,
    link: LinkId,
    point: &Vector3<f64>,
    frame: impl Into<ReferenceFrame>,
    out: &mut Matrix3xX<f64>,
) -> Result<()> {
    let world_aligned = frame.into() != ReferenceFrame::Local;
    data.check(model)?;
    data.require_fk()?;
    if out.ncols() != model.nv() {
        return Err(Error::dim(
            "out",
            format!("3 x {}", model.nv()),
            format!("3 x {}", out.ncols()),
        ));
    }
    fill_jacobian(model, data, link, ReferenceFrame::Local);
    let r = data
        .link_pose(model, link)
        .rotation
        .to_rotation_matrix()
        .into_inner();
    for i in 0..model.nv() {
        let c = data.jacobian.column(i);
        let v = Vector3::new(c[0], c[1], c[2]);
        let w = Vector3::new(c[3], c[4], c[5]);
        let pv = v + w.cross(point);
        out.set_column(i, &if world_aligned { r * pv } else { pv });
    }
    Ok(())
}

/// The body twist of `link` relative to the world, `[v; w]` in the link
/// frame (eq. 5): `V^b_{S,L} = Ad_{H_{B,L}}^{-1} V^b_{S,B} + J_L qd`, where
/// `V^b_{S,B}` is the base's body twist (`base_twist`, zero when `None`)
/// and `J_L` the LOCAL Jacobian relative to the base.
///
/// Runs forward kinematics at `q` with `base_pose`, then the Jacobian (left
/// in [`Data::jacobian`]). A fixed-base model refuses a `base_twist`.
pub fn link_twist(
    model: &Model,
    data: &mut Data,
    link: LinkId,
    q: &[f64],
    qd: &[f64],
    base_pose: Option<&Isometry3<f64>>,
    base_twist: Option<&Twist>,
) -> Result<Twist> {
    data.check(model)?;
    model.check_q("q", q)?;
    model.check_q("qd", qd)?;
    check_base_twist(model, base_twist)?;
    forward_kinematics_unchecked(model, data, q, base_pose);
    Ok(twist_unchecked(model, data, link, qd, base_twist))
}

/// [`link_twist`] at the configuration of the last `forward_kinematics`.
pub fn link_twist_in(
    model: &Model,
    data: &mut Data,
    link: LinkId,
    qd: &[f64],
    base_twist: Option<&Twist>,
) -> Result<Twist> {
    data.check(model)?;
    data.require_fk()?;
    model.check_q("qd", qd)?;
    check_base_twist(model, base_twist)?;
    Ok(twist_unchecked(model, data, link, qd, base_twist))
}

pub(crate) fn check_base_twist(model: &Model, base_twist: Option<&Twist>) -> Result<()> {
    if let Some(t) = base_twist {
        if !model.is_floating_base() {
            return Err(Error::InvalidArgument {
                what: "base_twist".into(),
                expected: "None for a fixed-base model".into(),
                got: "a twist (load the model with floating_base to move the base)".into(),
            });
        }
        crate::error::check_finite("base_twist", t.to_vector().as_slice())?;
    }
    Ok(())
}

pub(crate) fn twist_unchecked(
    model: &Model,
    data: &mut Data,
    link: LinkId,
    qd: &[f64],
    base_twist: Option<&Twist>,
) -> Twist {
    fill_jacobian(model, data, link, ReferenceFrame::Local);
    let jv = &data.jacobian * nalgebra::DVectorView::from_slice(qd, qd.len());
    let mut t = Twist::new(
        Vector3::new(jv[0], jv[1], jv[2]),
        Vector3::new(jv[3], jv[4], jv[5]),
    );
    if let Some(vb) = base_twist {
        let h_bl = data.link_pose_in_base(model, link);
        t = t + transform_twist_inverse(&h_bl, vb);
    }
    t
}
