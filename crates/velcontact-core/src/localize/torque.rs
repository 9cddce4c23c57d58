//! The torque-based method (Sec. III-B): find the surface point and force
//! that explain an external joint torque, `tau_ext = J_c^T f` (eq. 3-4).
//!
//! For a sample `c` with normal `n` on link `L` and the LOCAL Jacobian
//! `J` (6 x nv), the point Jacobian is `J_c = [I, -hat(c)] J`. Two products
//! per step, `s = J tau_ext` (6) and `G = J J^T` (6x6), make each sample's
//! fit independent of `nv`:
//!
//! * frictionless, `f = -lambda n`, `lambda >= 0`: with the row
//!   `a = [n; c x n]`, `J_c^T n . tau = a . s` and `|J_c^T n|^2 = a^T G a`,
//!   so `lambda = -(a . s) / (a^T G a)` and the squared residual is
//!   `|tau|^2 - (a . s)^2 / (a^T G a)` when `lambda >= 0`, `|tau|^2` else;
//! * with friction `mu`: the unconstrained fit `f = (E G E^T)^-1 E s`
//!   (`E = [I, -hat(c)]`) when it lies inside the cone; otherwise `f` in a
//!   pyramid of eight generators around `-n`, by non-negative least squares
//!   in the generators' weights on `Q = F^T E G E^T F`, `b = F^T E s`.
//!
//! The contact is unique only with enough degrees of freedom (Sec. III-B):
//! 3 in the plane (2 frictionless), 5 in space (3 frictionless); with fewer
//! the result says underdetermined instead of naming a point.

use nalgebra::{Matrix3, Matrix6, SMatrix, SVector, Vector3, Vector6};

use crate::geometry::Surface;
use crate::kinematics::{Data, ReferenceFrame, compute_link_jacobian, forward_kinematics};
use crate::model::{LinkId, Model};
use crate::spatial::hat;
use crate::{Error, Result};

/// How the contact force may point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ForceModel {
    /// Along the inward normal only: `f = -lambda n`, `lambda >= 0`.
    Frictionless,
    /// Inside the friction cone of coefficient `mu` about `-n` (an
    /// eight-sided pyramid).
    Friction {
        /// Friction coefficient.
        mu: f64,
    },
}

/// Whether the joint torques determine the contact.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TorqueStatus {
    /// Enough degrees of freedom: the best point is meaningful.
    Determined,
    /// Too few degrees of freedom act on the link (`dofs < required`).
    Underdetermined {
        /// Rank of the link's Jacobian.
        dofs: usize,
        /// What the force model needs (Sec. III-B).
        required: usize,
    },
}

/// The result of [`TorqueLocalizer::localize`].
#[derive(Clone, Debug, PartialEq)]
pub struct TorqueEstimate {
    /// Determined or not.
    pub status: TorqueStatus,
    /// The best sample: index, point and normal (link frame).
    pub index: usize,
    /// Best point (link frame, m).
    pub point: Vector3<f64>,
    /// Its normal.
    pub normal: Vector3<f64>,
    /// The fitted contact force (link frame, N), pushing into the link.
    pub force: Vector3<f64>,
    /// RMS torque residual `|tau - J_c^T f| / sqrt(nv)` (N m).
    pub residual: f64,
    /// Whether the link is planar (its Jacobian moves it in its x-y plane only).
    pub planar: bool,
    /// The best samples, `(index, squared residual)`, best first.
    pub ranking: Vec<(usize, f64)>,
}

/// Torque-based localization on one link surface.
#[derive(Clone, Debug)]
pub struct TorqueLocalizer {
    surface: Surface,
    link: LinkId,
    force: ForceModel,
}

const SIDES: usize = 8;

impl TorqueLocalizer {
    /// A localizer for `link` over `surface` (link frame).
    pub fn new(surface: Surface, link: LinkId, force: ForceModel) -> Result<Self> {
        if let ForceModel::Friction { mu } = force {
            if !(mu > 0.0 && mu.is_finite()) {
                return Err(Error::InvalidArgument {
                    what: "mu".into(),
                    expected: "a positive friction coefficient".into(),
                    got: format!("{mu}"),
                });
            }
        }
        Ok(Self {
            surface,
            link,
            force,
        })
    }

    /// Fits every face sample to `tau_ext` (length `nv`) at `q`, and returns
    /// the best with the `top_k` best samples.
    pub fn localize(
        &self,
        model: &Model,
        data: &mut Data,
        q: &[f64],
        tau_ext: &[f64],
        top_k: usize,
    ) -> Result<TorqueEstimate> {
        crate::error::check_len("tau_ext", tau_ext, model.nv())?;
        crate::error::check_finite("tau_ext", tau_ext)?;
        forward_kinematics(model, data, q, None)?;
        let j = compute_link_jacobian(model, data, self.link, ReferenceFrame::Local)?.clone();
        let tau = nalgebra::DVector::from_column_slice(tau_ext);
        let s: Vector6<f64> = &j * &tau;
        let g: Matrix6<f64> = &j * j.transpose();
        let t2 = tau.norm_squared();
        // Degrees of freedom acting on the link, and planarity.
        let eig = g.symmetric_eigenvalues();
        let top = eig.max().max(1e-300);
        let dofs = eig.iter().filter(|&&e| e > 1e-10 * top).count();
        let planar = [2usize, 3, 4]
            .iter()
            .all(|&r| j.row(r).amax() <= 1e-9 * j.amax().max(1e-300));
        let required = match (planar, self.force) {
            (true, ForceModel::Frictionless) => 2,
            (true, ForceModel::Friction { .. }) => 3,
            (false, ForceModel::Frictionless) => 3,
            (false, ForceModel::Friction { .. }) => 5,
        };
        let status = if dofs < required {
            TorqueStatus::Underdetermined { dofs, required }
        } else {
            TorqueStatus::Determined
        };
        let surf = &self.surface;
        let mut ranking: Vec<(usize, f64)> = Vec::with_capacity(surf.num_faces());
        let mut forces: Vec<Vector3<f64>> = Vec::with_capacity(surf.num_faces());
        for i in 0..surf.num_faces() {
            let (c, n) = (surf.points()[i], surf.normals()[i]);
            let (r2, f) = match self.force {
                ForceModel::Frictionless => {
                    let a = surf.row(i);
                    let (num, den) = (a.dot(&s), (a.transpose() * g * a)[(0, 0)]);
                    let lambda = if den > 0.0 { -num / den } else { 0.0 };
                    if lambda > 0.0 {
                        (t2 - num * num / den, -n * lambda)
                    } else {
                        (t2, Vector3::zeros())
                    }
                }
                ForceModel::Friction { mu } => friction_fit(&c, &n, mu, &s, &g, t2),
            };
            ranking.push((i, r2.max(0.0)));
            forces.push(f);
        }
        if ranking.is_empty() {
            return Err(Error::InvalidArgument {
                what: "surface".into(),
                expected: "face samples".into(),
                got: "none".into(),
            });
        }
        ranking.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
        let (best, r2) = ranking[0];
        ranking.truncate(top_k.max(1));
        Ok(TorqueEstimate {
            status,
            index: best,
            point: surf.points()[best],
            normal: surf.normals()[best],
            force: forces[best],
            residual: (r2 / model.nv().max(1) as f64).sqrt(),
            planar,
            ranking,
        })
    }
}

/// Non-negative least squares over the pyramid's generators by projected
/// gradient descent on the small quadratic (k = 8), then the residual.
fn friction_fit(
    c: &Vector3<f64>,
    n: &Vector3<f64>,
    mu: f64,
    s: &Vector6<f64>,
    g: &Matrix6<f64>,
    t2: f64,
) -> (f64, Vector3<f64>) {
    let (t1, t2v) = crate::spatial::tangent_basis(n);
    let mut f = SMatrix::<f64, 3, SIDES>::zeros();
    for k in 0..SIDES {
        let th = std::f64::consts::TAU * k as f64 / SIDES as f64;
        f.set_column(k, &(-n + (t1 * th.cos() + t2v * th.sin()) * mu));
    }
    let mut e = SMatrix::<f64, 3, 6>::zeros();
    e.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&Matrix3::identity());
    e.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-hat(c)));
    let p = e * g * e.transpose();
    // The unconstrained optimum; when it is inside the cone it is the answer.
    let es = e * s;
    if let Some(pinv) = p.try_inverse() {
        let fl = pinv * es;
        let fn_ = -fl.dot(n);
        if fn_ >= 0.0 && (fl + n * fn_).norm() <= mu * fn_ {
            return (t2 - es.dot(&fl), fl);
        }
    }
    let q: SMatrix<f64, SIDES, SIDES> = f.transpose() * p * f;
    let b: SVector<f64, SIDES> = f.transpose() * es;
    // Minimize alpha^T Q alpha - 2 b^T alpha over alpha >= 0.
    let lip = q.diagonal().sum().max(1e-300);
    let mut alpha = SVector::<f64, SIDES>::zeros();
    for _ in 0..200 {
        let grad = q * alpha - b;
        let next = (alpha - grad / lip).map(|x| x.max(0.0));
        let done = (next - alpha).amax() <= 1e-14 * (1.0 + alpha.amax());
        alpha = next;
        if done {
            break;
        }
    }
    let r2 = t2 - 2.0 * b.dot(&alpha) + (alpha.transpose() * q * alpha)[(0, 0)];
    (r2, f * alpha)
}
