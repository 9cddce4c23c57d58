//! `velcontact.VelocityLocalizer` and `velcontact.Candidates`.

use nalgebra::{Matrix6, Vector3};
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use rayon::prelude::*;
use velcontact_core::localize::{
    self as loc, ContactTracker, LocalizerOptions, MotionStatus, TrackerOptions,
};
use velcontact_core::spatial::Twist;

use crate::arrays::{AnyArray, data, rows};
use crate::errors::{IntoPy, shape};
use crate::surface::{Surface, vec3s};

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

/// The candidate set of one twist.
#[pyclass(module = "velcontact", frozen)]
pub struct Candidates {
    inner: loc::Candidates,
    points: Vec<Vector3<f64>>,
    normals: Vec<Vector3<f64>>,
}

impl Candidates {
    /// Wraps core candidates with the points and normals of their samples.
    fn wrap(inner: loc::Candidates, surface: &velcontact_core::geometry::Surface) -> Self {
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
        Self {
            inner,
            points,
            normals,
        }
    }
}

/// Tracker steps as `(estimates (T, 3), counts (T,))`, NaN where there is no estimate.
fn series_arrays<'py>(
    py: Python<'py>,
    steps: &[velcontact_core::localize::TrackStep],
) -> PyResult<SeriesResult<'py>> {
    let n = steps.len();
    let est: Vec<f64> = steps
        .iter()
        .flat_map(|s| s.estimate.map(|p| [p.x, p.y, p.z]).unwrap_or([f64::NAN; 3]))
        .collect();
    let counts: Vec<i64> = steps.iter().map(|s| s.num_candidates as i64).collect();
    Ok((
        PyArray1::from_vec(py, est).reshape([n, 3])?,
        PyArray1::from_vec(py, counts),
    ))
}

/// The hypotheses of a tracked series as a dict of arrays: ``probability``
/// ``(T,)`` of the estimate (NaN without one), ``alternatives`` ``(T, K, 3)``
/// link-frame points of the next hypotheses (NaN past the last), and
/// ``alternative_probability`` ``(T, K)``, with ``K`` =
/// ``MAX_ALTERNATIVES``.
fn alternatives_dict<'py>(
    py: Python<'py>,
    steps: &[velcontact_core::localize::TrackStep],
) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
    use velcontact_core::localize::MAX_ALTERNATIVES as K;
    let n = steps.len();
    let prob: Vec<f64> = steps.iter().map(|s| s.probability).collect();
    let mut pts = Vec::with_capacity(n * K * 3);
    let mut ps = Vec::with_capacity(n * K);
    for s in steps {
        for a in &s.alternatives {
            match a {
                Some(a) => {
                    pts.extend_from_slice(&[a.point.x, a.point.y, a.point.z]);
                    ps.push(a.probability);
                }
                None => {
                    pts.extend_from_slice(&[f64::NAN; 3]);
                    ps.push(f64::NAN);
                }
            }
        }
    }
    let d = pyo3::types::PyDict::new(py);
    d.set_item("probability", PyArray1::from_vec(py, prob))?;
    d.set_item(
        "alternatives",
        PyArray1::from_vec(py, pts).reshape([n, K, 3])?,
    )?;
    d.set_item(
        "alternative_probability",
        PyArray1::from_vec(py, ps).reshape([n, K])?,
    )?;
    Ok(d)
}

#[pymethods]
impl Candidates {
    /// ``(n, 3)`` candidate sample points (link frame).
    #[getter]
    fn points<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        vec3s(py, self.points.iter().copied())
    }
    /// ``(n, 3)`` their normals.
    #[getter]
    fn normals<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        vec3s(py, self.normals.iter().copied())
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
        self.inner
            .clusters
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
            self.inner.clusters.len(),
            self.inner.zero_set.points.len(),
            self.status()
        )
    }
}

/// Velocity-based contact localization on one surface (Algorithm 1, eq. 9,
/// exact zero sets). With no options it works at any link speed: exact zero
/// sets, and a threshold relative to the motion where one is needed.
#[pyclass(module = "velcontact", frozen)]
pub struct VelocityLocalizer {
    inner: loc::VelocityLocalizer,
}

#[pymethods]
impl VelocityLocalizer {
    /// ``eps``: Algorithm 1's fixed threshold (m/s); ``gate_sigma``: ``k`` of
    /// the statistical gate used when ``twist_cov`` is given (default 3);
    /// ``exact``: extract exact zero sets.
    #[new]
    #[pyo3(signature = (surface, *, eps = None, gate_sigma = None, exact = true))]
    fn new(
        surface: &Surface,
        eps: Option<f64>,
        gate_sigma: Option<f64>,
        exact: bool,
    ) -> PyResult<Self> {
        let opts = LocalizerOptions {
            eps,
            gate_sigma,
            exact,
            ..Default::default()
        };
        Ok(Self {
            inner: loc::VelocityLocalizer::new((*surface.inner).clone(), opts).py()?,
        })
    }

    /// The surface.
    #[getter]
    fn surface(&self) -> Surface {
        Surface {
            inner: std::sync::Arc::new(self.inner.surface().clone()),
        }
    }

    /// Candidates for the body twist ``[v; w]`` ``(6,)`` (link frame).
    /// ``twist_before``: the twist just before first contact (eq. 9);
    /// ``twist_cov``: ``(6, 6)`` twist covariance for the statistical gate.
    #[pyo3(signature = (twist, *, twist_before = None, twist_cov = None))]
    fn candidates(
        &self,
        py: Python<'_>,
        twist: AnyArray<'_>,
        twist_before: Option<AnyArray<'_>>,
        twist_cov: Option<AnyArray<'_>>,
    ) -> PyResult<Candidates> {
        let t = crate::arrays::twist("twist", &twist)?;
        let tb = twist_before
            .map(|b| crate::arrays::twist("twist_before", &b))
            .transpose()?;
        let cov = match twist_cov {
            None => None,
            Some(c) => {
                let (s, d) = data(&c);
                if s.as_slice() != [6, 6] {
                    return Err(shape("twist_cov", "shape (6, 6)", format!("shape {s:?}")));
                }
                Some(Matrix6::from_row_slice(&d))
            }
        };
        let c = py
            .detach(|| self.inner.candidates(&t, tb.as_ref(), cov.as_ref()))
            .py()?;
        Ok(Candidates::wrap(c, self.inner.surface()))
    }

    /// The indices of the samples with ``|a . V| < eps`` (Algorithm 1's
    /// inner loop: no sign test, no clusters); ``eps`` defaults to the
    /// localizer's threshold for this twist.
    #[pyo3(signature = (twist, *, eps = None))]
    fn indices_within<'py>(
        &self,
        py: Python<'py>,
        twist: AnyArray<'py>,
        eps: Option<f64>,
    ) -> PyResult<Bound<'py, PyArray1<i64>>> {
        let t = crate::arrays::twist("twist", &twist)?;
        let e = eps.unwrap_or_else(|| self.inner.threshold_for(&t));
        let idx = py.detach(|| self.inner.indices_within(&t, e));
        Ok(PyArray1::from_vec(
            py,
            idx.into_iter().map(i64::from).collect(),
        ))
    }

    /// Tracks the contact over a series: ``twists`` ``(T, 6)`` body twists,
    /// ``in_contact`` ``(T,)`` flags (any array that casts to bool), ``t``
    /// ``(T,)`` times (s). Returns ``(estimates (T, 3), counts (T,))``:
    /// link-frame estimates (NaN where there is none) and candidate counts;
    /// with ``return_flags`` also a list of per-step flags (``"acquired"``,
    /// ``"tracked"``, ``"paused"``, ``"held"``, ``"ambiguous"``,
    /// ``"no_contact"``); with ``return_alternatives`` last a dict of the
    /// hypotheses: ``probability`` ``(T,)`` of the estimate,
    /// ``alternatives`` ``(T, 3, 3)`` (the next hypotheses, NaN past the
    /// last) and ``alternative_probability`` ``(T, 3)``.
    ///
    /// ``tracker_options``: any of ``noise``, ``noise_floor`` (m/s; 0 on
    /// noiseless simulated data follows the exact zero set),
    /// ``ambiguity_ratio``, ``switch_penalty``, ``edge_radius`` (m),
    /// ``settle_time``, ``lookback``, ``lead`` (s), ``max_jump`` (m),
    /// ``pause_fraction`` and ``outlier``; the rest keep their defaults.
    #[pyo3(signature = (twists, in_contact, *, t = None, return_flags = false, return_alternatives = false, **tracker_options))]
    #[allow(clippy::too_many_arguments)]
    fn localize_series<'py>(
        &self,
        py: Python<'py>,
        twists: AnyArray<'py>,
        in_contact: AnyArray<'py>,
        t: Option<AnyArray<'py>>,
        return_flags: bool,
        return_alternatives: bool,
        tracker_options: Option<&Bound<'py, pyo3::types::PyDict>>,
    ) -> PyResult<Bound<'py, pyo3::types::PyTuple>> {
        let options = tracker_options_from(tracker_options)?;
        let (n, d) = rows("twists", &twists, 6)?;
        let in_contact = crate::arrays::flags("in_contact", &in_contact, n)?;
        let times = t
            .map(|a| crate::arrays::vector("t", &a, n).map(|c| c.into_owned()))
            .transpose()?;
        let tw: Vec<Twist> = d.chunks(6).map(Twist::from_slice).collect();
        let mut tracker = ContactTracker::new(self.inner.clone(), options);
        let steps = py
            .detach(|| tracker.track_series(&tw, &in_contact, times.as_deref()))
            .py()?;
        let (e, c) = series_arrays(py, &steps)?;
        let mut items = vec![e.into_any(), c.into_any()];
        if return_flags {
            let flags: Vec<&str> = steps.iter().map(|s| s.flag.name()).collect();
            items.push(flags.into_pyobject(py)?.into_any());
        }
        if return_alternatives {
            items.push(alternatives_dict(py, &steps)?.into_any());
        }
        pyo3::types::PyTuple::new(py, items)
    }

    /// Counts ``|a . V| < eps`` for each of ``twists`` ``(T, 6)`` in
    /// parallel (GIL released); ``eps`` defaults per twist as in ``candidates``.
    #[pyo3(signature = (twists, *, eps = None))]
    fn count_within<'py>(
        &self,
        py: Python<'py>,
        twists: AnyArray<'py>,
        eps: Option<f64>,
    ) -> PyResult<Bound<'py, PyArray1<i64>>> {
        let (_, d) = rows("twists", &twists, 6)?;
        let tw: Vec<Twist> = d.chunks(6).map(Twist::from_slice).collect();
        for (i, t) in tw.iter().enumerate() {
            velcontact_core::error::check_finite(&format!("twists[{i}]"), t.to_vector().as_slice())
                .py()?;
        }
        let out: Vec<i64> = py.detach(|| {
            tw.par_iter()
                .map(|t| {
                    self.inner
                        .count_within(t, eps.unwrap_or_else(|| self.inner.threshold_for(t)))
                        as i64
                })
                .collect()
        });
        Ok(PyArray1::from_vec(py, out))
    }
}

/// A `UserWarning` when joints of `m` move nothing with mass: the dynamics
/// that `what` uses are singular there (see `Model::massless_joints`).
fn warn_massless(py: Python<'_>, m: &velcontact_core::model::Model, what: &str) -> PyResult<()> {
    let joints = m.massless_joints();
    if joints.is_empty() {
        return Ok(());
    }
    let msg = std::ffi::CString::new(format!(
        "{what}: joints {joints:?} move no mass or inertia (the links beyond them have no \
         <inertial>, or zero mass): the mass matrix is singular there and their torques carry \
         no information about contacts"
    ))
    .unwrap_or_default();
    PyErr::warn(
        py,
        &py.get_type::<pyo3::exceptions::PyUserWarning>(),
        &msg,
        1,
    )
}

/// The tracker's options from keyword arguments, each checked by name and
/// then all together ([`TrackerOptions::validate`]).
fn tracker_options_from(d: Option<&Bound<'_, pyo3::types::PyDict>>) -> PyResult<TrackerOptions> {
    let mut o = TrackerOptions::default();
    if let Some(d) = d {
        for (k, v) in d.iter() {
            let key: String = k.extract()?;
            match key.as_str() {
                "noise" => o.noise = v.extract()?,
                "noise_floor" => o.noise_floor = v.extract()?,
                "ambiguity_ratio" => o.ambiguity_ratio = v.extract()?,
                "switch_penalty" => o.switch_penalty = v.extract()?,
                "edge_radius" => o.edge_radius = v.extract()?,
                "settle_time" => o.settle_time = v.extract()?,
                "lookback" => o.lookback = v.extract()?,
                "lead" => o.lead = v.extract()?,
                "max_jump" => o.max_jump = v.extract()?,
                "pause_fraction" => o.pause_fraction = v.extract()?,
                "outlier" => o.outlier = v.extract()?,
                other => {
                    return Err(crate::errors::invalid(
                        "tracker_options",
                        "noise, noise_floor, ambiguity_ratio, switch_penalty, edge_radius, settle_time, lookback, lead, max_jump, pause_fraction or outlier",
                        format!("'{other}'"),
                    ));
                }
            }
        }
    }
    o.validate().py()?;
    Ok(o)
}

/// Estimates `(T, 3)` and candidate counts `(T,)`.
type SeriesResult<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<i64>>);

/// The position-based method (Sec. III-A): the surface at ``t - dt`` and at
/// ``t`` meet at a stationary contact; candidates are the velocity method's
/// for the finite-motion twist ``log(H(t-dt)^-1 H(t)) / dt``.
#[pyclass(module = "velcontact", frozen)]
pub struct PositionLocalizer {
    inner: loc::PositionLocalizer,
}

#[pymethods]
impl PositionLocalizer {
    #[new]
    #[pyo3(signature = (surface, *, eps = None, exact = true))]
    fn new(surface: &Surface, eps: Option<f64>, exact: bool) -> PyResult<Self> {
        let opts = LocalizerOptions {
            eps,
            exact,
            ..Default::default()
        };
        Ok(Self {
            inner: loc::PositionLocalizer::new(
                loc::VelocityLocalizer::new((*surface.inner).clone(), opts).py()?,
            ),
        })
    }

    /// Candidates for the link moving from ``pose_before`` to ``pose_now``
    /// (``(4, 4)`` or ``(7,)`` world-from-link) over ``dt`` s;
    /// ``twist_before`` is the finite-motion twist before first contact.
    #[pyo3(signature = (pose_before, pose_now, dt, *, twist_before = None))]
    fn candidates(
        &self,
        pose_before: AnyArray<'_>,
        pose_now: AnyArray<'_>,
        dt: f64,
        twist_before: Option<AnyArray<'_>>,
    ) -> PyResult<Candidates> {
        let (h0, h1) = (
            crate::arrays::pose("pose_before", &pose_before)?,
            crate::arrays::pose("pose_now", &pose_now)?,
        );
        let tb = twist_before
            .map(|b| crate::arrays::twist("twist_before", &b))
            .transpose()?;
        let mut c = loc::Candidates::default();
        self.inner
            .candidates_into(&h0, &h1, dt, tb.as_ref(), &mut c)
            .py()?;
        Ok(Candidates::wrap(c, self.inner.velocity().surface()))
    }

    /// Tracks a contact over link poses ``(T, 4, 4)`` or ``(T, 7)`` at times
    /// ``t`` ``(T,)``, comparing each pose with the one ``window`` samples
    /// earlier; a step counts as in contact when both ends of its window
    /// are. Returns ``(estimates (T, 3), counts (T,))`` in the link frame
    /// (NaN where there is none).
    #[pyo3(signature = (poses, in_contact, t, *, window = 1))]
    fn localize_series<'py>(
        &self,
        py: Python<'py>,
        poses: AnyArray<'py>,
        in_contact: Vec<bool>,
        t: AnyArray<'py>,
        window: usize,
    ) -> PyResult<SeriesResult<'py>> {
        let n = in_contact.len();
        let hs = crate::arrays::poses("poses", &poses, n)?;
        let tv = crate::arrays::vector("t", &t, n)?;
        if window == 0 {
            return Err(crate::errors::invalid(
                "window",
                "at least 1 sample",
                "0".into(),
            ));
        }
        let mut twists = Vec::with_capacity(n);
        for k in 0..n {
            let j = k.saturating_sub(window);
            twists.push(if k == j {
                Twist::zero()
            } else {
                loc::finite_motion_twist(&hs[j], &hs[k], tv[k] - tv[j]).py()?
            });
        }
        // Both ends of the window in contact (a pair that straddles the impact
        // mixes the approach into the finite motion).
        let flags: Vec<bool> = (0..n)
            .map(|k| k >= window && in_contact[k] && in_contact[k - window])
            .collect();
        let mut tracker =
            ContactTracker::new(self.inner.velocity().clone(), TrackerOptions::default());
        let steps = py
            .detach(|| tracker.track_series(&twists, &flags, Some(&tv)))
            .py()?;
        series_arrays(py, &steps)
    }

    /// The exact meeting points ``(m, 2)`` of a planar outline ``vertices``
    /// ``(k, 2)`` (link frame) at ``pose_before`` and ``pose_now``, in the
    /// link frame at ``pose_now``.
    #[staticmethod]
    fn outline_intersections<'py>(
        py: Python<'py>,
        vertices: AnyArray<'py>,
        pose_before: AnyArray<'py>,
        pose_now: AnyArray<'py>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let (_, d) = rows("vertices", &vertices, 2)?;
        let v: Vec<nalgebra::Vector2<f64>> = d
            .chunks(2)
            .map(|c| nalgebra::Vector2::new(c[0], c[1]))
            .collect();
        let (h0, h1) = (
            crate::arrays::pose("pose_before", &pose_before)?,
            crate::arrays::pose("pose_now", &pose_now)?,
        );
        let pts = loc::PositionLocalizer::outline_intersections(&v, &h0, &h1);
        let n = pts.len();
        let flat: Vec<f64> = pts.iter().flat_map(|p| [p.x, p.y]).collect();
        PyArray1::from_vec(py, flat).reshape([n, 2])
    }
}

/// The torque-based method (Sec. III-B): the surface point and force that
/// explain ``tau_ext = J_c^T f``, frictionless (``friction=None``) or inside
/// a friction cone of coefficient ``friction``.
#[pyclass(module = "velcontact", frozen)]
pub struct TorqueLocalizer {
    inner: loc::TorqueLocalizer,
    model: std::sync::Arc<velcontact_core::model::Model>,
}

#[pymethods]
impl TorqueLocalizer {
    #[new]
    #[pyo3(signature = (model, link, surface, *, friction = None))]
    fn new(
        py: Python<'_>,
        model: &crate::robot::RobotModel,
        link: &str,
        surface: &Surface,
        friction: Option<f64>,
    ) -> PyResult<Self> {
        let m = model.model();
        let id = m.link_id(link).py()?;
        warn_massless(py, &m, "TorqueLocalizer")?;
        let force = match friction {
            None => loc::ForceModel::Frictionless,
            Some(mu) => loc::ForceModel::Friction { mu },
        };
        Ok(Self {
            inner: loc::TorqueLocalizer::new((*surface.inner).clone(), id, force).py()?,
            model: m,
        })
    }

    /// Fits every surface sample to ``tau_ext`` ``(nv,)`` at ``q``. Returns a
    /// dict: ``status`` (``"determined"`` or ``"underdetermined"``),
    /// ``dofs``/``required`` when underdetermined, ``point``, ``normal``,
    /// ``force`` (link frame), ``residual`` (RMS, N m), ``planar``,
    /// ``ranking`` (``top_k`` pairs of sample index and squared residual).
    #[pyo3(signature = (q, tau_ext, *, top_k = 5))]
    fn localize<'py>(
        &self,
        py: Python<'py>,
        q: AnyArray<'py>,
        tau_ext: AnyArray<'py>,
        top_k: usize,
    ) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
        let m = &self.model;
        let q = crate::arrays::vector("q", &q, m.nq())?;
        let tau = crate::arrays::vector("tau_ext", &tau_ext, m.nv())?;
        let mut data = velcontact_core::kinematics::Data::new(m);
        let e = self.inner.localize(m, &mut data, &q, &tau, top_k).py()?;
        let d = pyo3::types::PyDict::new(py);
        match e.status {
            loc::TorqueStatus::Determined => d.set_item("status", "determined")?,
            loc::TorqueStatus::Underdetermined { dofs, required } => {
                d.set_item("status", "underdetermined")?;
                d.set_item("dofs", dofs)?;
                d.set_item("required", required)?;
            }
        }
        d.set_item("point", PyArray1::from_slice(py, e.point.as_slice()))?;
        d.set_item("normal", PyArray1::from_slice(py, e.normal.as_slice()))?;
        d.set_item("force", PyArray1::from_slice(py, e.force.as_slice()))?;
        d.set_item("residual", e.residual)?;
        d.set_item("planar", e.planar)?;
        d.set_item("ranking", e.ranking)?;
        Ok(d)
    }
}

/// A first-order generalized-momentum observer of ``tau_ext`` with gain
/// ``gain`` (1/s): the estimate follows ``tau_ext`` with time constant
/// ``1/gain``. The model (fixed base) may be perturbed from the true robot.
#[pyclass(module = "velcontact", frozen)]
pub struct MomentumObserver {
    inner: std::sync::Mutex<velcontact_core::dynamics::MomentumObserver>,
    model: std::sync::Arc<velcontact_core::model::Model>,
}

#[pymethods]
impl MomentumObserver {
    #[new]
    fn new(py: Python<'_>, model: &crate::robot::RobotModel, gain: f64) -> PyResult<Self> {
        let m = model.model();
        warn_massless(py, &m, "MomentumObserver")?;
        Ok(Self {
            inner: std::sync::Mutex::new(
                velcontact_core::dynamics::MomentumObserver::new(&m, gain).py()?,
            ),
            model: m,
        })
    }

    /// One sample at time ``t`` (s): ``q``, ``qd``, motor torques ``tau_m``;
    /// returns the ``(nv,)`` estimate of ``tau_ext``.
    fn update<'py>(
        &self,
        py: Python<'py>,
        t: f64,
        q: AnyArray<'py>,
        qd: AnyArray<'py>,
        tau_m: AnyArray<'py>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let m = &self.model;
        let (q, qd, tau) = (
            crate::arrays::vector("q", &q, m.nq())?,
            crate::arrays::vector("qd", &qd, m.nv())?,
            crate::arrays::vector("tau_m", &tau_m, m.nv())?,
        );
        let (q, qd, tau) = (q.into_owned(), qd.into_owned(), tau.into_owned());
        let r = crate::state::with(py, &self.inner, |o| {
            o.update(m, t, &q, &qd, &tau).map(<[f64]>::to_vec)
        })
        .py()?;
        Ok(PyArray1::from_vec(py, r))
    }

    /// Estimates over a series: ``t`` ``(T,)``, ``q``/``qd``/``tau_m``
    /// ``(T, nv)``; returns ``(T, nv)``. Restarts the observer first.
    fn run<'py>(
        &self,
        py: Python<'py>,
        t: AnyArray<'py>,
        q: AnyArray<'py>,
        qd: AnyArray<'py>,
        tau_m: AnyArray<'py>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let m = &self.model;
        let n = m.nv();
        let (nt, qs) = rows("q", &q, m.nq())?;
        let (_, qds) = rows("qd", &qd, n)?;
        let (_, taus) = rows("tau_m", &tau_m, n)?;
        let tv = crate::arrays::vector("t", &t, nt)?;
        if qds.len() != nt * n || taus.len() != nt * n {
            return Err(crate::errors::shape(
                "qd, tau_m",
                &format!("shape ({nt}, {n}) like q"),
                format!("{} and {} values", qds.len(), taus.len()),
            ));
        }
        let (tv, qs, qds, taus) = (
            tv.into_owned(),
            qs.into_owned(),
            qds.into_owned(),
            taus.into_owned(),
        );
        let out = crate::state::with_released(py, &self.inner, |o| {
            o.reset();
            let mut out = Vec::with_capacity(nt * n);
            for k in 0..nt {
                let r = o.update(
                    m,
                    tv[k],
                    &qs[k * m.nq()..(k + 1) * m.nq()],
                    &qds[k * n..(k + 1) * n],
                    &taus[k * n..(k + 1) * n],
                )?;
                out.extend_from_slice(r);
            }
            Ok::<_, velcontact_core::Error>(out)
        })
        .py()?;
        PyArray1::from_vec(py, out).reshape([nt, n])
    }
}
