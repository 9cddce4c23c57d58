//! The analytic planar solutions: the rectangle of eq. 10-12 and the
//! general outline through the instantaneous centre of rotation (Fig. 1).

use nalgebra::Vector2;

use crate::spatial::Twist2;

/// The contact on the paper's rectangular link (eq. 10-12) of width `d`,
/// faces `y = +-d/2` for `x = |l|` in `[0, length]`, under the planar body
/// twist `[v_x, v_y, w_z]`.
///
/// With `c = [|l|, sgn(l) d/2]` and `n = [0, sgn(l)]`, eq. 11 gives
/// `c_n = sgn(l) (v_y + |l| w_z)`, zero at `|l| = -v_y / w_z` on both faces
/// (the printed eq. 12, `l = +- v_y / w_z`, has the sign the wrong way
/// round; see `docs/ERRATA.md`). It is valid when `0 <= |l| <= length`.
/// Returns the points on both faces, or with `twist_before` only the face
/// where `c_n(t0-) > 0` (eq. 9). Empty when `w_z = 0` or `|l|` is outside
/// the link.
pub fn rectangle_contact(
    twist: &Twist2,
    width: f64,
    length: f64,
    twist_before: Option<&Twist2>,
) -> Vec<Vector2<f64>> {
    let (vy, wz) = (twist.linear.y, twist.angular);
    if wz == 0.0 || !wz.is_finite() || !vy.is_finite() {
        return Vec::new();
    }
    let l = -vy / wz;
    if !(0.0..=length).contains(&l) {
        return Vec::new();
    }
    [1.0, -1.0]
        .into_iter()
        .filter(|&s: &f64| match twist_before {
            None => true,
            Some(tb) => s * (tb.linear.y + l * tb.angular) > 0.0,
        })
        .map(|s| Vector2::new(l, s * width / 2.0))
        .collect()
}

/// The general planar solution on a polygonal outline (link frame,
/// counter-clockwise): the points where the outline's normal line passes
/// through the instantaneous centre of rotation `p = [-v_y, v_x] / w_z`,
/// equivalently where `c_n = n . (v + w_z e_z x c) = 0`. On each edge
/// `c_n` is affine, so the point is found exactly. With `twist_before`,
/// eq. 9 keeps the points with `c_n(t0-) > 0`.
pub fn outline_contacts(
    vertices: &[Vector2<f64>],
    twist: &Twist2,
    twist_before: Option<&Twist2>,
) -> Vec<Vector2<f64>> {
    let n = vertices.len();
    let mut out = Vec::new();
    if n < 2 {
        return out;
    }
    let cn = |t: &Twist2, c: &Vector2<f64>, nn: &Vector2<f64>| nn.dot(&t.point_velocity(c));
    for i in 0..n {
        let (p0, p1) = (vertices[i], vertices[(i + 1) % n]);
        let d = p1 - p0;
        let len = d.norm();
        if len == 0.0 {
            continue;
        }
        let nn = Vector2::new(d.y, -d.x) / len;
        let (f0, f1) = (cn(twist, &p0, &nn), cn(twist, &p1, &nn));
        if f0 * f1 > 0.0 || (f0 == 0.0 && f1 == 0.0) {
            continue;
        }
        let s = f0 / (f0 - f1);
        if s >= 1.0 && i + 1 < n {
            continue; // counted as the next edge's start
        }
        let c = p0 + d * s;
        if twist_before.is_none_or(|tb| cn(tb, &c, &nn) > 0.0) {
            out.push(c);
        }
    }
    out
}
