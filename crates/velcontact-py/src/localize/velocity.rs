//! `velcontact.VelocityLocalizer`: Algorithm 1 on one surface, one step or
//! a whole series.

use std::sync::Arc;

use nalgebra::Matrix6;
use numpy::PyArray1;
use pyo3::prelude::*;
use rayon::prelude::*;
use velcontact_core::localize::{self as loc, ContactTracker, LocalizerOptions};
use velcontact_core::spatial::Twist;

use super::candidates::Candidates;
use super::series::{alternatives_dict, series_arrays, tracker_options_from};
use crate::arrays::{AnyArray, data, rows};
use crate::errors::{IntoPy, shape};
use crate::surface::Surface;

/// Velocity-based contact localization on one surface (Algorithm 1, eq. 9,
/// exact zero sets). With no options it works at any link speed: exact zero
/// sets, and a threshold relative to the motion where one is needed.
#[pyclass(module = "velcontact", frozen)]
pub struct VelocityLocalizer {
    inner: Arc<loc::VelocityLocalizer>,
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
            inner: Arc::new(loc::VelocityLocalizer::new((*surface.inner).clone(), opts).py()?),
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
            .detach(|| {
                let mut c = loc::Candidates::default();
                self.inner
                    .candidates_unclustered_into(&t, tb.as_ref(), cov.as_ref(), &mut c)
                    .map(|()| c)
            })
            .py()?;
        Ok(Candidates::lazy(c, Arc::clone(&self.inner)))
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
        let mut tracker = ContactTracker::new((*self.inner).clone(), options);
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
