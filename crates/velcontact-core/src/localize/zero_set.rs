//! Exact zero sets of the normal velocity on a surface's pieces.
//!
//! `c_n(c) = n . (v + w x c)` is affine in `c` wherever the normal is
//! constant, so on a flat triangle its zero set is a segment (marching
//! triangles), on a planar outline segment a point, on a disk a chord; on a
//! sphere about `o` it is the great circle `n . (v + w x o) = 0`, and on a
//! cylinder side (axis z, `c = (r cos t, r sin t, z)`) the curve
//! `z(t) = -(v_x cos t + v_y sin t) / (w_y cos t - w_x sin t)`. At a convex
//! edge with normals `n1, n2` a point is a candidate where
//! `(n1 . u)(n2 . u) <= 0` for its velocity `u`, an interval of the edge.
//! None of this depends on a threshold or on the sample density.

use nalgebra::{Isometry3, Point3, Vector3};

use crate::geometry::kernels::dot_cols;
use crate::geometry::{Piece, Surface};
use crate::spatial::{Twist, transform_twist_inverse};

/// The exact zero set: points (link frame) with the normal at which
/// `c_n = 0`, joined by segments into polylines; a point in no segment is
/// isolated (the planar case).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ZeroSet {
    /// Points on the zero set (m, link frame).
    pub points: Vec<Vector3<f64>>,
    /// The unit normal at each point for which `c_n = 0`.
    pub normals: Vec<Vector3<f64>>,
    /// Collision element of each point.
    pub elements: Vec<u32>,
    /// The index of the surface piece ([`Surface::pieces`]) each point lies
    /// on: whether it is on a face or on an edge, with the edge's normals.
    pub pieces: Vec<u32>,
    /// Index pairs of points joined by the zero set.
    pub segments: Vec<[u32; 2]>,
    /// Pieces skipped because `c_n` vanishes on the whole piece (pure
    /// translation along a face, or an unobservable face).
    pub degenerate_pieces: usize,
    /// The piece that points pushed now lie on (set while extracting).
    current_piece: u32,
}

impl ZeroSet {
    /// Empties the set, keeping its buffers.
    pub fn clear(&mut self) {
        self.points.clear();
        self.normals.clear();
        self.elements.clear();
        self.pieces.clear();
        self.segments.clear();
        self.degenerate_pieces = 0;
    }

    fn push(&mut self, c: Vector3<f64>, n: Vector3<f64>, e: u32) -> u32 {
        self.points.push(c);
        self.normals.push(n);
        self.elements.push(e);
        self.pieces.push(self.current_piece);
        (self.points.len() - 1) as u32
    }

    fn seg(&mut self, a: u32, b: u32) {
        self.segments.push([a, b]);
    }

    /// Keeps the points for which `keep(i)` holds and the segments between
    /// kept points; `remap` is scratch.
    pub(crate) fn retain(&mut self, keep: impl Fn(&ZeroSet, usize) -> bool, remap: &mut Vec<u32>) {
        remap.clear();
        let mut w = 0u32;
        for i in 0..self.points.len() {
            if keep(self, i) {
                remap.push(w);
                w += 1;
            } else {
                remap.push(u32::MAX);
            }
        }
        let mut k = 0;
        for i in 0..self.points.len() {
            if remap[i] != u32::MAX {
                self.points[k] = self.points[i];
                self.normals[k] = self.normals[i];
                self.elements[k] = self.elements[i];
                self.pieces[k] = self.pieces[i];
                k += 1;
            }
        }
        self.points.truncate(k);
        self.normals.truncate(k);
        self.elements.truncate(k);
        self.pieces.truncate(k);
        self.segments.retain_mut(|s| {
            let (a, b) = (remap[s[0] as usize], remap[s[1] as usize]);
            *s = [a, b];
            a != u32::MAX && b != u32::MAX
        });
    }

    /// Keeps the parts of the zero set where `g(point, normal) > 0`: the
    /// points where it holds, and the segments between them; a segment
    /// with one end kept is cut where `g` crosses zero, interpolated
    /// linearly (exact on flat faces, where `g` is affine along it), so the
    /// kept part ends where the test does, not at the last sample.
    /// `vals` and `remap` are scratch.
    pub(crate) fn retain_cut(
        &mut self,
        g: impl Fn(&Vector3<f64>, &Vector3<f64>) -> f64,
        vals: &mut Vec<f64>,
        remap: &mut Vec<u32>,
    ) {
        let n0 = self.points.len();
        vals.clear();
        vals.extend((0..n0).map(|i| g(&self.points[i], &self.normals[i])));
        for k in 0..self.segments.len() {
            let [a, b] = self.segments[k];
            let (va, vb) = (vals[a as usize], vals[b as usize]);
            if (va > 0.0) == (vb > 0.0) {
                continue;
            }
            let u = va / (va - vb);
            let (pa, pb) = (self.points[a as usize], self.points[b as usize]);
            let (na, nb) = (self.normals[a as usize], self.normals[b as usize]);
            let n = (na * (1.0 - u) + nb * u)
                .try_normalize(1e-300)
                .unwrap_or(na);
            self.current_piece = self.pieces[a as usize];
            let m = self.push(pa + (pb - pa) * u, n, self.elements[a as usize]);
            self.segments[k] = if va > 0.0 { [a, m] } else { [m, b] };
        }
        let v = &*vals;
        self.retain(|_, i| i >= n0 || v[i] > 0.0, remap);
    }

    /// Total length of the segments (m).
    pub fn length(&self) -> f64 {
        self.segments
            .iter()
            .map(|s| (self.points[s[1] as usize] - self.points[s[0] as usize]).norm())
            .sum()
    }
}

#[inline]
fn cn(t: &Twist, c: &Vector3<f64>, n: &Vector3<f64>) -> f64 {
    n.dot(&(t.linear + t.angular.cross(c)))
}

/// Extracts the zero set of `twist` on every piece of `surface` into `out`
/// (cleared first). `tiny` (m/s) is the magnitude under which `c_n` counts
/// as zero at a vertex. Points outside the surface's restrictions are
/// dropped, and pieces the motion cannot observe are skipped.
pub fn extract(surface: &Surface, twist: &Twist, tiny: f64, out: &mut ZeroSet) {
    let (mut vals, mut remap) = (Vec::new(), Vec::new());
    extract_with(surface, twist, tiny, out, &mut vals, &mut remap);
}

/// [`extract`] with caller-owned scratch (allocation-free once grown).
pub(crate) fn extract_with(
    surface: &Surface,
    twist: &Twist,
    tiny: f64,
    out: &mut ZeroSet,
    vals: &mut Vec<f64>,
    remap: &mut Vec<u32>,
) {
    out.clear();
    let fine = surface.spacing() * 0.5;
    // `c_n` at the corners of the flat pieces, in one vectorized pass: a
    // piece whose corners all keep one sign, clear of `tiny` and of the
    // rounding by which `a . V` and `n . (v + w x c)` differ (1e-9 of the
    // largest point speed, far above it), has no zero set and is skipped.
    // The pieces kept recompute `c_n` at their corners as `n . (v + w x c)`,
    // so that the zero set is the same, to the bit, as without the skip.
    let v = twist.to_vector();
    let va = [v[0], v[1], v[2], v[3], v[4], v[5]];
    let piece_rows = &surface.piece_rows;
    let nrows = piece_rows.len();
    if vals.len() != nrows {
        // Every entry is written before it is read: resized only when the
        // size changes, so that a steady loop does not clear it.
        vals.clear();
        vals.resize(nrows, 0.0);
    }
    dot_cols(piece_rows.cols(), &va, 0, nrows, vals);
    let margin = tiny + 1e-9 * (twist.linear.norm() + twist.angular.norm() * surface.radius());
    for (p, piece) in surface.pieces().iter().enumerate() {
        out.current_piece = p as u32;
        let rows = piece_rows.rows_of(p);
        if !rows.is_empty() && piece_rows.may_skip(p) {
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for &c in &vals[rows] {
                lo = lo.min(c);
                hi = hi.max(c);
            }
            if lo > margin || hi < -margin {
                continue;
            }
        }
        match piece {
            Piece::Triangle {
                vertices,
                normal,
                element,
            } => {
                let f = vertices.map(|v| cn(twist, &v, normal));
                if f.iter().all(|x| x.abs() <= tiny) || !observable(surface, vertices, normal) {
                    out.degenerate_pieces += 1;
                    continue;
                }
                let mut pts = [Vector3::zeros(); 3];
                let mut k = 0;
                for e in 0..3 {
                    let (a, b) = (e, (e + 1) % 3);
                    let (fa, fb) = (f[a], f[b]);
                    if fa.abs() <= tiny && k < 3 {
                        // A vertex on the zero set: take it once (as edge start).
                        if !pts[..k].iter().any(|p| (p - vertices[a]).norm() < 1e-15) {
                            pts[k] = vertices[a];
                            k += 1;
                        }
                    } else if fa * fb < 0.0 && fb.abs() > tiny && k < 3 {
                        let s = fa / (fa - fb);
                        pts[k] = vertices[a] + (vertices[b] - vertices[a]) * s;
                        k += 1;
                    }
                }
                if k >= 2 {
                    let i0 = out.push(pts[0], *normal, *element);
                    let i1 = out.push(pts[1], *normal, *element);
                    out.seg(i0, i1);
                } else if k == 1 {
                    out.push(pts[0], *normal, *element);
                }
            }
            Piece::Segment {
                ends,
                normal,
                element,
            } => {
                let (f0, f1) = (cn(twist, &ends[0], normal), cn(twist, &ends[1], normal));
                if f0.abs() <= tiny && f1.abs() <= tiny {
                    out.degenerate_pieces += 1;
                } else if f0 * f1 <= 0.0 {
                    let s = if (f0 - f1).abs() > 0.0 {
                        f0 / (f0 - f1)
                    } else {
                        0.5
                    };
                    out.push(ends[0] + (ends[1] - ends[0]) * s, *normal, *element);
                }
            }
            Piece::Edge {
                ends,
                normals,
                element,
            } => {
                let active = observable_normals(surface, ends, normals);
                edge_zero_set(twist, ends, active, *element, tiny, out);
            }
            Piece::Sphere {
                center,
                radius,
                axis,
                element,
            } => {
                let u = twist.linear + twist.angular.cross(center);
                if u.norm() <= tiny {
                    out.degenerate_pieces += 1;
                    continue;
                }
                let d = u.normalize();
                let e1 = d
                    .cross(&if d.x.abs() < 0.9 {
                        Vector3::x()
                    } else {
                        Vector3::y()
                    })
                    .normalize();
                let e2 = d.cross(&e1);
                let m = ((2.0 * std::f64::consts::PI * radius / fine).ceil() as usize).max(48);
                let mut prev: Option<u32> = None;
                let mut first: Option<u32> = None;
                for k in 0..m {
                    let phi = 2.0 * std::f64::consts::PI * k as f64 / m as f64;
                    let n = e1 * phi.cos() + e2 * phi.sin();
                    if axis.is_some_and(|a| n.dot(&a) < 0.0) {
                        prev = None;
                        continue;
                    }
                    let i = out.push(center + n * *radius, n, *element);
                    if let Some(p) = prev {
                        out.seg(p, i);
                    }
                    if k == 0 {
                        first = Some(i);
                    }
                    if k == m - 1 && axis.is_none() {
                        if let Some(f) = first {
                            out.seg(i, f);
                        }
                    }
                    prev = Some(i);
                }
            }
            Piece::CylinderSide {
                pose,
                radius,
                length,
                element,
            } => {
                let tc = transform_twist_inverse(pose, twist);
                let m = ((2.0 * std::f64::consts::PI * radius / fine).ceil() as usize).max(96);
                let (v, w) = (tc.linear, tc.angular);
                let mut prev: Option<(u32, f64)> = None;
                let mut first: Option<(u32, f64)> = None;
                for k in 0..=m {
                    let th = 2.0 * std::f64::consts::PI * k as f64 / m as f64;
                    let (s, c) = th.sin_cos();
                    let num = -(v.x * c + v.y * s);
                    let den = w.y * c - w.x * s;
                    let z = if den.abs() > 1e-300 {
                        num / den
                    } else {
                        f64::INFINITY
                    };
                    if z.is_nan()
                        || z.abs() > length / 2.0
                        || (den.abs() <= tiny / radius.max(1e-300) && num.abs() <= tiny)
                    {
                        prev = None;
                        continue;
                    }
                    if k == m {
                        // Closes the loop onto the first point.
                        if let (Some((p, dp)), Some((f, df))) = (prev, first) {
                            if dp.signum() == df.signum() {
                                out.seg(p, f);
                            }
                        }
                        break;
                    }
                    let n_c = Vector3::new(c, s, 0.0);
                    let p = pose * Point3::new(radius * c, radius * s, z);
                    let i = out.push(p.coords, pose.rotation * n_c, *element);
                    if let Some((pi, pd)) = prev {
                        if pd.signum() == den.signum() {
                            out.seg(pi, i);
                        }
                    }
                    if k == 0 {
                        first = Some((i, den));
                    }
                    prev = Some((i, den));
                }
                // The same curve parametrized by z: c_n = A cos t + B sin t with
                // A = v_x + z w_y, B = v_y - z w_x, so t = atan2(-A, B) (+ pi).
                // This catches the steep (axial) parts the t grid misses.
                let nz = ((length / fine).ceil() as usize).max(24);
                for branch in [0.0, std::f64::consts::PI] {
                    let mut prev: Option<(u32, f64)> = None;
                    for j in 0..=nz {
                        let z = -length / 2.0 + length * j as f64 / nz as f64;
                        let (a, b) = (v.x + z * w.y, v.y - z * w.x);
                        if a.hypot(b) <= tiny {
                            prev = None;
                            continue;
                        }
                        let th = (-a).atan2(b) + branch;
                        let (s, c) = th.sin_cos();
                        let p = pose * Point3::new(radius * c, radius * s, z);
                        let i =
                            out.push(p.coords, pose.rotation * Vector3::new(c, s, 0.0), *element);
                        if let Some((pi, pt)) = prev {
                            let dth = (th - pt + std::f64::consts::PI)
                                .rem_euclid(2.0 * std::f64::consts::PI)
                                - std::f64::consts::PI;
                            if dth.abs() < 0.5 {
                                out.seg(pi, i);
                            }
                        }
                        prev = Some((i, th));
                    }
                }
            }
            Piece::Disk {
                center,
                normal,
                radius,
                element,
            } => {
                let e1 = normal
                    .cross(&if normal.x.abs() < 0.9 {
                        Vector3::x()
                    } else {
                        Vector3::y()
                    })
                    .normalize();
                let e2 = normal.cross(&e1);
                let f0 = cn(twist, center, normal);
                let (g1, g2) = (
                    normal.dot(&twist.angular.cross(&e1)),
                    normal.dot(&twist.angular.cross(&e2)),
                );
                let g = (g1 * g1 + g2 * g2).sqrt();
                if g * radius <= tiny {
                    if f0.abs() <= tiny {
                        out.degenerate_pieces += 1;
                    }
                    continue;
                }
                // Line f0 + x g1 + y g2 = 0 clipped to the disk.
                let dist = -f0 / g;
                if dist.abs() > *radius {
                    continue;
                }
                let foot = center + (e1 * g1 + e2 * g2) * (dist / g);
                let along = (e1 * -g2 + e2 * g1) / g;
                let half = (radius * radius - dist * dist).max(0.0).sqrt();
                let i0 = out.push(foot - along * half, *normal, *element);
                let i1 = out.push(foot + along * half, *normal, *element);
                out.seg(i0, i1);
            }
            Piece::Rim {
                pose,
                radius,
                z,
                element,
            } => {
                let axial = pose.rotation * (Vector3::z() * z.signum());
                let m = ((2.0 * std::f64::consts::PI * radius / fine).ceil() as usize).max(96);
                let mut prev: Option<u32> = None;
                for k in 0..=m {
                    let th = 2.0 * std::f64::consts::PI * k as f64 / m as f64;
                    let radial = pose.rotation * Vector3::new(th.cos(), th.sin(), 0.0);
                    let c = (pose * Point3::new(radius * th.cos(), radius * th.sin(), *z)).coords;
                    let both = [radial, axial];
                    let act = observable_normals(surface, &[c], &both);
                    match cone_zero_normal(twist, &c, act, tiny) {
                        Some(n) if k < m => {
                            let i = out.push(c, n, *element);
                            if let Some(p) = prev {
                                out.seg(p, i);
                            }
                            prev = Some(i);
                        }
                        _ => prev = None,
                    }
                }
            }
        }
    }
    apply_clip(surface, out, remap);
}

/// The normal of the cone `normals` at `c` with zero normal velocity, if any.
fn cone_zero_normal(
    t: &Twist,
    c: &Vector3<f64>,
    normals: &[Vector3<f64>],
    tiny: f64,
) -> Option<Vector3<f64>> {
    match normals {
        [] => None,
        [n] => (cn(t, c, n).abs() <= tiny).then_some(*n),
        [n1, n2, ..] => {
            let (f1, f2) = (cn(t, c, n1), cn(t, c, n2));
            if f1.abs() <= tiny && f2.abs() <= tiny {
                None
            } else if f1 * f2 <= 0.0 {
                (n1 * f2.abs() + n2 * f1.abs()).try_normalize(1e-300)
            } else {
                None
            }
        }
    }
}

/// Whether [`cone_zero_normal`] finds a normal, without normalizing it: a
/// vector's norm is at most 1e-300 exactly when its squared norm is 0 (the
/// smallest positive square, 5e-324, has a root of 2e-162).
fn cone_has_zero_normal(t: &Twist, c: &Vector3<f64>, normals: &[Vector3<f64>], tiny: f64) -> bool {
    match normals {
        [] => false,
        [n] => cn(t, c, n).abs() <= tiny,
        [n1, n2, ..] => {
            let (f1, f2) = (cn(t, c, n1), cn(t, c, n2));
            !(f1.abs() <= tiny && f2.abs() <= tiny)
                && f1 * f2 <= 0.0
                && (n1 * f2.abs() + n2 * f1.abs()).norm_squared() > 0.0
        }
    }
}

/// The cone normal with zero normal velocity at `c`, assuming one exists:
/// `n ~ |f2| n1 + |f1| n2` for `f_i = n_i . u`.
fn tangent_cone_normal(t: &Twist, c: &Vector3<f64>, normals: &[Vector3<f64>]) -> Vector3<f64> {
    match normals {
        [n1, n2, ..] => {
            let (f1, f2) = (cn(t, c, n1), cn(t, c, n2));
            (n1 * f2.abs() + n2 * f1.abs())
                .try_normalize(1e-300)
                .unwrap_or(*n1)
        }
        [n] => *n,
        [] => Vector3::z(),
    }
}

fn edge_zero_set(
    t: &Twist,
    ends: &[Vector3<f64>; 2],
    normals: &[Vector3<f64>],
    element: u32,
    tiny: f64,
    out: &mut ZeroSet,
) {
    let len = (ends[1] - ends[0]).norm();
    if len < 1e-15 {
        // A planar corner: a point.
        if let Some(n) = cone_zero_normal(t, &ends[0], normals, tiny) {
            out.push(ends[0], n, element);
        }
        return;
    }
    // f_i(s) is linear along the edge: find the sub-intervals where a cone
    // normal has c_n = 0, splitting at the zeros of each f_i.
    let at = |s: f64| ends[0] + (ends[1] - ends[0]) * s;
    // Each zero `f0 / (f0 - f1)` of a sign change lies in [0, 1] (rounding
    // is monotone), so the cuts are 0, the zeros in order, and 1.
    let mut zeros = [1.0; 2];
    let mut nz = 0;
    for n in normals.iter().take(2) {
        let (f0, f1) = (cn(t, &ends[0], n), cn(t, &ends[1], n));
        if f0 * f1 < 0.0 {
            zeros[nz] = f0 / (f0 - f1);
            nz += 1;
        }
    }
    if zeros[1] < zeros[0] {
        zeros.swap(0, 1);
    }
    let all = [0.0, zeros[0], zeros[1], 1.0];
    let cuts = match nz {
        0 => &[0.0, 1.0][..],
        1 => &all[..3],
        _ => &all[..],
    };
    let (g1, g2) = match normals {
        [n1, n2, ..] => (
            [cn(t, &ends[0], n1), cn(t, &ends[1], n1)],
            [cn(t, &ends[0], n2), cn(t, &ends[1], n2)],
        ),
        _ => ([0.0; 2], [0.0; 2]),
    };
    // f_i(s) = g_i[0] + s (g_i[1] - g_i[0]).
    let f = |g: &[f64; 2], s: f64| g[0] + s * (g[1] - g[0]);
    for w in cuts.windows(2) {
        let (a, b) = (w[0], w[1]);
        if b - a <= 1e-12 {
            continue;
        }
        let mid = at(0.5 * (a + b));
        if !cone_has_zero_normal(t, &mid, normals, tiny) {
            continue;
        }
        // The positions are exact for any sampling (the edge is straight);
        // the points are there for the normal, which turns along the
        // interval: `n ~ (1 - u) n1 + u n2` with `u = |f1| / (|f1| + |f2|)`.
        // Sample `u` uniformly, at most 1/8 apart (about 11 degrees on a
        // right-angled edge), independent of the edge's length; `s(u)`
        // solves `(1 - u)|f1(s)| = u |f2(s)|`, linear in `s` as both keep
        // their sign inside the interval.
        let sm = 0.5 * (a + b);
        let (sg1, sg2) = (f(&g1, sm).signum(), f(&g2, sm).signum());
        let u_at = |s: f64| {
            let (h1, h2) = ((sg1 * f(&g1, s)).max(0.0), (sg2 * f(&g2, s)).max(0.0));
            if h1 + h2 > 0.0 { h1 / (h1 + h2) } else { 0.5 }
        };
        let (ua, ub) = (u_at(a), u_at(b));
        let k = if normals.len() >= 2 {
            ((ub - ua).abs() * EDGE_NORMAL_STEPS).ceil().max(1.0) as usize
        } else {
            1
        };
        let (d1, d2) = (sg1 * (g1[1] - g1[0]), sg2 * (g2[1] - g2[0]));
        let (e1, e2) = (sg1 * g1[0], sg2 * g2[0]);
        let s_of = |q: usize| {
            if q == 0 {
                return a;
            }
            if q == k {
                return b;
            }
            let u = ua + (ub - ua) * q as f64 / k as f64;
            // (1 - u)(e1 + s d1) = u (e2 + s d2).
            let den = (1.0 - u) * d1 - u * d2;
            let s = (u * e2 - (1.0 - u) * e1) / den;
            if s.is_finite() {
                s.clamp(a, b)
            } else {
                a + (b - a) * q as f64 / k as f64
            }
        };
        let mut prev = None;
        for q in 0..=k {
            let sq = s_of(q);
            let c = at(sq);
            // The cone normal with c_n = 0, from the affine f_i.
            let n = match normals {
                [n1, n2, ..] => (n1 * f(&g2, sq).abs() + n2 * f(&g1, sq).abs())
                    .try_normalize(1e-300)
                    .unwrap_or(*n1),
                _ => tangent_cone_normal(t, &c, normals),
            };
            let i = out.push(c, n, element);
            if let Some(p) = prev {
                out.seg(p, i);
            }
            prev = Some(i);
        }
    }
}

/// Edge zero sets are sampled at `1 / EDGE_NORMAL_STEPS` steps of the
/// cone parameter `u` (see [`edge_zero_set`]).
const EDGE_NORMAL_STEPS: f64 = 8.0;

/// The normals (at most two) that the motion can observe at `pts`, as a
/// part of `normals` (not a copy: copying them into a fixed array at a
/// variable index stalled the loads that read it back).
fn observable_normals<'a>(
    surface: &Surface,
    pts: &[Vector3<f64>],
    normals: &'a [Vector3<f64>; 2],
) -> &'a [Vector3<f64>] {
    let seen = |n: &Vector3<f64>| observable(surface, pts, n);
    match (seen(&normals[0]), seen(&normals[1])) {
        (true, true) => &normals[..],
        (true, false) => &normals[..1],
        (false, true) => &normals[1..],
        (false, false) => &[],
    }
}

fn observable(surface: &Surface, pts: &[Vector3<f64>], n: &Vector3<f64>) -> bool {
    pts.iter().any(|c| {
        surface.row_observable(
            &crate::spatial::normal_velocity_row(c, n),
            crate::geometry::OBSERVABLE_TOL,
        )
    })
}

/// Drops points outside the surface's restrictions, and their segments.
fn apply_clip(surface: &Surface, out: &mut ZeroSet, remap: &mut Vec<u32>) {
    if surface.clip().is_empty() {
        return;
    }
    out.retain(
        |z, i| {
            surface
                .clip()
                .iter()
                .all(|r| r.keeps(&z.points[i], &z.normals[i], z.elements[i]))
        },
        remap,
    );
}

/// Maps zero-set points to the world with `pose_world_link`.
pub fn to_world(zs: &ZeroSet, pose_world_link: &Isometry3<f64>) -> Vec<Vector3<f64>> {
    zs.points
        .iter()
        .map(|p| (pose_world_link * Point3::from(*p)).coords)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::SamplingOptions;
    use crate::model::CollisionShape;
    use nalgebra::Vector6;

    /// Skipping the flat pieces whose corners keep one sign changes nothing,
    /// to the bit: on a box, the same box under planar motion (whose
    /// unobservable triangles count as degenerate and are never skipped),
    /// and a mesh; for random twists, pure translations (whole faces at
    /// zero) and rotations about axes through corners.
    #[test]
    fn skipping_pieces_leaves_the_zero_set_unchanged() {
        let o = |spacing: f64| SamplingOptions {
            spacing: Some(spacing),
            ..Default::default()
        };
        let boxed = Surface::from_shape(
            &CollisionShape::Box {
                size: Vector3::new(0.2, 0.02, 0.04),
            },
            &Isometry3::translation(0.03, 0.0, 0.1),
            &o(0.003),
        )
        .unwrap();
        let mut planar = boxed.clone();
        let e = |k: usize| Vector6::from_fn(|i, _| f64::from(i == k));
        planar.mark_unobservable(&[e(0), e(1), e(5)], 1e-9);
        let mesh = crate::geometry::octahedron(0.05);
        let meshed = Surface::from_mesh(&mesh, &o(0.004)).unwrap();
        let mut rng = crate::rng::SplitMix64::new(9);
        let (mut skipped, mut kept) = (0usize, 0usize);
        for s in [boxed, planar, meshed] {
            assert!(s.piece_rows.any_skippable());
            let mut full = s.clone();
            full.piece_rows.disable_skips();
            let corner = s.pieces().iter().find_map(|p| match p {
                Piece::Edge { ends, .. } => Some(ends[0]),
                _ => None,
            });
            let mut twists: Vec<Twist> = (0..60)
                .map(|_| {
                    Twist::new(
                        Vector3::from_fn(|_, _| rng.normal()),
                        Vector3::from_fn(|_, _| rng.normal()),
                    )
                })
                .collect();
            for k in 0..3 {
                twists.push(Twist::new(e(k).fixed_rows::<3>(0).into(), Vector3::zeros()));
                // A rotation about an axis through a corner.
                let w = Vector3::from_fn(|i, _| f64::from(i == k) + 0.3);
                let c = corner.unwrap();
                twists.push(Twist::new(-w.cross(&c), w));
            }
            for tw in &twists {
                let tiny = 1e-12 * (tw.linear.norm() + tw.angular.norm() * s.radius());
                let (mut a, mut b) = (ZeroSet::default(), ZeroSet::default());
                extract(&s, tw, tiny, &mut a);
                extract(&full, tw, tiny, &mut b);
                let bits = |z: &ZeroSet| -> Vec<u64> {
                    z.points
                        .iter()
                        .chain(&z.normals)
                        .flat_map(|p| p.iter().map(|x| x.to_bits()).collect::<Vec<_>>())
                        .collect()
                };
                assert_eq!(bits(&a), bits(&b));
                assert_eq!(a.segments, b.segments);
                assert_eq!(a.elements, b.elements);
                assert_eq!(a.degenerate_pieces, b.degenerate_pieces);
                // How many pieces the test skips.
                let v = tw.to_vector();
                let va = [v[0], v[1], v[2], v[3], v[4], v[5]];
                let n = s.piece_rows.len();
                let mut vals = vec![0.0; n];
                dot_cols(s.piece_rows.cols(), &va, 0, n, &mut vals);
                for p in 0..s.pieces().len() {
                    let r = s.piece_rows.rows_of(p);
                    if s.piece_rows.may_skip(p) && !r.is_empty() {
                        let pos = vals[r.clone()].iter().all(|&x| x > 0.0);
                        let neg = vals[r].iter().all(|&x| x < 0.0);
                        if pos || neg {
                            skipped += 1;
                        } else {
                            kept += 1;
                        }
                    }
                }
            }
        }
        // The test has pieces of both kinds.
        assert!(skipped > 100 && kept > 100, "{skipped} {kept}");
    }

    /// The cheap test agrees with finding the normal, on random cones and
    /// on the edge cases: both ends at zero, one at zero, opposite normals.
    #[test]
    fn cone_zero_test_agrees_with_the_normal() {
        let mut rng = crate::rng::SplitMix64::new(4);
        let mut r3 = || Vector3::from_fn(|_, _| rng.normal());
        let z = Vector3::zeros();
        let mut agree = 0;
        for k in 0..2000 {
            let (n1, mut n2) = (r3().normalize(), r3().normalize());
            if k % 10 == 0 {
                n2 = -n1;
            }
            let c = r3() * 0.1;
            let t = match k % 4 {
                0 => Twist::new(z, z),
                1 => Twist::new(r3(), z),
                _ => Twist::new(r3(), r3()),
            };
            for tiny in [0.0, 1e-12, 0.5] {
                for normals in [&[][..], &[n1][..], &[n1, n2][..]] {
                    let a = cone_has_zero_normal(&t, &c, normals, tiny);
                    assert_eq!(a, cone_zero_normal(&t, &c, normals, tiny).is_some());
                    agree += usize::from(a);
                }
            }
        }
        assert!(agree > 1000, "{agree}");
    }
}
