//! Batch kinematics over a log of `T` configurations, parallel with rayon.
//!
//! Inputs are row-major `(T, nq)` buffers; outputs are row-major blocks per
//! step, written into a caller-provided buffer. Each rayon worker makes one
//! [`Data`] and reuses it across its steps. The result does not depend on
//! the thread count.

use nalgebra::Isometry3;
use rayon::prelude::*;

use super::Data;
use super::fk::forward_kinematics_unchecked;
use super::jacobian::{ReferenceFrame, check_base_twist, fill_jacobian, twist_unchecked};
use crate::model::{LinkId, Model};
use crate::spatial::Twist;
use crate::{Error, Result};

/// Steps per rayon task: enough work to amortize the scheduling.
const MIN_STEPS_PER_TASK: usize = 64;

fn steps(model: &Model, what: &str, qs: &[f64]) -> Result<usize> {
    let nq = model.nq();
    if nq == 0 {
        return Err(Error::InvalidArgument {
            what: what.into(),
            expected: "a model with movable joints".into(),
            got: "nq = 0".into(),
        });
    }
    if qs.len() % nq != 0 {
        return Err(Error::dim(
            what,
            format!("a multiple of nq = {nq} values (T, {nq})"),
            format!("{} values", qs.len()),
        ));
    }
    Ok(qs.len() / nq)
}

fn check_rows(model: &Model, what: &str, qs: &[f64]) -> Result<()> {
    let nq = model.nq();
    if let Some(i) = qs.iter().position(|v| !v.is_finite()) {
        return Err(Error::NonFinite {
            what: format!("{what}[{}, {}]", i / nq, i % nq),
            index: i,
            value: qs[i],
        });
    }
    Ok(())
}

fn check_out(what: &str, out: &[f64], t: usize, per: usize) -> Result<()> {
    if out.len() != t * per {
        return Err(Error::dim(
            what,
            format!("{} values ({t} steps x {per})", t * per),
            format!("{} values", out.len()),
        ));
    }
    Ok(())
}

fn check_opt_len<T>(what: &str, v: Option<&[T]>, t: usize) -> Result<()> {
    match v {
        Some(v) if v.len() != t => Err(Error::dim(
            what,
            format!("{t} entries, one per step"),
            format!("{} entries", v.len()),
        )),
        _ => Ok(()),
    }
}

fn write_pose(h: &Isometry3<f64>, o: &mut [f64]) {
    let m = h.to_homogeneous();
    for r in 0..4 {
        for c in 0..4 {
            o[4 * r + c] = m[(r, c)];
        }
    }
}

/// `H_world,link` for each row of `qs` (`(T, nq)` row-major), written to
/// `out` as `T` row-major 4x4 matrices (`16 T` values). `base_poses`, when
/// given, holds one `H_world,base` per step.
pub fn link_poses_batch(
    model: &Model,
    link: LinkId,
    qs: &[f64],
    base_poses: Option<&[Isometry3<f64>]>,
    out: &mut [f64],
) -> Result<()> {
    let t = steps(model, "q", qs)?;
    check_rows(model, "q", qs)?;
    check_opt_len("base_poses", base_poses, t)?;
    check_out("out", out, t, 16)?;
    let nq = model.nq();
    out.par_chunks_mut(16)
        .zip(qs.par_chunks(nq))
        .enumerate()
        .with_min_len(MIN_STEPS_PER_TASK)
        .for_each_init(
            || Data::new(model),
            |data, (i, (o, q))| {
                forward_kinematics_unchecked(model, data, q, base_poses.map(|b| &b[i]));
                write_pose(&data.link_pose(model, link), o);
            },
        );
    Ok(())
}

/// The Jacobian of `link` in `frame` for each row of `qs`, written to `out`
/// as `T` row-major `6 x nv` matrices.
pub fn link_jacobians_batch(
    model: &Model,
    link: LinkId,
    qs: &[f64],
    frame: ReferenceFrame,
    out: &mut [f64],
) -> Result<()> {
    let t = steps(model, "q", qs)?;
    check_rows(model, "q", qs)?;
    let (nq, nv) = (model.nq(), model.nv());
    check_out("out", out, t, 6 * nv)?;
    out.par_chunks_mut(6 * nv)
        .zip(qs.par_chunks(nq))
        .with_min_len(MIN_STEPS_PER_TASK)
        .for_each_init(
            || Data::new(model),
            |data, (o, q)| {
                forward_kinematics_unchecked(model, data, q, None);
                fill_jacobian(model, data, link, frame);
                for r in 0..6 {
                    for c in 0..nv {
                        o[r * nv + c] = data.jacobian[(r, c)];
                    }
                }
            },
        );
    Ok(())
}

/// The body twist of `link` (eq. 5, see [`link_twist`](super::link_twist))
/// for each step, written to `out` as `T` rows `[v; w]`.
pub fn link_twists_batch(
    model: &Model,
    link: LinkId,
    qs: &[f64],
    qds: &[f64],
    base_poses: Option<&[Isometry3<f64>]>,
    base_twists: Option<&[Twist]>,
    out: &mut [f64],
) -> Result<()> {
    let t = steps(model, "q", qs)?;
    if qds.len() != qs.len() {
        return Err(Error::dim(
            "qd",
            format!("shape ({t}, {}) like q", model.nq()),
            format!("{} values", qds.len()),
        ));
    }
    check_rows(model, "q", qs)?;
    check_rows(model, "qd", qds)?;
    check_opt_len("base_poses", base_poses, t)?;
    check_opt_len("base_twists", base_twists, t)?;
    if let Some(bt) = base_twists {
        for (i, b) in bt.iter().enumerate() {
            check_base_twist(model, Some(b)).map_err(|e| match e {
                Error::NonFinite { index, value, .. } => Error::NonFinite {
                    what: format!("base_twists[{i}]"),
                    index,
                    value,
                },
                e => e,
            })?;
        }
    }
    check_out("out", out, t, 6)?;
    let nq = model.nq();
    out.par_chunks_mut(6)
        .zip(qs.par_chunks(nq).zip(qds.par_chunks(nq)))
        .enumerate()
        .with_min_len(MIN_STEPS_PER_TASK)
        .for_each_init(
            || Data::new(model),
            |data, (i, (o, (q, qd)))| {
                forward_kinematics_unchecked(model, data, q, base_poses.map(|b| &b[i]));
                let tw = twist_unchecked(model, data, link, qd, base_twists.map(|b| &b[i]));
                o.copy_from_slice(tw.to_vector().as_slice());
            },
        );
    Ok(())
}
