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

mod crba;
mod observer;
mod rnea;

pub use crate::spatial::Inertia;
pub use crba::mass_matrix;
pub use observer::MomentumObserver;
pub use rnea::{bias_forces, rnea};

use nalgebra::{DMatrix, Isometry3, Matrix3, Vector3};

use crate::Result;
use crate::kinematics::Data;
use crate::model::Model;
use crate::spatial::{Twist, Wrench};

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
