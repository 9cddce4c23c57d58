//! numpy input validation: shapes, dtype coercion and contiguity, with
//! errors that name the argument and the expected shape.

use std::borrow::Cow;

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use numpy::{AllowTypeChange, PyArrayLikeDyn, PyUntypedArrayMethods};
use pyo3::prelude::*;
use velcontact_core::spatial::Twist;

use crate::errors::{invalid, shape, to_py};

/// A float64 array argument of any shape (lists and integer arrays are
/// converted, as `np.asarray(x, dtype=np.float64)` would).
pub type AnyArray<'py> = PyArrayLikeDyn<'py, f64, AllowTypeChange>;

fn fmt_shape(s: &[usize]) -> String {
    match s {
        [n] => format!("shape ({n},)"),
        _ => format!(
            "shape ({})",
            s.iter()
                .map(|d| d.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// The shape and a C-ordered copy-if-needed view of the data.
pub fn data<'a>(a: &'a AnyArray<'_>) -> (Vec<usize>, Cow<'a, [f64]>) {
    let s = a.shape().to_vec();
    let view = a.as_array();
    let d = match view.to_slice() {
        Some(sl) => Cow::Borrowed(sl),
        None => Cow::Owned(view.iter().copied().collect()),
    };
    (s, d)
}

/// A 1-D array of exactly `n` values.
pub fn vector<'a>(what: &str, a: &'a AnyArray<'_>, n: usize) -> PyResult<Cow<'a, [f64]>> {
    let (s, d) = data(a);
    if s.as_slice() != [n] {
        return Err(shape(what, &format!("shape ({n},)"), fmt_shape(&s)));
    }
    Ok(d)
}

/// `n` contact flags from any 1-D array that casts to bool (bools, ints,
/// floats: non-zero is true); NaN is an error naming `what`.
pub fn flags(what: &str, a: &AnyArray<'_>, n: usize) -> PyResult<Vec<bool>> {
    let d = vector(what, a, n)?;
    velcontact_core::error::check_finite(what, &d).map_err(to_py)?;
    Ok(d.iter().map(|&x| x != 0.0).collect())
}

/// Contact flags from any 1-D array that casts to bool, of any length
/// (the series' length is taken from it).
pub fn flags_any(what: &str, a: &AnyArray<'_>) -> PyResult<Vec<bool>> {
    let (s, _) = data(a);
    if s.len() != 1 {
        return Err(shape(what, "shape (T,)", fmt_shape(&s)));
    }
    flags(what, a, s[0])
}

/// A 2-D array with `n` columns; returns `(rows, data)`.
pub fn rows<'a>(what: &str, a: &'a AnyArray<'_>, n: usize) -> PyResult<(usize, Cow<'a, [f64]>)> {
    let (s, d) = data(a);
    if s.len() != 2 || s[1] != n {
        return Err(shape(what, &format!("shape (T, {n})"), fmt_shape(&s)));
    }
    Ok((s[0], d))
}

fn pose_from_values(what: &str, v: &[f64], is_matrix: bool) -> PyResult<Isometry3<f64>> {
    velcontact_core::error::check_finite(what, v).map_err(to_py)?;
    if is_matrix {
        let m = Matrix3::new(v[0], v[1], v[2], v[4], v[5], v[6], v[8], v[9], v[10]);
        let bottom = [v[12], v[13], v[14], v[15]];
        if bottom != [0.0, 0.0, 0.0, 1.0] {
            return Err(invalid(
                what,
                "a homogeneous matrix with last row [0, 0, 0, 1]",
                format!("{bottom:?}"),
            ));
        }
        let err = (m.transpose() * m - Matrix3::identity()).abs().max();
        if err > 1e-6 || m.determinant() < 0.0 {
            return Err(invalid(
                what,
                "a rotation block with R^T R = I and det R = +1",
                format!("|R^T R - I| = {err:.2e}, det {:.3}", m.determinant()),
            ));
        }
        let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m));
        Ok(Isometry3::from_parts(
            Translation3::new(v[3], v[7], v[11]),
            rot,
        ))
    } else {
        let q = nalgebra::Quaternion::new(v[6], v[3], v[4], v[5]);
        let n = q.norm();
        if (n - 1.0).abs() > 1e-6 {
            return Err(invalid(
                what,
                "a unit quaternion [qx, qy, qz, qw] (norm 1 within 1e-6)",
                format!("norm {n:.9}"),
            ));
        }
        Ok(Isometry3::from_parts(
            Translation3::new(v[0], v[1], v[2]),
            UnitQuaternion::new_normalize(q),
        ))
    }
}

/// A pose `(4, 4)` world-from-frame matrix or `(7,)` `[x, y, z, qx, qy, qz, qw]`.
pub fn pose(what: &str, a: &AnyArray<'_>) -> PyResult<Isometry3<f64>> {
    let (s, d) = data(a);
    match s.as_slice() {
        [4, 4] => pose_from_values(what, &d, true),
        [7] => pose_from_values(what, &d, false),
        _ => Err(shape(
            what,
            "shape (4, 4) or (7,) [x, y, z, qx, qy, qz, qw]",
            fmt_shape(&s),
        )),
    }
}

/// `T` poses: `(T, 4, 4)` or `(T, 7)`.
pub fn poses(what: &str, a: &AnyArray<'_>, t: usize) -> PyResult<Vec<Isometry3<f64>>> {
    let (s, d) = data(a);
    let (per, matrix) = match s.as_slice() {
        [n, 4, 4] if *n == t => (16, true),
        [n, 7] if *n == t => (7, false),
        _ => {
            return Err(shape(
                what,
                &format!("shape ({t}, 4, 4) or ({t}, 7)"),
                fmt_shape(&s),
            ));
        }
    };
    d.chunks(per)
        .enumerate()
        .map(|(i, c)| pose_from_values(&format!("{what}[{i}]"), c, matrix))
        .collect()
}

/// A twist `(6,)` `[v; w]`.
pub fn twist(what: &str, a: &AnyArray<'_>) -> PyResult<Twist> {
    let d = vector(what, a, 6)?;
    Twist::try_from_slice(what, &d).map_err(to_py)
}

/// `T` twists `(T, 6)`.
pub fn twists(what: &str, a: &AnyArray<'_>, t: usize) -> PyResult<Vec<Twist>> {
    let (n, d) = rows(what, a, 6)?;
    if n != t {
        return Err(shape(
            what,
            &format!("shape ({t}, 6)"),
            format!("shape ({n}, 6)"),
        ));
    }
    d.chunks(6)
        .enumerate()
        .map(|(i, c)| Twist::try_from_slice(&format!("{what}[{i}]"), c).map_err(to_py))
        .collect()
}

/// A 3-vector point.
pub fn point(what: &str, a: &AnyArray<'_>) -> PyResult<Vector3<f64>> {
    let d = vector(what, a, 3)?;
    velcontact_core::error::check_finite(what, &d).map_err(to_py)?;
    Ok(Vector3::new(d[0], d[1], d[2]))
}
