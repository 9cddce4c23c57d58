//! Triangle meshes: loading STL, OBJ and COLLADA files (mesh-loader),
//! merging duplicate vertices, and orienting normals outward.

use std::collections::HashMap;
use std::path::Path;

use nalgebra::Vector3;

use crate::{Error, Result};

/// An indexed triangle mesh (m), triangles counter-clockwise seen from outside.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TriMesh {
    /// Vertex positions.
    pub vertices: Vec<Vector3<f64>>,
    /// Vertex indices per triangle.
    pub triangles: Vec<[u32; 3]>,
}

impl TriMesh {
    /// A mesh from vertices and triangles, checking indices and values.
    pub fn new(vertices: Vec<Vector3<f64>>, triangles: Vec<[u32; 3]>) -> Result<Self> {
        crate::error::check_finite_points("vertices", vertices.iter().map(|v| v.as_slice()))?;
        let n = vertices.len() as u32;
        for (i, t) in triangles.iter().enumerate() {
            if let Some(bad) = t.iter().find(|&&k| k >= n) {
                return Err(Error::InvalidArgument {
                    what: format!("triangles[{i}]"),
                    expected: format!("vertex indices below {n}"),
                    got: format!("{bad}"),
                });
            }
        }
        Ok(Self {
            vertices,
            triangles,
        })
    }

    /// Merges vertices closer than `tol` (m) and drops unused ones.
    pub fn merge_duplicates(&mut self, tol: f64) {
        let key = |v: &Vector3<f64>| {
            [
                (v.x / tol).round() as i64,
                (v.y / tol).round() as i64,
                (v.z / tol).round() as i64,
            ]
        };
        let mut map: HashMap<[i64; 3], u32> = HashMap::new();
        let mut verts = Vec::new();
        let remap: Vec<u32> = self
            .vertices
            .iter()
            .map(|v| {
                *map.entry(key(v)).or_insert_with(|| {
                    verts.push(*v);
                    (verts.len() - 1) as u32
                })
            })
            .collect();
        for t in &mut self.triangles {
            for k in t.iter_mut() {
                *k = remap[*k as usize];
            }
        }
        self.vertices = verts;
    }

    /// Signed volume (positive when triangles wind counter-clockwise seen
    /// from outside); meaningful for closed meshes.
    pub fn signed_volume(&self) -> f64 {
        self.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|k| self.vertices[k as usize]);
                a.dot(&b.cross(&c)) / 6.0
            })
            .sum()
    }

    /// Whether every edge is shared by exactly two triangles.
    pub fn is_closed(&self) -> bool {
        let mut count: HashMap<(u32, u32), u32> = HashMap::new();
        for t in &self.triangles {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                *count.entry((a.min(b), a.max(b))).or_default() += 1;
            }
        }
        !count.is_empty() && count.values().all(|&c| c == 2)
    }

    /// Reverses every triangle's winding when the mesh is closed and its
    /// signed volume is negative, so normals point outward. Returns whether
    /// it flipped.
    pub fn orient_outward(&mut self) -> bool {
        if self.is_closed() && self.signed_volume() < 0.0 {
            for t in &mut self.triangles {
                t.swap(1, 2);
            }
            true
        } else {
            false
        }
    }
}

/// Loads a mesh file (STL, OBJ or COLLADA, by extension), scales it per
/// axis, merges duplicate vertices (mesh-loader splits them per face) and
/// orients a closed mesh outward.
pub fn load_mesh(path: &Path, scale: &Vector3<f64>) -> Result<TriMesh> {
    // The reader panics on some malformed files (a COLLADA whose triangles
    // index a vertex source it could not read): an error naming the file,
    // not a crash of the caller.
    let loaded = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        mesh_loader::Loader::default().load(path)
    }));
    let scene = match loaded {
        Ok(r) => r.map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?,
        Err(_) => {
            return Err(Error::invalid(
                format!("mesh {}", path.display()),
                "a mesh file the reader can parse",
                "one it fails on (malformed)",
            ));
        }
    };
    let mut vertices = Vec::new();
    let mut triangles = Vec::new();
    for m in &scene.meshes {
        let base = vertices.len() as u32;
        vertices.extend(m.vertices.iter().map(|v| {
            Vector3::new(
                f64::from(v[0]) * scale.x,
                f64::from(v[1]) * scale.y,
                f64::from(v[2]) * scale.z,
            )
        }));
        triangles.extend(
            m.faces
                .iter()
                .map(|f| [f[0] + base, f[1] + base, f[2] + base]),
        );
    }
    if triangles.is_empty() {
        return Err(Error::InvalidArgument {
            what: format!("mesh {}", path.display()),
            expected: "at least one triangle".into(),
            got: "none".into(),
        });
    }
    let mut mesh = TriMesh::new(vertices, triangles)?;
    let ext = mesh.vertices.iter().fold(0.0f64, |m, v| m.max(v.amax()));
    mesh.merge_duplicates((ext * 1e-9).max(1e-12));
    // A negative scale mirrors the mesh: restore the winding.
    if scale.x * scale.y * scale.z < 0.0 {
        for t in &mut mesh.triangles {
            t.swap(1, 2);
        }
    }
    mesh.orient_outward();
    Ok(mesh)
}

/// A regular octahedron of circumradius `r` (m) about the origin, for tests.
#[cfg(test)]
pub(crate) fn octahedron(r: f64) -> TriMesh {
    let v = |x: f64, y: f64, z: f64| Vector3::new(x, y, z);
    TriMesh::new(
        vec![
            v(r, 0.0, 0.0),
            v(-r, 0.0, 0.0),
            v(0.0, r, 0.0),
            v(0.0, -r, 0.0),
            v(0.0, 0.0, r),
            v(0.0, 0.0, -r),
        ],
        vec![
            [0, 2, 4],
            [2, 1, 4],
            [1, 3, 4],
            [3, 0, 4],
            [2, 0, 5],
            [1, 2, 5],
            [3, 1, 5],
            [0, 3, 5],
        ],
    )
    .expect("a valid mesh")
}
