//! `velcontact.Surface`: samples of a link's surface.

use std::sync::Arc;

use nalgebra::{Vector2, Vector3, Vector6};
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use velcontact_core::geometry::{
    Restriction, SampleKind, SamplingMode, SamplingOptions, Surface as CoreSurface, TriMesh,
};

use crate::arrays::{AnyArray, data, rows};
use crate::errors::{IntoPy, invalid, shape};
use crate::robot::RobotModel;

/// Samples of a link's surface in the link frame: points, outward unit
/// normals, and the rows ``a = [n; c x n]`` with ``c_n = a . [v; w]``.
/// Edge and corner samples carry a cone of normals (``kinds``).
#[pyclass(module = "velcontact", frozen)]
pub struct Surface {
    pub(crate) inner: Arc<CoreSurface>,
}

pub(crate) fn vec3s<'py>(
    py: Python<'py>,
    v: impl ExactSizeIterator<Item = Vector3<f64>>,
) -> Bound<'py, PyArray2<f64>> {
    let n = v.len();
    let flat: Vec<f64> = v.flat_map(|p| [p.x, p.y, p.z]).collect();
    PyArray1::from_vec(py, flat)
        .reshape([n, 3])
        .expect("3 values per point")
}

fn points3(what: &str, a: &AnyArray<'_>) -> PyResult<Vec<Vector3<f64>>> {
    let (_, d) = rows(what, a, 3)?;
    Ok(d.chunks(3)
        .map(|c| Vector3::new(c[0], c[1], c[2]))
        .collect())
}

fn sampling(
    spacing: Option<f64>,
    count: Option<usize>,
    seed: u64,
    mode: &str,
    smooth_normals: bool,
) -> PyResult<SamplingOptions> {
    let mode = match mode {
        "even" => SamplingMode::Even,
        "random" => SamplingMode::Random,
        other => return Err(invalid("mode", "'even' or 'random'", format!("'{other}'"))),
    };
    if let Some(s) = spacing
        && !(s > 0.0 && s.is_finite())
    {
        return Err(invalid("spacing", "a positive length in m", format!("{s}")));
    }
    if count == Some(0) {
        return Err(invalid("count", "a positive number of samples", "0".into()));
    }
    Ok(SamplingOptions {
        spacing,
        count,
        seed,
        mode,
        smooth_normals,
        ..Default::default()
    })
}

impl Surface {
    fn wrap(s: CoreSurface) -> Self {
        Self { inner: Arc::new(s) }
    }
}

#[pymethods]
impl Surface {
    /// Samples the collision geometry of ``link`` (every ``<collision>``
    /// element, meshes resolved through the model's package directories),
    /// with a target ``spacing`` (m) or ``count``; default 2000 samples.
    /// Samples no motion of the link can see are marked unobservable.
    #[staticmethod]
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (model, link, *, spacing = None, count = None, seed = 0, mode = "even", smooth_normals = false))]
    fn from_link(
        py: Python<'_>,
        model: &RobotModel,
        link: &str,
        spacing: Option<f64>,
        count: Option<usize>,
        seed: u64,
        mode: &str,
        smooth_normals: bool,
    ) -> PyResult<Self> {
        let opts = sampling(spacing, count, seed, mode, smooth_normals)?;
        let m = model.model();
        let id = m.link_id(link).py()?;
        let s = py.detach(|| CoreSurface::from_link(&m, id, &opts)).py()?;
        Ok(Self::wrap(s))
    }

    /// The outline of ``link``'s collision geometry cut by the plane of
    /// motion (the link frame's ``z = 0`` plane), for planar mechanisms.
    #[staticmethod]
    #[pyo3(signature = (model, link, *, spacing = None))]
    fn planar_from_link(model: &RobotModel, link: &str, spacing: Option<f64>) -> PyResult<Self> {
        let m = model.model();
        let id = m.link_id(link).py()?;
        Ok(Self::wrap(
            CoreSurface::planar_from_link(&m, id, spacing).py()?,
        ))
    }

    /// Samples a triangle mesh given in the link frame: ``vertices`` ``(n, 3)``
    /// (m), ``triangles`` ``(m, 3)`` vertex indices, counter-clockwise seen
    /// from outside. Degenerate triangles are skipped and counted.
    #[staticmethod]
    #[pyo3(signature = (vertices, triangles, *, spacing = None, count = None, seed = 0, mode = "even", smooth_normals = false))]
    fn from_mesh(
        vertices: AnyArray<'_>,
        triangles: AnyArray<'_>,
        spacing: Option<f64>,
        count: Option<usize>,
        seed: u64,
        mode: &str,
        smooth_normals: bool,
    ) -> PyResult<Self> {
        let opts = sampling(spacing, count, seed, mode, smooth_normals)?;
        let v = points3("vertices", &vertices)?;
        let (_, t) = rows("triangles", &triangles, 3)?;
        let mut tris = Vec::with_capacity(t.len() / 3);
        for (i, c) in t.chunks(3).enumerate() {
            if c.iter()
                .any(|x| *x < 0.0 || x.fract() != 0.0 || *x > f64::from(u32::MAX))
            {
                return Err(invalid(
                    &format!("triangles[{i}]"),
                    "non-negative integer vertex indices",
                    format!("{c:?}"),
                ));
            }
            tris.push([c[0] as u32, c[1] as u32, c[2] as u32]);
        }
        let mesh = TriMesh::new(v, tris).py()?;
        Ok(Self::wrap(CoreSurface::from_mesh(&mesh, &opts).py()?))
    }

    /// A surface of given samples: ``points`` and ``normals`` ``(k, 3)``,
    /// link frame (normals are normalized). No exact geometry.
    #[staticmethod]
    fn from_samples(points: AnyArray<'_>, normals: AnyArray<'_>) -> PyResult<Self> {
        let p = points3("points", &points)?;
        let n = points3("normals", &normals)?;
        Ok(Self::wrap(CoreSurface::from_samples(&p, &n).py()?))
    }

    /// A planar outline in the link's x-y plane through ``vertices``
    /// ``(k, 2)`` (m): a polygon when ``closed``, else a polyline with the
    /// outside on the right of the direction of travel.
    #[staticmethod]
    #[pyo3(signature = (vertices, *, closed = true, spacing = None))]
    fn planar_outline(
        vertices: AnyArray<'_>,
        closed: bool,
        spacing: Option<f64>,
    ) -> PyResult<Self> {
        let (_, d) = rows("vertices", &vertices, 2)?;
        let v: Vec<Vector2<f64>> = d.chunks(2).map(|c| Vector2::new(c[0], c[1])).collect();
        Ok(Self::wrap(
            CoreSurface::planar_outline(&v, closed, spacing).py()?,
        ))
    }

    /// The paper's rectangular link (eq. 10): ``[0, length] x [-width/2, width/2]``.
    #[staticmethod]
    #[pyo3(signature = (length, width, *, spacing = None))]
    fn rectangle(length: f64, width: f64, spacing: Option<f64>) -> PyResult<Self> {
        if !(length > 0.0 && width > 0.0 && length.is_finite() && width.is_finite()) {
            return Err(invalid(
                "length, width",
                "positive lengths in m",
                format!("{length}, {width}"),
            ));
        }
        Ok(Self::wrap(
            CoreSurface::rectangle(length, width, spacing).py()?,
        ))
    }

    /// ``(3,)`` unit normal (link frame) of the plane the link moves in
    /// when every twist it can have is planar, else ``None`` (spatial
    /// motion, a floating base, or a surface not built from a link): the
    /// planar tracker (``VelocityLocalizer.localize_series``) isolates a
    /// point on a planar link; a spatial one needs ``SpatialLocalizer``.
    #[getter]
    fn motion_plane<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.inner
            .motion_plane()
            .map(|n| PyArray1::from_vec(py, vec![n.x, n.y, n.z]))
    }

    /// ``(k, 3)`` sample points, link frame (m).
    #[getter]
    fn points<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        vec3s(py, self.inner.points().iter().copied())
    }

    /// ``(k, 3)`` outward unit normals (the mean of the cone at edges and corners).
    #[getter]
    fn normals<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        vec3s(py, self.inner.normals().iter().copied())
    }

    /// ``(k, 6)`` rows ``a = [n; c x n]``.
    #[getter]
    fn rows<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let s = &self.inner;
        let flat: Vec<f64> = (0..s.len())
            .flat_map(|i| s.row(i).iter().copied().collect::<Vec<_>>())
            .collect();
        PyArray1::from_vec(py, flat)
            .reshape([s.len(), 6])
            .expect("6 values per row")
    }

    /// ``(k,)`` area (m^2) or length (m) each sample stands for.
    #[getter]
    fn weights<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.weights())
    }

    /// ``(k,)`` sample kinds: 0 face, 1 edge, 2 corner.
    #[getter]
    fn kinds<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u8>> {
        let v: Vec<u8> = self
            .inner
            .kinds()
            .iter()
            .map(|k| match k {
                SampleKind::Face => 0,
                SampleKind::Edge => 1,
                SampleKind::Vertex => 2,
            })
            .collect();
        PyArray1::from_vec(py, v)
    }

    /// ``(k,)`` collision element index per sample (``2**32 - 1`` when none).
    #[getter]
    fn elements<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u32>> {
        PyArray1::from_slice(py, self.inner.elements())
    }

    /// ``(k,)`` whether the motion can observe each sample.
    #[getter]
    fn observable<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        PyArray1::from_slice(py, self.inner.observable())
    }

    /// Nominal sample spacing (m).
    #[getter]
    fn spacing(&self) -> f64 {
        self.inner.spacing()
    }

    /// Build counts: ``degenerate_triangles``, ``unobservable``.
    #[getter]
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let s = self.inner.stats();
        d.set_item("degenerate_triangles", s.degenerate_triangles)?;
        d.set_item("unobservable", s.unobservable)?;
        Ok(d)
    }

    /// Whether exact zero sets are available (not for bare samples or masks).
    #[getter]
    fn exact_available(&self) -> bool {
        self.inner.exact_available()
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "Surface(samples={}, faces={}, spacing={:.4e})",
            self.inner.len(),
            self.inner.num_faces(),
            self.inner.spacing()
        )
    }

    /// The part expected to make contact (the paper's set ``B``): points in
    /// ``box`` ``(2, 3)`` ``[min, max]`` (link frame), normals within
    /// ``normal_cone = (axis, half_angle)`` (rad), collision ``elements``,
    /// and/or a boolean ``mask`` ``(k,)``. Each given restriction applies.
    #[pyo3(signature = (*, r#box = None, normal_cone = None, elements = None, mask = None))]
    fn restrict(
        &self,
        r#box: Option<AnyArray<'_>>,
        normal_cone: Option<(AnyArray<'_>, f64)>,
        elements: Option<Vec<u32>>,
        mask: Option<Vec<bool>>,
    ) -> PyResult<Self> {
        let mut rs = Vec::new();
        if let Some(b) = r#box {
            let (s, d) = data(&b);
            if s.as_slice() != [2, 3] {
                return Err(shape(
                    "box",
                    "shape (2, 3) [min, max]",
                    format!("shape {s:?}"),
                ));
            }
            rs.push(Restriction::Box {
                min: Vector3::new(d[0], d[1], d[2]),
                max: Vector3::new(d[3], d[4], d[5]),
            });
        }
        if let Some((axis, angle)) = normal_cone {
            let a = crate::arrays::point("normal_cone axis", &axis)?;
            rs.push(Restriction::NormalCone {
                axis: a,
                half_angle: angle,
            });
        }
        if let Some(e) = elements {
            rs.push(Restriction::Elements(e));
        }
        if let Some(m) = mask {
            rs.push(Restriction::Mask(m));
        }
        let mut s: CoreSurface = (*self.inner).clone();
        for r in &rs {
            s = s.restrict(r).py()?;
        }
        Ok(Self::wrap(s))
    }

    /// Marks as unobservable the samples orthogonal to every twist in
    /// ``twists`` ``(m, 6)`` (e.g. Jacobian columns); returns the count.
    #[pyo3(signature = (twists, *, tol = 1e-9))]
    fn with_motion_span(&self, twists: AnyArray<'_>, tol: f64) -> PyResult<(Self, usize)> {
        let (_, d) = rows("twists", &twists, 6)?;
        let t: Vec<Vector6<f64>> = d.chunks(6).map(Vector6::from_column_slice).collect();
        let mut s: CoreSurface = (*self.inner).clone();
        let n = s.mark_unobservable(&t, tol);
        Ok((Self::wrap(s), n))
    }
}
