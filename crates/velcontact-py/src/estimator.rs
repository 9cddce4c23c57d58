//! `velcontact.ContactEstimator` and `velcontact.Contact`: the run-time
//! estimator, one step or a whole series, numpy in and out.

use std::sync::{Arc, Mutex};

use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use velcontact_core::estimator::{
    ContactEstimate, ContactEstimator as CoreEstimator, Detection, EstimatorOptions, Evidence,
    StepInput,
};
use velcontact_core::geometry::{SamplingOptions, Surface as CoreSurface};
use velcontact_core::model::Model;

use crate::arrays::{AnyArray, data, pose, poses, rows, twist, twists};
use crate::errors::{IntoPy, invalid, shape};
use crate::robot::RobotModel;
use crate::state;

const OPTION_NAMES: &str = "spacing, evidence, observer_gain, calibration_time, threshold_sigma, \
    effort_thresholds, torque_floor, torque_delay, effort_timing, release_fraction, release_time, torque_relative, \
    velocity_noise, velocity_floor, lookback, settle_time, correlation_time, memory, \
    max_slide_speed, outlier, ambiguity_ratio, ambiguity_distance, ambiguity_std, max_unexplained or max_contacts";

/// One contact at one step.
#[pyclass(module = "velcontact", frozen)]
pub struct Contact {
    /// The link touched.
    #[pyo3(get)]
    link: String,
    /// ``(3,)`` point, link frame (m).
    #[pyo3(get)]
    point: Py<PyArray1<f64>>,
    /// ``(3,)`` point, world (m).
    #[pyo3(get)]
    point_world: Py<PyArray1<f64>>,
    /// ``(3,)`` outward normal, link frame.
    #[pyo3(get)]
    normal: Py<PyArray1<f64>>,
    /// ``(3,)`` outward normal, world.
    #[pyo3(get)]
    normal_world: Py<PyArray1<f64>>,
    /// ``(3,)`` contact force on the link (world, N), or ``None`` without
    /// torques.
    #[pyo3(get)]
    force: Option<Py<PyArray1<f64>>>,
    /// Root of the trace of ``covariance`` (m).
    #[pyo3(get)]
    std: f64,
    /// ``(3, 3)`` covariance of the point (link frame, m^2).
    #[pyo3(get)]
    covariance: Py<PyArray2<f64>>,
    /// ``"acquired"``, ``"tracked"``, ``"ambiguous"`` or ``"lost"``.
    #[pyo3(get)]
    flag: &'static str,
    /// Posterior probability among itself and the alternatives.
    #[pyo3(get)]
    probability: f64,
    /// The next hypotheses (:class:`Alternative`), most probable first.
    #[pyo3(get)]
    alternatives: Py<PyList>,
}

/// Another hypothesis of a :class:`Contact`: where else it may be.
#[pyclass(module = "velcontact", frozen)]
pub struct Alternative {
    /// The link.
    #[pyo3(get)]
    link: String,
    /// ``(3,)`` point, link frame (m).
    #[pyo3(get)]
    point: Py<PyArray1<f64>>,
    /// ``(3,)`` point, world (m).
    #[pyo3(get)]
    point_world: Py<PyArray1<f64>>,
    /// Posterior probability among the contact and its alternatives.
    #[pyo3(get)]
    probability: f64,
}

/// `[x, y, z]` to four decimals, for the reprs.
fn xyz(py: Python<'_>, v: &Py<PyArray1<f64>>) -> String {
    let p = v.bind(py).to_vec().unwrap_or_default();
    let at = |i: usize| p.get(i).copied().unwrap_or(f64::NAN);
    format!("[{:.4}, {:.4}, {:.4}]", at(0), at(1), at(2))
}

#[pymethods]
impl Alternative {
    fn __repr__(&self, py: Python<'_>) -> String {
        format!(
            "Alternative(link={:?}, point_world={}, probability={:.3})",
            self.link,
            xyz(py, &self.point_world),
            self.probability
        )
    }

    /// The dict keys alternatives had (``link``, ``point``,
    /// ``point_world``, ``probability``), kept for one release: use the
    /// attributes.
    fn __getitem__(&self, py: Python<'_>, key: &str) -> PyResult<Py<PyAny>> {
        let warnings = py.import("warnings")?;
        warnings.call_method1(
            "warn",
            (
                format!(
                    "Alternative[{key:?}] is deprecated and goes in the next release: use .{key}"
                ),
                py.get_type::<pyo3::exceptions::PyDeprecationWarning>(),
                2,
            ),
        )?;
        Ok(match key {
            "link" => self.link.clone().into_pyobject(py)?.into_any().unbind(),
            "point" => self.point.clone_ref(py).into_any(),
            "point_world" => self.point_world.clone_ref(py).into_any(),
            "probability" => self.probability.into_pyobject(py)?.into_any().unbind(),
            other => {
                return Err(pyo3::exceptions::PyKeyError::new_err(format!(
                    "{other:?}: an Alternative has link, point, point_world and probability"
                )));
            }
        })
    }
}

#[pymethods]
impl Contact {
    fn __repr__(&self, py: Python<'_>) -> String {
        format!(
            "Contact(link={:?}, point_world={}, flag={:?}, probability={:.3})",
            self.link,
            xyz(py, &self.point_world),
            self.flag,
            self.probability
        )
    }
}

fn vec3<'py>(py: Python<'py>, v: &nalgebra::Vector3<f64>) -> Py<PyArray1<f64>> {
    PyArray1::from_slice(py, v.as_slice()).unbind()
}

fn contact(py: Python<'_>, m: &Model, e: &ContactEstimate) -> PyResult<Contact> {
    let alts = PyList::empty(py);
    for a in e.alternatives.iter().flatten() {
        let alt = Alternative {
            link: m.link_name(a.link).to_string(),
            point: vec3(py, &a.point),
            point_world: vec3(py, &a.point_world),
            probability: a.probability,
        };
        alts.append(Py::new(py, alt)?)?;
    }
    let c = e.covariance.transpose();
    Ok(Contact {
        link: m.link(e.link).name.clone(),
        point: vec3(py, &e.point),
        point_world: vec3(py, &e.point_world),
        normal: vec3(py, &e.normal),
        normal_world: vec3(py, &e.normal_world),
        force: e.force.map(|f| vec3(py, &f)),
        std: e.std,
        covariance: PyArray1::from_slice(py, c.as_slice())
            .reshape([3, 3])?
            .unbind(),
        flag: e.flag.name(),
        probability: e.probability,
        alternatives: alts.unbind(),
    })
}

fn evidence(v: &Bound<'_, PyAny>) -> PyResult<Evidence> {
    let names: Vec<String> = if let Ok(s) = v.extract::<String>() {
        vec![s]
    } else {
        v.extract()?
    };
    let mut e = Evidence {
        velocity: false,
        torque: false,
        support: false,
    };
    for n in names {
        match n.as_str() {
            "velocity" => e.velocity = true,
            "torque" => e.torque = true,
            "support" => e.support = true,
            other => {
                return Err(invalid(
                    "evidence",
                    "names among 'velocity', 'torque', 'support'",
                    format!("'{other}'"),
                ));
            }
        }
    }
    Ok(e)
}

/// Which links are touched, where, and how hard, one control tick at a
/// time: the velocity constraint, the momentum observer's external torque
/// fitted in the friction cone, and the residual's support, fused over the
/// surface samples of every link (see the Rust crate's `estimator` docs).
#[pyclass(module = "velcontact", frozen)]
pub struct ContactEstimator {
    inner: Mutex<CoreEstimator>,
    model: Arc<Model>,
    /// The estimator's links (fixed at construction), for per-link flags
    /// and the `links` getter without taking the estimator's lock.
    links: Vec<String>,
    clock: Mutex<Option<f64>>,
}

impl ContactEstimator {
    fn flags_of(&self, what: &str, v: &Bound<'_, PyAny>) -> PyResult<Vec<bool>> {
        if let Ok(b) = v.extract::<bool>() {
            return Ok(vec![b]);
        }
        let a: AnyArray<'_> = v.extract()?;
        let (s, d) = data(&a);
        let nl = self.links.len();
        if s.len() != 1 || (s[0] != 1 && s[0] != nl) {
            return Err(shape(
                what,
                &format!("a bool, or shape ({nl},): one flag per estimator link"),
                format!("{s:?}"),
            ));
        }
        Ok(d.iter().map(|&x| x != 0.0).collect())
    }
}

#[pymethods]
impl ContactEstimator {
    /// ``links``: link names (default: every link with collision geometry
    /// that a joint moves). ``detect``: ``"auto"`` (the default: flags when
    /// the first step has ``in_contact``, else effort when it has ``tau``,
    /// else an error naming ``"always"``, as the command chooses),
    /// ``"flags"`` (give ``in_contact``), ``"effort"`` (the momentum
    /// observer on ``tau``; fixed base) or ``"always"``. ``friction``: the friction coefficient of the force's
    /// cone. ``options``: ``spacing`` (m, of the link surfaces),
    /// ``evidence`` (a subset of ``("velocity", "torque", "support")``),
    /// and the Rust ``EstimatorOptions`` by name.
    #[new]
    #[pyo3(signature = (model, links = None, *, detect = "auto", friction = 0.5, **options))]
    fn new(
        model: &RobotModel,
        links: Option<Vec<String>>,
        detect: &str,
        friction: f64,
        options: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let m = model.model();
        let mut o = EstimatorOptions {
            detect: Detection::parse(detect).py()?,
            friction,
            ..Default::default()
        };
        let mut spacing = None;
        if let Some(d) = options {
            for (k, v) in d.iter() {
                let key: String = k.extract()?;
                match key.as_str() {
                    "spacing" => spacing = Some(v.extract::<f64>()?),
                    "evidence" => o.evidence = evidence(&v)?,
                    "observer_gain" => o.observer_gain = v.extract()?,
                    "calibration_time" => o.calibration_time = v.extract()?,
                    "threshold_sigma" => o.threshold_sigma = v.extract()?,
                    "effort_thresholds" => o.effort_thresholds = v.extract()?,
                    "torque_floor" => o.torque_floor = v.extract()?,
                    "torque_delay" => o.torque_delay = v.extract()?,
                    "effort_timing" => o.effort_timing = v.extract()?,
                    "release_fraction" => o.release_fraction = v.extract()?,
                    "release_time" => o.release_time = v.extract()?,
                    "torque_relative" => o.torque_relative = v.extract()?,
                    "velocity_noise" => o.velocity_noise = v.extract()?,
                    "velocity_floor" => o.velocity_floor = v.extract()?,
                    "lookback" => o.lookback = v.extract()?,
                    "settle_time" => o.settle_time = v.extract()?,
                    "correlation_time" => o.correlation_time = v.extract()?,
                    "memory" => o.memory = v.extract()?,
                    "max_slide_speed" => o.max_slide_speed = v.extract()?,
                    "outlier" => o.outlier = v.extract()?,
                    "ambiguity_ratio" => o.ambiguity_ratio = v.extract()?,
                    "ambiguity_distance" => o.ambiguity_distance = v.extract()?,
                    "ambiguity_std" => o.ambiguity_std = v.extract()?,
                    "max_unexplained" => o.max_unexplained = v.extract()?,
                    "max_contacts" => o.max_contacts = v.extract()?,
                    other => {
                        return Err(invalid("options", OPTION_NAMES, format!("'{other}'")));
                    }
                }
            }
        }
        let ids = match links {
            Some(names) => names
                .iter()
                .map(|n| m.link_id(n))
                .collect::<Result<Vec<_>, _>>()
                .py()?,
            None => CoreEstimator::default_links(&m),
        };
        let so = SamplingOptions {
            spacing,
            ..Default::default()
        };
        let mut pairs = Vec::with_capacity(ids.len());
        for id in ids {
            let s = CoreSurface::from_link(&m, id, &so).py()?;
            pairs.push((id, s));
        }
        let inner = CoreEstimator::with_surfaces(&m, pairs, o).py()?;
        let links = inner
            .links()
            .iter()
            .map(|&l| m.link(l).name.clone())
            .collect();
        Ok(Self {
            inner: Mutex::new(inner),
            links,
            model: m,
            clock: Mutex::new(None),
        })
    }

    /// The estimator's links, in the order of per-link flags.
    #[getter]
    fn links(&self) -> Vec<String> {
        self.links.clone()
    }

    /// The detection in effect: ``detect``, with ``"auto"`` chosen at the
    /// first step (``"flags"`` or ``"effort"``).
    #[getter]
    fn detection(&self, py: Python<'_>) -> &'static str {
        state::with(py, &self.inner, |e| e.detection().name())
    }

    /// Whether effort detection found its calibrated offset to be a contact
    /// the log began in (it went away, leaving the torque the model
    /// explains with none) and dropped it; that contact was not reported.
    #[getter]
    fn started_in_contact(&self, py: Python<'_>) -> bool {
        state::with(py, &self.inner, |e| e.started_in_contact())
    }

    /// The efforts' timing fitted in contact-free motion, ``(s, sd)``: the
    /// share of the observer's half-step error the residual carried (1:
    /// efforts measured at their sample, -1: commanded from it, as a
    /// simulator logs) and its standard error (``inf`` before any
    /// contact-free motion with torque changes).
    #[getter]
    fn effort_timing(&self, py: Python<'_>) -> (f64, f64) {
        state::with(py, &self.inner, |e| e.effort_timing())
    }

    /// The robot-level contact's log posterior over the surface samples:
    /// ``{link: (points (n, 3) link frame, log_weights (n,))}`` (stale
    /// outside contact).
    fn log_weights<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let (ids, parts) = state::with(py, &self.inner, |e| {
            let ids = e.links().to_vec();
            let lw = e.log_weights();
            let parts: Vec<(Vec<f64>, Vec<f64>)> = (0..ids.len())
                .map(|k| {
                    let r = e.sample_range(k);
                    let nf = r.len();
                    let pts = e.surfaces()[k].points()[..nf]
                        .iter()
                        .flat_map(|p| [p.x, p.y, p.z])
                        .collect();
                    (pts, lw[r].to_vec())
                })
                .collect();
            (ids, parts)
        });
        let d = PyDict::new(py);
        for (id, (pts, lw)) in ids.iter().zip(parts) {
            let n = lw.len();
            d.set_item(
                &self.model.link(*id).name,
                (
                    PyArray1::from_vec(py, pts).reshape([n, 3])?,
                    PyArray1::from_vec(py, lw),
                ),
            )?;
        }
        Ok(d)
    }

    /// Forgets every contact, the observer and its calibration.
    fn reset(&self, py: Python<'_>) {
        state::with(py, &self.inner, |e| e.reset());
        *self.clock.lock().unwrap_or_else(|e| e.into_inner()) = None;
    }

    /// One control tick; returns the contacts as ``Contact`` objects.
    /// ``t`` (s) defaults to 1 ms after the last step. ``in_contact``: a
    /// bool for the robot, or one per link of ``links``.
    #[pyo3(signature = (q, qd, *, t = None, tau = None, base_pose = None, base_twist = None, in_contact = None))]
    #[allow(clippy::too_many_arguments)]
    fn step(
        &self,
        py: Python<'_>,
        q: AnyArray<'_>,
        qd: AnyArray<'_>,
        t: Option<f64>,
        tau: Option<AnyArray<'_>>,
        base_pose: Option<AnyArray<'_>>,
        base_twist: Option<AnyArray<'_>>,
        in_contact: Option<Bound<'_, PyAny>>,
    ) -> PyResult<Vec<Contact>> {
        let (_, q) = data(&q);
        let (_, qd) = data(&qd);
        let tau = tau.as_ref().map(data).map(|(_, d)| d);
        let bp = base_pose.map(|b| pose("base_pose", &b)).transpose()?;
        let bt = base_twist.map(|b| twist("base_twist", &b)).transpose()?;
        let flags = in_contact
            .map(|v| self.flags_of("in_contact", &v))
            .transpose()?;
        let t = {
            let mut c = self.clock.lock().unwrap_or_else(|e| e.into_inner());
            let t = t.unwrap_or_else(|| c.map_or(0.0, |x| x + 1e-3));
            *c = Some(t);
            t
        };
        let input = StepInput {
            t,
            q: &q,
            qd: &qd,
            tau: tau.as_deref(),
            base_pose: bp,
            base_twist: bt,
            in_contact: flags.as_deref(),
        };
        let out = state::with(py, &self.inner, |e| e.step(&input).map(|o| o.to_vec())).py()?;
        out.iter().map(|e| contact(py, &self.model, e)).collect()
    }

    /// A whole series in Rust: ``t`` ``(T,)``, ``q`` ``(T, nq)``, ``qd``
    /// ``(T, nv)``, and optionally ``tau`` ``(T, nv)``, ``in_contact``
    /// ``(T,)`` or ``(T, len(links))``, ``base_poses`` ``(T, 4, 4)`` or
    /// ``(T, 7)``, ``base_twists`` ``(T, 6)``. Returns a dict of arrays
    /// with one row per step and contact, and a row with link ``""``
    /// (NaN point, flag ``"no_contact"``) at a step without one: ``step``,
    /// ``t``, ``link``, ``point``, ``point_world``, ``normal``, ``force``
    /// (NaN without torques), ``std``, ``probability``, ``flag``. Starts
    /// from the estimator's current state; releases the GIL.
    #[pyo3(signature = (t, q, qd, *, tau = None, in_contact = None, base_poses = None, base_twists = None))]
    #[allow(clippy::too_many_arguments)]
    fn run<'py>(
        &self,
        py: Python<'py>,
        t: AnyArray<'py>,
        q: AnyArray<'py>,
        qd: AnyArray<'py>,
        tau: Option<AnyArray<'py>>,
        in_contact: Option<AnyArray<'py>>,
        base_poses: Option<AnyArray<'py>>,
        base_twists: Option<AnyArray<'py>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let m = self.model.clone();
        let (ts, td) = data(&t);
        if ts.len() != 1 {
            return Err(shape("t", "shape (T,)", format!("{ts:?}")));
        }
        let n = ts[0];
        let nrows = |what: &str, got: usize| -> PyResult<()> {
            if got != n {
                return Err(shape(
                    what,
                    &format!("{n} rows, one per time"),
                    got.to_string(),
                ));
            }
            Ok(())
        };
        let (nq_rows, qs) = rows("q", &q, m.nq())?;
        nrows("q", nq_rows)?;
        let (nqd, qds) = rows("qd", &qd, m.nv())?;
        nrows("qd", nqd)?;
        let taus = match &tau {
            Some(a) => {
                let (r, d) = rows("tau", a, m.nv())?;
                nrows("tau", r)?;
                Some(d)
            }
            None => None,
        };
        let nl = self.links.len();
        let flags: Option<(usize, Vec<bool>)> = match &in_contact {
            Some(a) => {
                let (s, d) = data(a);
                let width = match s.as_slice() {
                    [r] if *r == n => 1,
                    [r, w] if *r == n && (*w == 1 || *w == nl) => *w,
                    _ => {
                        return Err(shape(
                            "in_contact",
                            &format!("shape ({n},) or ({n}, {nl})"),
                            format!("{s:?}"),
                        ));
                    }
                };
                velcontact_core::error::check_finite("in_contact", &d).py()?;
                Some((width, d.iter().map(|&x| x != 0.0).collect()))
            }
            None => None,
        };
        let bps = base_poses.map(|b| poses("base_poses", &b, n)).transpose()?;
        let bts = base_twists
            .map(|b| twists("base_twists", &b, n))
            .transpose()?;
        let (nq, nv) = (m.nq(), m.nv());
        let out = state::with_released(py, &self.inner, |e| {
            let mut out: Vec<(usize, Option<ContactEstimate>)> = Vec::new();
            for k in 0..n {
                let input = StepInput {
                    t: td[k],
                    q: &qs[k * nq..(k + 1) * nq],
                    qd: &qds[k * nv..(k + 1) * nv],
                    tau: taus.as_ref().map(|d| &d[k * nv..(k + 1) * nv]),
                    base_pose: bps.as_ref().map(|b| b[k]),
                    base_twist: bts.as_ref().map(|b| b[k]),
                    in_contact: flags.as_ref().map(|(w, f)| &f[k * w..(k + 1) * w]),
                };
                let est = e.step(&input)?;
                if est.is_empty() {
                    out.push((k, None));
                }
                out.extend(est.iter().map(|x| (k, Some(*x))));
            }
            Ok::<_, velcontact_core::Error>(out)
        })
        .py()?;
        let r = out.len();
        let nan3 = [f64::NAN; 3];
        let pick3 = |f: &dyn Fn(&ContactEstimate) -> [f64; 3]| {
            let v: Vec<f64> = out
                .iter()
                .flat_map(|(_, e)| e.as_ref().map_or(nan3, f))
                .collect();
            PyArray1::from_vec(py, v).reshape([r, 3])
        };
        let pick = |f: &dyn Fn(&ContactEstimate) -> f64| {
            let v: Vec<f64> = out
                .iter()
                .map(|(_, e)| e.as_ref().map_or(f64::NAN, f))
                .collect();
            PyArray1::from_vec(py, v)
        };
        let d = PyDict::new(py);
        d.set_item(
            "step",
            PyArray1::from_vec(py, out.iter().map(|(k, _)| *k as i64).collect()),
        )?;
        d.set_item(
            "t",
            PyArray1::from_vec(py, out.iter().map(|(k, _)| td[*k]).collect()),
        )?;
        let names: Vec<&str> = out
            .iter()
            .map(|(_, e)| e.as_ref().map_or("", |e| m.link(e.link).name.as_str()))
            .collect();
        let np = py.import("numpy")?;
        d.set_item("link", np.call_method1("array", (names,))?)?;
        d.set_item("point", pick3(&|e| e.point.into())?)?;
        d.set_item("point_world", pick3(&|e| e.point_world.into())?)?;
        d.set_item("normal", pick3(&|e| e.normal.into())?)?;
        d.set_item("force", pick3(&|e| e.force.map_or(nan3, |f| f.into()))?)?;
        d.set_item("std", pick(&|e| e.std))?;
        d.set_item("probability", pick(&|e| e.probability))?;
        let flag_names: Vec<&str> = out
            .iter()
            .map(|(_, e)| e.as_ref().map_or("no_contact", |e| e.flag.name()))
            .collect();
        d.set_item("flag", np.call_method1("array", (flag_names,))?)?;
        Ok(d)
    }
}
