//! `velcontact.Candidates` and `velcontact.Cluster`: one step's candidates,
//! with the arrays and clusters users read.

use std::borrow::Cow;
use std::sync::{Arc, OnceLock};

use nalgebra::Vector3;
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use velcontact_core::localize::{self as loc, MotionStatus};

use crate::surface::vec3s;

/// One connected group of candidates.
#[pyclass(module = "velcontact", frozen, get_all)]
pub struct Cluster {
    /// ``(3,)`` representative point (link frame, m), on the surface.
    pub point: Py<PyArray1<f64>>,
    /// ``(3,)`` normal at the point.
    pub normal: Py<PyArray1<f64>>,
    /// RMS distance of the members from their mean (m).
    pub spread: f64,
    /// Number of members.
    pub size: usize,
    /// Length of the cluster's zero-set curve (m; 0 for isolated points).
    pub length: f64,
}

#[pymethods]
impl Cluster {
    fn __repr__(&self, py: Python<'_>) -> String {
        let p = self.point.bind(py).to_vec().unwrap_or_default();
        format!(
            "Cluster(point={p:?}, size={}, spread={:.3e}, length={:.3e})",
            self.size, self.spread, self.length
        )
    }
}

/// Where a candidate set's sample points and normals come from.
enum Samples {
    /// Copied out when the set was made.
    Copied {
        points: Vec<Vector3<f64>>,
        normals: Vec<Vector3<f64>>,
    },
    /// Read from the localizer's surface on access.
    Surface(Arc<loc::VelocityLocalizer>),
}

/// The candidate set of one twist. What a caller may never read (the
/// samples' points and normals, the clusters) is computed on first access,
/// so that `candidates(twist).indices` costs Algorithm 1's scan and little
/// more.
#[pyclass(module = "velcontact", frozen)]
pub struct Candidates {
    inner: loc::Candidates,
    samples: Samples,
    /// The clusters, computed on first access (or given).
    clusters: OnceLock<Vec<loc::Cluster>>,
}

impl Candidates {
    /// Wraps core candidates that already hold their clusters, with the
    /// points and normals of their samples copied from `surface`.
    pub(crate) fn wrap(
        mut inner: loc::Candidates,
        surface: &velcontact_core::geometry::Surface,
    ) -> Self {
        let points = inner
            .indices
            .iter()
            .map(|&i| surface.points()[i as usize])
            .collect();
        let normals = inner
            .indices
            .iter()
            .map(|&i| surface.normals()[i as usize])
            .collect();
        let clusters = OnceLock::from(std::mem::take(&mut inner.clusters));
        Self {
            inner,
            samples: Samples::Copied { points, normals },
            clusters,
        }
    }

    /// Wraps core candidates made without their clusters
    /// ([`loc::VelocityLocalizer::candidates_unclustered_into`]) by
    /// `localizer`, which computes them, and gives the samples' points and
    /// normals, on first access.
    pub(crate) fn lazy(inner: loc::Candidates, localizer: Arc<loc::VelocityLocalizer>) -> Self {
        Self {
            inner,
            samples: Samples::Surface(localizer),
            clusters: OnceLock::new(),
        }
    }

    /// The clusters, computed once.
    fn cluster_list(&self) -> &[loc::Cluster] {
        self.clusters.get_or_init(|| match &self.samples {
            Samples::Copied { .. } => Vec::new(),
            Samples::Surface(localizer) => {
                let mut c = self.inner.clone();
                localizer.cluster(&mut c);
                c.clusters
            }
        })
    }

    /// The candidate samples' points or normals.
    fn sample_vectors(&self, normals: bool) -> Cow<'_, [Vector3<f64>]> {
        match &self.samples {
            Samples::Copied { points, normals: n } => {
                Cow::Borrowed(if normals { n } else { points })
            }
            Samples::Surface(localizer) => {
                let s = localizer.surface();
                let from = if normals { s.normals() } else { s.points() };
                Cow::Owned(
                    self.inner
                        .indices
                        .iter()
                        .map(|&i| from[i as usize])
                        .collect(),
                )
            }
        }
    }
}

#[pymethods]
impl Candidates {
    /// ``(n, 3)`` candidate sample points (link frame).
    #[getter]
    fn points<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        vec3s(py, self.sample_vectors(false).iter().copied())
    }
    /// ``(n, 3)`` their normals.
    #[getter]
    fn normals<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        vec3s(py, self.sample_vectors(true).iter().copied())
    }
    /// ``(n,)`` their sample indices.
    #[getter]
    fn indices<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        PyArray1::from_vec(
            py,
            self.inner.indices.iter().map(|&i| i64::from(i)).collect(),
        )
    }
    /// ``(n,)`` their normal velocity ``c_n`` (m/s).
    #[getter]
    fn normal_velocity<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.inner.normal_velocity)
    }
    /// ``(m,)`` indices of candidate samples no motion can observe (kept apart).
    #[getter]
    fn unobservable<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        PyArray1::from_vec(
            py,
            self.inner
                .unobservable
                .iter()
                .map(|&i| i64::from(i))
                .collect(),
        )
    }
    /// Connected clusters (of the exact zero set when available).
    #[getter]
    fn clusters(&self, py: Python<'_>) -> Vec<Cluster> {
        self.cluster_list()
            .iter()
            .map(|c| Cluster {
                point: PyArray1::from_slice(py, c.point.as_slice()).unbind(),
                normal: PyArray1::from_slice(py, c.normal.as_slice()).unbind(),
                spread: c.spread,
                size: c.size,
                length: c.length,
            })
            .collect()
    }
    /// ``(z, 3)`` points of the exact zero set ``c_n = 0`` (link frame).
    #[getter]
    fn zero_set_points<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        vec3s(py, self.inner.zero_set.points.iter().copied())
    }
    /// ``(z, 3)`` the normal at which ``c_n = 0`` at each zero-set point.
    #[getter]
    fn zero_set_normals<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        vec3s(py, self.inner.zero_set.normals.iter().copied())
    }
    /// ``(s, 2)`` index pairs of zero-set points joined by the curve.
    #[getter]
    fn zero_set_segments<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<i64>> {
        let s = &self.inner.zero_set.segments;
        let flat: Vec<i64> = s
            .iter()
            .flat_map(|p| [i64::from(p[0]), i64::from(p[1])])
            .collect();
        PyArray1::from_vec(py, flat)
            .reshape([s.len(), 2])
            .expect("2 per segment")
    }
    /// ``"ok"``, ``"zero_motion"`` or ``"translation_only"``.
    #[getter]
    fn status(&self) -> &'static str {
        match self.inner.status {
            MotionStatus::Ok => "ok",
            MotionStatus::ZeroMotion => "zero_motion",
            MotionStatus::TranslationOnly => "translation_only",
        }
    }
    /// The threshold used (m/s); NaN under the statistical gate.
    #[getter]
    fn threshold(&self) -> f64 {
        self.inner.threshold
    }
    fn __len__(&self) -> usize {
        self.inner.indices.len()
    }
    fn __repr__(&self) -> String {
        format!(
            "Candidates(n={}, clusters={}, zero_set_points={}, status='{}')",
            self.inner.indices.len(),
            self.cluster_list().len(),
            self.inner.zero_set.points.len(),
            self.status()
        )
    }
}
