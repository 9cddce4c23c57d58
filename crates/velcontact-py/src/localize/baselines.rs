//! The paper's baselines: `velcontact.PositionLocalizer` (Sec. III-A),
//! `velcontact.TorqueLocalizer` (Sec. III-B), and the momentum observer
//! that gives the torque method its `tau_ext`.

use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use velcontact_core::localize::{self as loc, ContactTracker, LocalizerOptions, TrackerOptions};
use velcontact_core::spatial::Twist;

use super::candidates::Candidates;
use super::series::{SeriesResult, series_arrays};
use crate::arrays::{AnyArray, rows};
use crate::errors::IntoPy;
use crate::surface::Surface;

/// A `UserWarning` when joints of `m` move nothing with mass: the dynamics
/// that `what` uses are singular there (see `Model::massless_joints`).
pub(crate) fn warn_massless(
    py: Python<'_>,
    m: &velcontact_core::model::Model,
    what: &str,
) -> PyResult<()> {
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
        in_contact: AnyArray<'py>,
        t: AnyArray<'py>,
        window: usize,
    ) -> PyResult<SeriesResult<'py>> {
        let in_contact = crate::arrays::flags_any("in_contact", &in_contact)?;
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
