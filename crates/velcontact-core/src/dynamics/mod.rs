//! Rigid-body dynamics from the URDF's inertials: the joint-space mass
//! matrix (composite rigid body algorithm), bias forces and gravity
//! (recursive Newton-Euler), fixed or floating base, allocation-free with
//! the Model/Data split.
//!
//! Conventions: twists and accelerations `[v; w]`, wrenches `[f; tau]`, all
//! in body frames (each body's frame is its joint's frame). For a floating
//! base the generalized velocity is `[V_base; qd]` (`6 + nv`), `V_base` the
//! base's body twist, as in Pinocchio's free-flyer (LOCAL); the base pose
//! only sets the direction of gravity. Gravity defaults to
//! `[0, 0, -9.81]` m/s^2 in the world.
//!
//! * [`rnea`]: `tau = M(q) qdd + C(q, qd) qd + g(q)` (inverse dynamics);
//! * [`bias_forces`]: `C(q, qd) qd + g(q)` (RNEA with zero acceleration);
//! * [`mass_matrix`]: `M(q)` by CRBA.

mod observer;

pub use observer::MomentumObserver;

use nalgebra::{DMatrix, Isometry3, Matrix3, Matrix6, Vector3};

use crate::Result;
use crate::kinematics::Data;
use crate::model::Model;
use crate::spatial::{Twist, Wrench, transform_twist_inverse, transform_wrench};

/// A rigid-body spatial inertia by its parameters about a frame's origin:
/// mass `m`, first moment `h = m c`, rotational inertia `io` about the
/// origin. As a 6x6 matrix for `[v; w]`: `[[m I, -hat(h)], [hat(h), io]]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inertia {
    /// Mass (kg).
    pub m: f64,
    /// First moment `m c` (kg m).
    pub h: Vector3<f64>,
    /// Rotational inertia about the origin (kg m^2).
    pub io: Matrix3<f64>,
}

impl Inertia {
    /// From the 6x6 matrix form.
    pub fn from_matrix(m6: &Matrix6<f64>) -> Self {
        let hh = m6.fixed_view::<3, 3>(3, 0);
        Self {
            m: m6[(0, 0)],
            h: Vector3::new(hh[(2, 1)], hh[(0, 2)], hh[(1, 0)]),
            io: m6.fixed_view::<3, 3>(3, 3).into_owned(),
        }
    }

    /// The 6x6 matrix form.
    pub fn to_matrix(&self) -> Matrix6<f64> {
        let hh = crate::spatial::hat(&self.h);
        let mut out = Matrix6::zeros();
        out.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(Matrix3::identity() * self.m));
        out.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-hh));
        out.fixed_view_mut::<3, 3>(3, 0).copy_from(&hh);
        out.fixed_view_mut::<3, 3>(3, 3).copy_from(&self.io);
        out
    }

    /// The momentum `M V = [m v - h x w; h x v + io w]`.
    #[inline]
    pub fn apply(&self, v: &Twist) -> Wrench {
        Wrench::new(
            v.linear * self.m - self.h.cross(&v.angular),
            self.h.cross(&v.linear) + self.io * v.angular,
        )
    }

    /// The same body's inertia about the parent frame, for `h_pb = H_parent,body`:
    /// `c' = R c + t`, `I_o' = R I_c R^T + m (|c'|^2 I - c' c'^T)` with
    /// `I_c = I_o - m (|c|^2 I - c c^T)`, written with `h = m c`.
    #[inline]
    pub fn transformed(&self, h_pb: &Isometry3<f64>) -> Inertia {
        let r = h_pb.rotation.to_rotation_matrix().into_inner();
        let t = h_pb.translation.vector;
        let parallel = |h: &Vector3<f64>| {
            if self.m > 0.0 {
                (Matrix3::identity() * h.norm_squared() - h * h.transpose()) / self.m
            } else {
                Matrix3::zeros()
            }
        };
        let ic = self.io - parallel(&self.h);
        let h2 = r * self.h + t * self.m;
        Inertia {
            m: self.m,
            h: h2,
            io: r * ic * r.transpose() + parallel(&h2),
        }
    }

    fn add(&mut self, o: &Inertia) {
        self.m += o.m;
        self.h += o.h;
        self.io += o.io;
    }
}

/// Standard gravity in the world frame (m/s^2).
pub const GRAVITY: Vector3<f64> = Vector3::new(0.0, 0.0, -9.81);

/// Scratch of the dynamics algorithms, one per thread (sized for a model).
#[derive(Clone, Debug)]
pub struct DynamicsData {
    /// Kinematics workspace.
    pub kin: Data,
    h_pb: Vec<Isometry3<f64>>,
    v: Vec<Twist>,
    a: Vec<Twist>,
    f: Vec<Wrench>,
    composite: Vec<Inertia>,
    /// The last result of [`rnea`] / [`bias_forces`] (`nv`, plus 6 leading
    /// base entries for a floating base).
    pub tau: Vec<f64>,
    /// The last mass matrix.
    pub mass: DMatrix<f64>,
}

impl DynamicsData {
    /// A workspace for `model`.
    pub fn new(model: &Model) -> Self {
        let nb = model.num_bodies();
        let n = dim(model);
        Self {
            kin: Data::new(model),
            h_pb: vec![Isometry3::identity(); nb],
            v: vec![Twist::zero(); nb],
            a: vec![Twist::zero(); nb],
            f: vec![Wrench::default(); nb],
            composite: vec![
                Inertia {
                    m: 0.0,
                    h: Vector3::zeros(),
                    io: Matrix3::zeros()
                };
                nb
            ],
            tau: vec![0.0; n],
            mass: DMatrix::zeros(n, n),
        }
    }
}

/// Size of the generalized velocity: `nv`, or `6 + nv` for a floating base.
pub fn dim(model: &Model) -> usize {
    model.nv() + if model.is_floating_base() { 6 } else { 0 }
}

fn joint_screw(model: &Model, j: usize) -> Twist {
    let jt = &model.joints()[j];
    let a = jt.axis.into_inner();
    if jt.is_rotational() {
        Twist::new(Vector3::zeros(), a)
    } else {
        Twist::new(a, Vector3::zeros())
    }
}

/// Force cross product `V x* F` for `V = [v; w]`, `F = [f; tau]`:
/// `[w x f; w x tau + v x f]`.
fn cross_force(v: &Twist, f: &Wrench) -> Wrench {
    Wrench::new(
        v.angular.cross(&f.force),
        v.angular.cross(&f.torque) + v.linear.cross(&f.force),
    )
}

fn check(model: &Model, what: &str, x: &[f64]) -> Result<()> {
    crate::error::check_len(what, x, dim(model))?;
    crate::error::check_finite(what, x)
}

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
        let ib = &model.body_params[b];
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
        data.composite[b] = model.body_params[b];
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
