//! Solving loop-closure constraints for the passive joints.
//!
//! Each closure `k` requires `r_k(q) = p_{A,k}(q) - p_{B,k}(q) = 0` for two
//! link-fixed points, in the base frame. Stacking the closures gives
//! `r(q) in R^{3m}` and its Jacobian `C(q) = dr/dq = J_{p,A} - J_{p,B}`
//! (world-aligned point Jacobians, see
//! [`link_point_jacobian`](super::link_point_jacobian)). With `q = (q_a, q_p)`
//! split into actuated and passive entries:
//!
//! * positions: Gauss-Newton on `q_p`,
//!   `(C_p^T C_p + lambda I) dq_p = -C_p^T r`, with a backtracking line search
//!   and a tiny `lambda`, so redundant rows (a planar loop's out-of-plane
//!   row) and near-singular poses are handled;
//! * velocities: `C qd = 0`, so `qd_p = -(C_p^T C_p)^{-1} C_p^T C_a qd_a`.

use nalgebra::{DMatrix, DVector, Isometry3, Vector3};

use super::Data;
use super::fk::forward_kinematics_unchecked;
use crate::model::{LinkId, Model};
use crate::{Error, Result};

/// How a loop-closure position solve ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LoopSolution {
    /// Gauss-Newton iterations used.
    pub iterations: usize,
    /// Final residual norm `|r(q)|` (m).
    pub residual: f64,
}

/// `sign * R_WL`-aligned point Jacobian of `point` on `link`, added into
/// `rows` (3 rows, nv columns) of `out`.
fn add_point_jacobian(
    model: &Model,
    data: &Data,
    link: LinkId,
    point: &Vector3<f64>,
    sign: f64,
    out: &mut DMatrix<f64>,
    row: usize,
) -> Vector3<f64> {
    let pw = data.link_pose(model, link) * nalgebra::Point3::from(*point);
    let mut b = model.link(link).body;
    while b != 0 {
        let j = &model.joints[b - 1];
        let h = &data.body_poses[b];
        let a = h.rotation * j.axis.as_ref();
        let v = if j.is_rotational() {
            a.cross(&(pw.coords - h.translation.vector))
        } else {
            a
        };
        let (col, m) = j.column();
        for k in 0..3 {
            out[(row + k, col)] += sign * m * v[k];
        }
        b = j.parent_body;
    }
    pw.coords
}

/// Fills `data.lc_res` and `data.lc_jac` at the configuration of the last FK.
fn constraint(model: &Model, data: &mut Data) -> f64 {
    let mut jac = std::mem::replace(&mut data.lc_jac, DMatrix::zeros(0, 0));
    jac.fill(0.0);
    for (k, lc) in model.loops.iter().enumerate() {
        let pa = add_point_jacobian(model, data, lc.link_a, &lc.point_a, 1.0, &mut jac, 3 * k);
        let pb = add_point_jacobian(model, data, lc.link_b, &lc.point_b, -1.0, &mut jac, 3 * k);
        let r = pa - pb;
        for i in 0..3 {
            data.lc_res[3 * k + i] = r[i];
        }
    }
    data.lc_jac = jac;
    data.lc_res.norm()
}

/// Solves `A x = b` in place for the small symmetric positive definite
/// `A` (Cholesky); `b` becomes `x`. Returns false if `A` is not SPD.
fn cholesky_solve(a: &mut DMatrix<f64>, b: &mut DVector<f64>) -> bool {
    let n = a.nrows();
    for j in 0..n {
        let mut d = a[(j, j)];
        for k in 0..j {
            d -= a[(j, k)] * a[(j, k)];
        }
        if d <= 0.0 || !d.is_finite() {
            return false;
        }
        let d = d.sqrt();
        a[(j, j)] = d;
        for i in j + 1..n {
            let mut s = a[(i, j)];
            for k in 0..j {
                s -= a[(i, k)] * a[(j, k)];
            }
            a[(i, j)] = s / d;
        }
    }
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= a[(i, k)] * b[k];
        }
        b[i] = s / a[(i, i)];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= a[(k, i)] * b[k];
        }
        b[i] = s / a[(i, i)];
    }
    true
}

/// Forms `(C_p^T C_p + lambda I)` in `lc_normal` and `C_p^T y` in `lc_rhs`.
fn normal_equations(model: &Model, data: &mut Data, y: &DVector<f64>, rel_damping: f64) {
    let np = model.passive.len();
    let mut trace = 0.0;
    for (a, &ia) in model.passive.iter().enumerate() {
        for (b, &ib) in model.passive.iter().enumerate() {
            let mut s = 0.0;
            for r in 0..data.lc_jac.nrows() {
                s += data.lc_jac[(r, ia)] * data.lc_jac[(r, ib)];
            }
            data.lc_normal[(a, b)] = s;
        }
        trace += data.lc_normal[(a, a)];
        let mut g = 0.0;
        for r in 0..data.lc_jac.nrows() {
            g += data.lc_jac[(r, ia)] * y[r];
        }
        data.lc_rhs[a] = g;
    }
    let lambda = rel_damping * trace / np.max(1) as f64 + 1e-300;
    for a in 0..np {
        data.lc_normal[(a, a)] += lambda;
    }
}

fn no_loops() -> Error {
    Error::InvalidArgument {
        what: "model".into(),
        expected: "loop closures (Model::with_loop_closure)".into(),
        got: "none declared".into(),
    }
}

/// Solves the passive entries of `q` (length `nq`) in place so that every
/// loop closes to within `tol` (m), starting from their current values
/// (warm start: pass the previous solution). Actuated entries are not
/// changed. Allocation-free.
///
/// Errors: [`Error::NoConvergence`] when the residual stays above `tol`
/// after `max_iter` iterations (the loop cannot close at these actuated
/// positions, or the start is on the wrong branch).
pub fn solve_loop_positions(
    model: &Model,
    data: &mut Data,
    q: &mut [f64],
    tol: f64,
    max_iter: usize,
) -> Result<LoopSolution> {
    data.check(model)?;
    model.check_q("q", q)?;
    if model.loops.is_empty() {
        return Err(no_loops());
    }
    let ident = Isometry3::identity();
    forward_kinematics_unchecked(model, data, q, Some(&ident));
    let mut res = constraint(model, data);
    for it in 0..max_iter {
        if res <= tol {
            return Ok(LoopSolution {
                iterations: it,
                residual: res,
            });
        }
        let y = std::mem::replace(&mut data.lc_res, DVector::zeros(0));
        normal_equations(model, data, &y, 1e-12);
        data.lc_res = y;
        let mut normal = std::mem::replace(&mut data.lc_normal, DMatrix::zeros(0, 0));
        let mut rhs = std::mem::replace(&mut data.lc_rhs, DVector::zeros(0));
        let ok = cholesky_solve(&mut normal, &mut rhs);
        data.lc_normal = normal;
        if !ok {
            data.lc_rhs = rhs;
            break;
        }
        // Backtracking: accept the first step length that lowers |r|.
        let mut step = 1.0;
        let mut accepted = false;
        let mut trial = std::mem::take(&mut data.q_trial);
        for _ in 0..30 {
            trial.copy_from_slice(q);
            for (a, &i) in model.passive.iter().enumerate() {
                trial[i] -= step * rhs[a];
            }
            forward_kinematics_unchecked(model, data, &trial, Some(&ident));
            let r = constraint(model, data);
            if r < res {
                q.copy_from_slice(&trial);
                res = r;
                accepted = true;
                break;
            }
            step *= 0.5;
        }
        data.q_trial = trial;
        data.lc_rhs = rhs;
        if !accepted {
            // Restore the residual and Jacobian at q and stop: no descent.
            forward_kinematics_unchecked(model, data, q, Some(&ident));
            res = constraint(model, data);
            if res <= tol {
                return Ok(LoopSolution {
                    iterations: it + 1,
                    residual: res,
                });
            }
            return Err(Error::NoConvergence {
                what: "loop closure".into(),
                residual: res,
                iterations: it + 1,
                tolerance: tol,
            });
        }
    }
    if res <= tol {
        return Ok(LoopSolution {
            iterations: max_iter,
            residual: res,
        });
    }
    Err(Error::NoConvergence {
        what: "loop closure".into(),
        residual: res,
        iterations: max_iter,
        tolerance: tol,
    })
}

/// Fills the passive entries of `qd` so that the loops stay closed,
/// `C(q) qd = 0`, given the actuated entries; `q` must already satisfy the
/// closures (see [`solve_loop_positions`]). Leaves forward kinematics at `q`
/// (identity base) in `data`.
pub fn solve_loop_velocities(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    qd: &mut [f64],
) -> Result<()> {
    data.check(model)?;
    model.check_q("q", q)?;
    model.check_q("qd", qd)?;
    if model.loops.is_empty() {
        return Err(no_loops());
    }
    forward_kinematics_unchecked(model, data, q, Some(&Isometry3::identity()));
    constraint(model, data);
    for &i in &model.passive {
        qd[i] = 0.0;
    }
    // y = C_a qd_a (passive entries are zero), stored in lc_res.
    for r in 0..data.lc_jac.nrows() {
        let mut s = 0.0;
        for (c, v) in qd.iter().enumerate() {
            s += data.lc_jac[(r, c)] * v;
        }
        data.lc_res[r] = s;
    }
    let y = std::mem::replace(&mut data.lc_res, DVector::zeros(0));
    normal_equations(model, data, &y, 1e-14);
    data.lc_res = y;
    let mut normal = std::mem::replace(&mut data.lc_normal, DMatrix::zeros(0, 0));
    let mut rhs = std::mem::replace(&mut data.lc_rhs, DVector::zeros(0));
    let ok = cholesky_solve(&mut normal, &mut rhs);
    data.lc_normal = normal;
    if ok {
        for (a, &i) in model.passive.iter().enumerate() {
            qd[i] = -rhs[a];
        }
    }
    data.lc_rhs = rhs;
    if ok {
        Ok(())
    } else {
        Err(Error::InvalidArgument {
            what: "q".into(),
            expected: "a configuration where the passive joints are determined by the loops".into(),
            got: "a singular loop-closure Jacobian".into(),
        })
    }
}
