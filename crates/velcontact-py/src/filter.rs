//! `velcontact.ParticleFilter` and `velcontact.SpatialLocalizer`.

use std::sync::Mutex;

use nalgebra::Vector3;
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use velcontact_core::filter::{
    FilterOptions, MotionModel, ParticleFilter as CoreFilter, WorldCandidates,
};
use velcontact_core::localize::SpatialLocalizer as CoreSpatial;

use crate::arrays::{AnyArray, data, pose, poses, rows, twists};
use crate::errors::{IntoPy, invalid, shape};
use crate::robot::RobotModel;
use crate::state;
use crate::surface::{Surface, vec3s};

fn motion_model(name: &str, switch_prob: f64) -> PyResult<MotionModel> {
    // Checked whatever the model, so a mistyped probability is never
    // silently ignored.
    if !(0.0..=1.0).contains(&switch_prob) {
        return Err(invalid(
            "switch_prob",
            "a probability in [0, 1]",
            format!("{switch_prob}"),
        ));
    }
    match name {
        "stationary" => Ok(MotionModel::Stationary),
        "moving" => Ok(MotionModel::Moving),
        "mixture" => Ok(MotionModel::Mixture { switch_prob }),
        other => Err(invalid(
            "motion_model",
            "'stationary', 'moving' or 'mixture'",
            format!("'{other}'"),
        )),
    }
}

fn candidate_set(
    points: &AnyArray<'_>,
    segments: Option<&AnyArray<'_>>,
) -> PyResult<WorldCandidates> {
    let (_, d) = rows("candidates_world", points, 3)?;
    let mut set = WorldCandidates {
        points: d
            .chunks(3)
            .map(|c| Vector3::new(c[0], c[1], c[2]))
            .collect(),
        segments: Vec::new(),
    };
    if let Some(s) = segments {
        let (_, sd) = rows("segments", s, 2)?;
        for (i, c) in sd.chunks(2).enumerate() {
            if c.iter().any(|x| *x < 0.0 || x.fract() != 0.0) {
                return Err(invalid(
                    &format!("segments[{i}]"),
                    "non-negative integer point indices",
                    format!("{c:?}"),
                ));
            }
            set.segments.push([c[0] as u32, c[1] as u32]);
        }
    }
    Ok(set)
}

/// A particle filter over candidate sets in the world frame (Sec. VI-B):
/// motion of eq. 13, measurement of eq. 14 as corrected (nearest candidate,
/// inverse covariance), systematic resampling. Bit-for-bit repeatable for a
/// seed whatever the thread count.
#[pyclass(module = "velcontact", frozen)]
pub struct ParticleFilter {
    inner: Mutex<CoreFilter>,
}

impl ParticleFilter {
    /// The filter, for work that runs no Python code (see [`state`]).
    fn with<R: Send>(&self, py: Python<'_>, f: impl FnOnce(&mut CoreFilter) -> R + Send) -> R {
        state::with(py, &self.inner, f)
    }
}

#[pymethods]
impl ParticleFilter {
    /// ``motion_model``: ``"stationary"`` (the contact is fixed in the
    /// world), ``"moving"`` (it moves with the link; give ``link_motion`` to
    /// ``step``) or ``"mixture"`` (both, switching with ``switch_prob``).
    /// ``alpha_slow`` and ``alpha_fast`` are the rates of the long- and
    /// short-term likelihood averages of augmented MCL: when the short one
    /// falls below the long one, a fraction ``1 - fast / slow`` of the
    /// particles is drawn afresh from the step's candidates
    /// (``alpha_fast=0`` turns it off).
    #[new]
    #[pyo3(signature = (num_particles, *, motion_std, measurement_std, motion_model = "stationary", seed = 0, moving_std = None, switch_prob = 0.05, resample_threshold = 0.5, alpha_slow = 0.001, alpha_fast = 0.1))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        num_particles: usize,
        motion_std: f64,
        measurement_std: f64,
        motion_model: &str,
        seed: u64,
        moving_std: Option<f64>,
        switch_prob: f64,
        resample_threshold: f64,
        alpha_slow: f64,
        alpha_fast: f64,
    ) -> PyResult<Self> {
        let opts = FilterOptions {
            num_particles,
            motion_std,
            measurement_std,
            motion_model: self::motion_model(motion_model, switch_prob)?,
            moving_std,
            seed,
            resample_threshold,
            converge_std: None,
            alpha_slow,
            alpha_fast,
        };
        Ok(Self {
            inner: Mutex::new(CoreFilter::new(opts).py()?),
        })
    }

    /// Initializes the particles on the first candidate set ``(k, 3)``
    /// (world), optionally joined by ``segments`` ``(s, 2)``.
    #[pyo3(signature = (points_world, *, segments = None))]
    fn reset<'py>(
        &self,
        py: Python<'py>,
        points_world: AnyArray<'py>,
        segments: Option<AnyArray<'py>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let set = candidate_set(&points_world, segments.as_ref())?;
        let e = state::with_released(py, &self.inner, |f| f.reset(&set).map(|e| e.mean)).py()?;
        Ok(PyArray1::from_slice(py, e.as_slice()))
    }

    /// One step against ``candidates_world`` ``(k, 3)`` (and ``segments``);
    /// ``link_motion`` ``(4, 4)`` is the link's displacement since the last
    /// step, ``H_W,L(t) H_W,L(t-1)^-1``, for the moving hypothesis. Returns
    /// the weighted mean ``(3,)``. Releases the GIL.
    #[pyo3(signature = (candidates_world, *, segments = None, link_motion = None))]
    fn step<'py>(
        &self,
        py: Python<'py>,
        candidates_world: AnyArray<'py>,
        segments: Option<AnyArray<'py>>,
        link_motion: Option<AnyArray<'py>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let set = candidate_set(&candidates_world, segments.as_ref())?;
        let motion = link_motion.map(|m| pose("link_motion", &m)).transpose()?;
        let e = state::with_released(py, &self.inner, |f| {
            f.step(&set, motion.as_ref()).map(|e| e.mean)
        })
        .py()?;
        Ok(PyArray1::from_slice(py, e.as_slice()))
    }

    /// ``(n, 3)`` particles (world). Their order is not kept from step to
    /// step: each step groups them by grid cell, and resampling copies
    /// them; ``weights`` are in the same order.
    #[getter]
    fn particles<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let p = self.with(py, |f| f.particles().to_vec());
        vec3s(py, p.into_iter())
    }

    /// ``(n,)`` normalized weights.
    #[getter]
    fn weights<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.with(py, |f| f.weights().to_vec()))
    }

    /// ``(n,)`` whether each particle holds the moving hypothesis.
    #[getter]
    fn moving<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        PyArray1::from_vec(py, self.with(py, |f| f.moving().to_vec()))
    }

    /// ``(3,)`` weighted mean of the particles.
    fn estimate<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let e = self
            .with(py, |f| f.estimate().map(|e| e.mean))
            .ok_or_else(|| invalid("filter", "reset() first", "a filter never reset".into()))?;
        Ok(PyArray1::from_slice(py, e.as_slice()))
    }

    /// ``(3, 3)`` weighted covariance of the particles.
    fn covariance<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let c = self
            .with(py, |f| f.estimate().map(|e| e.covariance))
            .ok_or_else(|| invalid("filter", "reset() first", "a filter never reset".into()))?;
        PyArray1::from_vec(py, c.transpose().as_slice().to_vec()).reshape([3, 3])
    }

    /// Whether the cloud's largest standard deviation is below the
    /// measurement standard deviation.
    #[getter]
    fn converged(&self, py: Python<'_>) -> bool {
        self.with(py, |f| f.estimate().is_some_and(|e| e.converged))
    }

    /// Separate modes (several contacts, or points the motion cannot tell
    /// apart): the peaks of the weight density under a flat kernel of
    /// ``radius`` (found by mean shift), each with the particles within
    /// ``radius`` of it: ``[(point (3,), weight), ...]``, heaviest first;
    /// ``radius`` defaults to three measurement standard deviations.
    #[pyo3(signature = (*, radius = None, min_weight = 0.05))]
    fn modes<'py>(
        &self,
        py: Python<'py>,
        radius: Option<f64>,
        min_weight: f64,
    ) -> PyResult<Vec<(Bound<'py, PyArray1<f64>>, f64)>> {
        let std = self.with(py, |f| f.options().measurement_std);
        let r = radius.unwrap_or(3.0 * std);
        if !(r > 0.0 && r.is_finite()) {
            return Err(invalid("radius", "a positive length in m", format!("{r}")));
        }
        let modes = state::with_released(py, &self.inner, |f| f.modes(r, min_weight));
        Ok(modes
            .into_iter()
            .map(|(p, w)| (PyArray1::from_slice(py, p.as_slice()), w))
            .collect())
    }
}

/// The whole spatial pipeline for one link: joint states (and, for a
/// floating body, base poses and body twists) to a world-frame contact
/// estimate per step.
#[pyclass(module = "velcontact", frozen)]
pub struct SpatialLocalizer {
    inner: CoreSpatial,
    model: std::sync::Arc<velcontact_core::model::Model>,
}

#[pymethods]
impl SpatialLocalizer {
    /// ``filter_options``: any of ``num_particles``, ``motion_std``,
    /// ``measurement_std``, ``motion_model``, ``seed``, ``moving_std``,
    /// ``switch_prob``, ``resample_threshold``, ``alpha_slow``,
    /// ``alpha_fast``, and ``project_to_surface`` (move the particles onto
    /// the link's surface each step; off by default); the rest default
    /// from the surface (``measurement_std`` 1e-3 of its radius within
    /// 20 um and 1 mm, ``motion_std`` a fifth of it), which works untuned
    /// on links from about 1 to 50 cm.
    #[new]
    #[pyo3(signature = (model, link, surface, **filter_options))]
    fn new(
        model: &RobotModel,
        link: &str,
        surface: &Surface,
        filter_options: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let m = model.model();
        let id = m.link_id(link).py()?;
        let mut fo = CoreSpatial::default_filter_options(&surface.inner);
        let mut switch_prob = 0.05;
        let mut model_name = "stationary".to_string();
        let mut project = false;
        if let Some(d) = filter_options {
            for (k, v) in d.iter() {
                let key: String = k.extract()?;
                match key.as_str() {
                    "num_particles" => fo.num_particles = v.extract()?,
                    "motion_std" => fo.motion_std = v.extract()?,
                    "measurement_std" => fo.measurement_std = v.extract()?,
                    "moving_std" => fo.moving_std = v.extract()?,
                    "seed" => fo.seed = v.extract()?,
                    "resample_threshold" => fo.resample_threshold = v.extract()?,
                    "alpha_slow" => fo.alpha_slow = v.extract()?,
                    "alpha_fast" => fo.alpha_fast = v.extract()?,
                    "switch_prob" => switch_prob = v.extract()?,
                    "motion_model" => model_name = v.extract()?,
                    "project_to_surface" => project = v.extract()?,
                    other => {
                        return Err(invalid(
                            "filter_options",
                            "num_particles, motion_std, measurement_std, motion_model, seed, moving_std, switch_prob, resample_threshold, alpha_slow, alpha_fast or project_to_surface",
                            format!("'{other}'"),
                        ));
                    }
                }
            }
        }
        fo.motion_model = motion_model(&model_name, switch_prob)?;
        let inner = CoreSpatial::new((*surface.inner).clone(), id, Some(fo))
            .and_then(|s| s.with_projection(project))
            .py()?;
        Ok(Self { inner, model: m })
    }

    /// ``(T, 3)`` world-frame estimates (NaN outside contact) for ``q``,
    /// ``qd`` ``(T, nq)`` and ``in_contact`` ``(T,)``; ``base_poses``
    /// ``(T, 4, 4)`` or ``(T, 7)`` and ``base_twists`` ``(T, 6)`` (body
    /// twists ``[v; w]`` of the base) for a floating body. With ``t``
    /// (s, increasing) each contact's impact is found in the twists, up to
    /// 60 ms before the flag rises and 40 ms after, so a flag that lags or
    /// leads gives the same answer. Releases the GIL.
    #[pyo3(signature = (q, qd, in_contact, *, base_poses = None, base_twists = None, t = None))]
    #[allow(clippy::too_many_arguments)]
    fn localize_series<'py>(
        &self,
        py: Python<'py>,
        q: AnyArray<'py>,
        qd: AnyArray<'py>,
        in_contact: AnyArray<'py>,
        base_poses: Option<AnyArray<'py>>,
        base_twists: Option<AnyArray<'py>>,
        t: Option<AnyArray<'py>>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let m = &self.model;
        let in_contact = crate::arrays::flags_any("in_contact", &in_contact)?;
        let n = in_contact.len();
        let (_, qs) = if m.nq() == 0 {
            (n, std::borrow::Cow::Owned(Vec::new()))
        } else {
            rows("q", &q, m.nq())?
        };
        let (_, qds) = if m.nq() == 0 {
            (n, std::borrow::Cow::Owned(Vec::new()))
        } else {
            rows("qd", &qd, m.nv())?
        };
        if m.nq() == 0 {
            let (s, _) = data(&q);
            if s.first().copied().unwrap_or(0) != n {
                return Err(shape(
                    "q",
                    &format!("shape ({n}, 0)"),
                    format!("shape {s:?}"),
                ));
            }
        }
        let bp = base_poses.map(|b| poses("base_poses", &b, n)).transpose()?;
        let bt = base_twists
            .map(|b| twists("base_twists", &b, n))
            .transpose()?;
        let tv = t
            .map(|t| crate::arrays::vector("t", &t, n).map(|c| c.into_owned()))
            .transpose()?;
        if let Some(tv) = &tv {
            velcontact_core::error::check_times("t", tv).py()?;
        }
        let est = py
            .detach(|| {
                self.inner.localize_series_timed(
                    m,
                    &qs,
                    &qds,
                    &in_contact,
                    tv.as_deref(),
                    bp.as_deref(),
                    bt.as_deref(),
                )
            })
            .py()?;
        let flat: Vec<f64> = est
            .iter()
            .flat_map(|e| e.map(|p| [p.x, p.y, p.z]).unwrap_or([f64::NAN; 3]))
            .collect();
        PyArray1::from_vec(py, flat).reshape([n, 3])
    }
}
