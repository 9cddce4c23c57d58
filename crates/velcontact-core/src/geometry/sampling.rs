//! Sampling primitives and meshes into a surface, with true normals.

use std::collections::HashMap;
use std::f64::consts::PI;

use nalgebra::{Isometry3, Point3, Vector3};

use super::mesh::TriMesh;
use super::pieces::Piece;
use super::surface_builder::SurfaceBuilder;
use crate::rng::SplitMix64;

/// How samples are placed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum SamplingMode {
    /// Deterministic, evenly spread: grids on flat faces, Fibonacci lattices
    /// on spheres, rings on disks, subdivided triangles on meshes.
    #[default]
    Even,
    /// Uniform by area, seeded (`SamplingOptions::seed`).
    Random,
}

/// Sampling options. Give `spacing` (m) or `count` (total samples over the
/// link's faces); with neither, 2000 samples.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SamplingOptions {
    /// Target distance between neighbouring samples (m).
    pub spacing: Option<f64>,
    /// Target number of face samples over the whole surface.
    pub count: Option<usize>,
    /// Even or random placement.
    pub mode: SamplingMode,
    /// Seed of [`SamplingMode::Random`].
    pub seed: u64,
    /// On meshes: interpolate area-weighted vertex normals instead of using
    /// face normals.
    pub smooth_normals: bool,
    /// On meshes: edges whose dihedral angle exceeds this (rad) are sharp and
    /// get edge samples with both face normals.
    pub sharp_angle: f64,
}

impl Default for SamplingOptions {
    fn default() -> Self {
        Self {
            spacing: None,
            count: None,
            mode: SamplingMode::Even,
            seed: 0,
            smooth_normals: false,
            sharp_angle: 20f64.to_radians(),
        }
    }
}

impl SamplingOptions {
    /// The spacing to use for a surface of total face `area` (m^2).
    pub(crate) fn resolve_spacing(&self, area: f64) -> f64 {
        match (self.spacing, self.count) {
            (Some(s), _) => s,
            (None, Some(n)) => (area / n.max(1) as f64).sqrt(),
            (None, None) => (area / 2000.0).sqrt(),
        }
    }
}

/// One collision element, placed in the link frame, ready to sample.
pub(crate) enum Element<'a> {
    Box { half: Vector3<f64> },
    Sphere { radius: f64 },
    Cylinder { radius: f64, length: f64 },
    Capsule { radius: f64, length: f64 },
    Mesh { mesh: &'a TriMesh },
}

impl Element<'_> {
    /// Face area (m^2).
    pub fn area(&self) -> f64 {
        match self {
            Element::Box { half: h } => 8.0 * (h.x * h.y + h.y * h.z + h.x * h.z),
            Element::Sphere { radius: r } => 4.0 * PI * r * r,
            Element::Cylinder {
                radius: r,
                length: l,
            } => 2.0 * PI * r * l + 2.0 * PI * r * r,
            Element::Capsule {
                radius: r,
                length: l,
            } => 2.0 * PI * r * l + 4.0 * PI * r * r,
            Element::Mesh { mesh } => mesh.triangles.iter().map(|t| tri_area(mesh, t)).sum(),
        }
    }
}

fn tri_area(m: &TriMesh, t: &[u32; 3]) -> f64 {
    let [a, b, c] = t.map(|k| m.vertices[k as usize]);
    0.5 * (b - a).cross(&(c - a)).norm()
}

/// Samples `el` (geometry frame placed at `origin` in the link frame) into
/// `b` with `spacing`, and records its exact pieces.
pub(crate) fn sample_element(
    b: &mut SurfaceBuilder,
    el: &Element<'_>,
    origin: &Isometry3<f64>,
    element: u32,
    spacing: f64,
    opts: &SamplingOptions,
    rng: &mut SplitMix64,
) {
    let p = |v: Vector3<f64>| (origin * Point3::from(v)).coords;
    let r = |v: Vector3<f64>| origin.rotation * v;
    let random = opts.mode == SamplingMode::Random;
    let n_of = |len: f64| ((len / spacing).ceil() as usize).max(1);
    match *el {
        Element::Box { half } => {
            for k in 0..3 {
                let (i, j) = ((k + 1) % 3, (k + 2) % 3);
                for s in [-1.0, 1.0] {
                    let mut n = Vector3::zeros();
                    n[k] = s;
                    let (ni, nj) = (n_of(2.0 * half[i]), n_of(2.0 * half[j]));
                    let area = 4.0 * half[i] * half[j];
                    let total = ni * nj;
                    for m in 0..total {
                        let (u, w) = if random {
                            (rng.uniform(), rng.uniform())
                        } else {
                            (
                                ((m % ni) as f64 + 0.5) / ni as f64,
                                ((m / ni) as f64 + 0.5) / nj as f64,
                            )
                        };
                        let mut c = Vector3::zeros();
                        c[k] = s * half[k];
                        c[i] = (2.0 * u - 1.0) * half[i];
                        c[j] = (2.0 * w - 1.0) * half[j];
                        b.face(p(c), r(n), area / total as f64, element);
                    }
                    // Two triangles per face, counter-clockwise seen from outside.
                    let corner = |a: f64, bb: f64| {
                        let mut c = Vector3::zeros();
                        c[k] = s * half[k];
                        c[i] = a * half[i];
                        c[j] = bb * half[j];
                        p(c)
                    };
                    let (c00, c10, c11, c01) = (
                        corner(-1.0, -1.0),
                        corner(1.0, -1.0),
                        corner(1.0, 1.0),
                        corner(-1.0, 1.0),
                    );
                    let tris = if s > 0.0 {
                        [[c00, c10, c11], [c00, c11, c01]]
                    } else {
                        [[c00, c11, c10], [c00, c01, c11]]
                    };
                    for t in tris {
                        b.pieces.push(Piece::Triangle {
                            vertices: t,
                            normal: r(n),
                            element,
                        });
                    }
                }
            }
            // Edges: along axis k at (s_i h_i, s_j h_j), normals s_i e_i and s_j e_j.
            for k in 0..3 {
                let (i, j) = ((k + 1) % 3, (k + 2) % 3);
                for si in [-1.0, 1.0] {
                    for sj in [-1.0, 1.0] {
                        let (mut ni, mut nj) = (Vector3::zeros(), Vector3::zeros());
                        ni[i] = si;
                        nj[j] = sj;
                        let m = n_of(2.0 * half[k]);
                        let at = |t: f64| {
                            let mut c = Vector3::zeros();
                            c[i] = si * half[i];
                            c[j] = sj * half[j];
                            c[k] = t * half[k];
                            c
                        };
                        for q in 0..m {
                            let t = 2.0 * (q as f64 + 0.5) / m as f64 - 1.0;
                            b.cone(p(at(t)), &[r(ni), r(nj)], 2.0 * half[k] / m as f64, element);
                        }
                        b.pieces.push(Piece::Edge {
                            ends: [p(at(-1.0)), p(at(1.0))],
                            normals: [r(ni), r(nj)],
                            element,
                        });
                    }
                }
            }
            for sx in [-1.0, 1.0] {
                for sy in [-1.0, 1.0] {
                    for sz in [-1.0, 1.0] {
                        let c = Vector3::new(sx * half.x, sy * half.y, sz * half.z);
                        b.cone(
                            p(c),
                            &[
                                r(Vector3::x() * sx),
                                r(Vector3::y() * sy),
                                r(Vector3::z() * sz),
                            ],
                            0.0,
                            element,
                        );
                    }
                }
            }
        }
        Element::Sphere { radius } => {
            let n = ((4.0 * PI * radius * radius / (spacing * spacing)).ceil() as usize).max(12);
            for (k, u) in sphere_dirs(n, random, rng).into_iter().enumerate() {
                let _ = k;
                b.face(
                    p(u * radius),
                    r(u),
                    4.0 * PI * radius * radius / n as f64,
                    element,
                );
            }
            b.pieces.push(Piece::Sphere {
                center: p(Vector3::zeros()),
                radius,
                axis: None,
                element,
            });
        }
        Element::Cylinder { radius, length } => {
            cylinder_side(b, radius, length, spacing, random, rng, &p, &r, element);
            for s in [-1.0, 1.0] {
                let z = s * length / 2.0;
                let n = Vector3::z() * s;
                let nr = n_of(radius);
                let ring_w = radius / nr as f64;
                for i in 0..nr {
                    let rho = (i as f64 + 0.5) * ring_w;
                    let m = ((2.0 * PI * rho / spacing).ceil() as usize).max(1);
                    let ring_area = PI * ring_w * ring_w * ((i + 1) * (i + 1) - i * i) as f64;
                    for q in 0..m {
                        let (rr, th) = if random {
                            (radius * rng.uniform().sqrt(), 2.0 * PI * rng.uniform())
                        } else {
                            (rho, 2.0 * PI * (q as f64 + 0.5 * (i % 2) as f64) / m as f64)
                        };
                        b.face(
                            p(Vector3::new(rr * th.cos(), rr * th.sin(), z)),
                            r(n),
                            ring_area / m as f64,
                            element,
                        );
                    }
                }
                let m = ((2.0 * PI * radius / spacing).ceil() as usize).max(8);
                for q in 0..m {
                    let th = 2.0 * PI * (q as f64 + 0.5) / m as f64;
                    let radial = Vector3::new(th.cos(), th.sin(), 0.0);
                    b.cone(
                        p(Vector3::new(radius * th.cos(), radius * th.sin(), z)),
                        &[r(radial), r(n)],
                        2.0 * PI * radius / m as f64,
                        element,
                    );
                }
                b.pieces.push(Piece::Disk {
                    center: p(Vector3::new(0.0, 0.0, z)),
                    normal: r(n),
                    radius,
                    element,
                });
                b.pieces.push(Piece::Rim {
                    pose: *origin,
                    radius,
                    z,
                    element,
                });
            }
            b.pieces.push(Piece::CylinderSide {
                pose: *origin,
                radius,
                length,
                element,
            });
        }
        Element::Capsule { radius, length } => {
            cylinder_side(b, radius, length, spacing, random, rng, &p, &r, element);
            let n = ((4.0 * PI * radius * radius / (spacing * spacing)).ceil() as usize).max(24);
            for s in [-1.0, 1.0] {
                let dirs: Vec<Vector3<f64>> = sphere_dirs(n, random, rng)
                    .into_iter()
                    .filter(|u| u.z * s > 0.0)
                    .collect();
                let w = 2.0 * PI * radius * radius / dirs.len().max(1) as f64;
                for u in dirs {
                    b.face(
                        p(u * radius + Vector3::z() * (s * length / 2.0)),
                        r(u),
                        w,
                        element,
                    );
                }
                b.pieces.push(Piece::Sphere {
                    center: p(Vector3::z() * (s * length / 2.0)),
                    radius,
                    axis: Some(r(Vector3::z() * s)),
                    element,
                });
            }
            b.pieces.push(Piece::CylinderSide {
                pose: *origin,
                radius,
                length,
                element,
            });
        }
        Element::Mesh { mesh } => sample_mesh(b, mesh, origin, element, spacing, opts, rng),
    }
}

/// Unit directions: a Fibonacci lattice (even) or uniform random.
fn sphere_dirs(n: usize, random: bool, rng: &mut SplitMix64) -> Vec<Vector3<f64>> {
    let golden = PI * (3.0 - 5f64.sqrt());
    (0..n)
        .map(|k| {
            let (z, phi) = if random {
                (2.0 * rng.uniform() - 1.0, 2.0 * PI * rng.uniform())
            } else {
                (1.0 - 2.0 * (k as f64 + 0.5) / n as f64, golden * k as f64)
            };
            let s = (1.0 - z * z).max(0.0).sqrt();
            Vector3::new(s * phi.cos(), s * phi.sin(), z)
        })
        .collect()
}

#[allow(clippy::too_many_arguments)]
fn cylinder_side(
    b: &mut SurfaceBuilder,
    radius: f64,
    length: f64,
    spacing: f64,
    random: bool,
    rng: &mut SplitMix64,
    p: &dyn Fn(Vector3<f64>) -> Vector3<f64>,
    r: &dyn Fn(Vector3<f64>) -> Vector3<f64>,
    element: u32,
) {
    let nt = ((2.0 * PI * radius / spacing).ceil() as usize).max(8);
    let nz = ((length / spacing).ceil() as usize).max(1);
    let w = 2.0 * PI * radius * length / (nt * nz) as f64;
    for k in 0..nt * nz {
        let (th, z) = if random {
            (2.0 * PI * rng.uniform(), (rng.uniform() - 0.5) * length)
        } else {
            let (i, j) = (k % nt, k / nt);
            (
                2.0 * PI * (i as f64 + 0.5 * ((j % 2) as f64 + 1.0)) / nt as f64,
                ((j as f64 + 0.5) / nz as f64 - 0.5) * length,
            )
        };
        let n = Vector3::new(th.cos(), th.sin(), 0.0);
        b.face(p(n * radius + Vector3::z() * z), r(n), w, element);
    }
}

fn sample_mesh(
    b: &mut SurfaceBuilder,
    mesh: &TriMesh,
    origin: &Isometry3<f64>,
    element: u32,
    spacing: f64,
    opts: &SamplingOptions,
    rng: &mut SplitMix64,
) {
    let p = |v: Vector3<f64>| (origin * Point3::from(v)).coords;
    let r = |v: Vector3<f64>| origin.rotation * v;
    let scale = mesh
        .vertices
        .iter()
        .fold(0.0f64, |m, v| m.max(v.amax()))
        .max(1e-9);
    let min_area = 1e-14 * scale * scale;
    let mut good = Vec::new();
    let mut face_n = Vec::new();
    for t in &mesh.triangles {
        let [a, bb, c] = t.map(|k| mesh.vertices[k as usize]);
        let cr = (bb - a).cross(&(c - a));
        if 0.5 * cr.norm() <= min_area || t[0] == t[1] || t[1] == t[2] || t[0] == t[2] {
            b.degenerate_triangles += 1;
            continue;
        }
        good.push(*t);
        face_n.push(cr.normalize());
    }
    let mut vert_n = vec![Vector3::zeros(); mesh.vertices.len()];
    if opts.smooth_normals {
        for (t, n) in good.iter().zip(&face_n) {
            let area = tri_area(mesh, t);
            for &k in t {
                vert_n[k as usize] += n * area;
            }
        }
        for n in &mut vert_n {
            *n = n.try_normalize(1e-300).unwrap_or_else(Vector3::z);
        }
    }
    let normal_at = |ti: usize, w: [f64; 3]| -> Vector3<f64> {
        if opts.smooth_normals {
            let t = good[ti];
            (vert_n[t[0] as usize] * w[0]
                + vert_n[t[1] as usize] * w[1]
                + vert_n[t[2] as usize] * w[2])
                .try_normalize(1e-300)
                .unwrap_or(face_n[ti])
        } else {
            face_n[ti]
        }
    };
    let point_at = |ti: usize, w: [f64; 3]| -> Vector3<f64> {
        let t = good[ti];
        mesh.vertices[t[0] as usize] * w[0]
            + mesh.vertices[t[1] as usize] * w[1]
            + mesh.vertices[t[2] as usize] * w[2]
    };
    if opts.mode == SamplingMode::Random {
        let areas: Vec<f64> = good.iter().map(|t| tri_area(mesh, t)).collect();
        let total: f64 = areas.iter().sum();
        let n = ((total / (spacing * spacing)).round() as usize).max(1);
        let mut cdf = Vec::with_capacity(areas.len());
        let mut acc = 0.0;
        for a in &areas {
            acc += a;
            cdf.push(acc);
        }
        for _ in 0..n {
            let u = rng.uniform() * total;
            let ti = cdf.partition_point(|&c| c < u).min(good.len() - 1);
            let (mut s, mut t) = (rng.uniform(), rng.uniform());
            if s + t > 1.0 {
                s = 1.0 - s;
                t = 1.0 - t;
            }
            let w = [1.0 - s - t, s, t];
            b.face(
                p(point_at(ti, w)),
                r(normal_at(ti, w)),
                total / n as f64,
                element,
            );
        }
    } else {
        // Even: systematic sampling by area. Triangle `t` is owed
        // `area_t / spacing^2` samples (a fraction for a small one); the
        // running sum of what is owed, rounded, gives each triangle its
        // share, so the total is `area / spacing^2` however the mesh is
        // triangulated (long thin CAD triangles get few, not one each or
        // `(longest / spacing)^2`). Within a triangle the samples follow the
        // R2 low-discrepancy sequence folded onto it, offset by the running
        // sum so that neighbouring small triangles do not all take their
        // sample at the same place.
        let spacing2 = spacing * spacing;
        let (mut owed, mut taken) = (0.0f64, 0usize);
        const A1: f64 = 0.754_877_666_246_692_8; // 1 / plastic number
        const A2: f64 = 0.569_840_290_998_053_2; // its square
        for ti in 0..good.len() {
            let area = tri_area(mesh, &good[ti]);
            owed += area / spacing2;
            let upto = owed.round() as usize;
            let k = upto.saturating_sub(taken);
            if k == 0 {
                continue;
            }
            let offset = owed.fract();
            let w_each = area / k as f64;
            for q in 0..k {
                let x = q as f64 + 0.5 + offset;
                let (mut s, mut t) = ((x * A1).fract(), (x * A2).fract());
                if s + t > 1.0 {
                    s = 1.0 - s;
                    t = 1.0 - t;
                }
                let w = [1.0 - s - t, s, t];
                b.face(p(point_at(ti, w)), r(normal_at(ti, w)), w_each, element);
            }
            taken = upto;
        }
    }
    for (t, n) in good.iter().zip(&face_n) {
        b.pieces.push(Piece::Triangle {
            vertices: t.map(|k| p(mesh.vertices[k as usize])),
            normal: r(*n),
            element,
        });
    }
    // Sharp convex edges get edge samples with both face normals.
    let mut edge_faces: HashMap<(u32, u32), Vec<usize>> = HashMap::new();
    for (ti, t) in good.iter().enumerate() {
        for k in 0..3 {
            let (u, v) = (t[k], t[(k + 1) % 3]);
            edge_faces.entry((u.min(v), u.max(v))).or_default().push(ti);
        }
    }
    let cos_sharp = opts.sharp_angle.cos();
    let mut edges: Vec<_> = edge_faces
        .into_iter()
        .filter(|(_, f)| f.len() == 2)
        .collect();
    edges.sort_unstable_by_key(|(e, _)| *e);
    let (mut edge_owed, mut edge_taken) = (0.0f64, 0usize);
    for ((u, v), f) in edges {
        let (n1, n2) = (face_n[f[0]], face_n[f[1]]);
        if n1.dot(&n2) >= cos_sharp {
            continue;
        }
        let (pu, pv) = (mesh.vertices[u as usize], mesh.vertices[v as usize]);
        // Convex when the far corner of the second face lies behind the first face.
        let far = good[f[1]]
            .iter()
            .copied()
            .find(|&k| k != u && k != v)
            .unwrap_or(u);
        if (mesh.vertices[far as usize] - pu).dot(&n1) >= -1e-12 * scale {
            continue;
        }
        // Systematic by length, as the faces are by area: short sharp
        // edges share samples instead of taking one each.
        let len = (pv - pu).norm();
        edge_owed += len / spacing;
        let upto = edge_owed.round() as usize;
        let m = upto.saturating_sub(edge_taken);
        edge_taken = upto;
        for q in 0..m {
            let s = (q as f64 + 0.5) / m as f64;
            b.cone(
                p(pu + (pv - pu) * s),
                &[r(n1), r(n2)],
                len / m as f64,
                element,
            );
        }
        b.pieces.push(Piece::Edge {
            ends: [p(pu), p(pv)],
            normals: [r(n1), r(n2)],
            element,
        });
    }
}
