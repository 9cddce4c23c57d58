//! A tracked series and the tracker's options, to and from Python.

use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use velcontact_core::localize::TrackerOptions;

use crate::errors::IntoPy;

/// Tracker steps as `(estimates (T, 3), counts (T,))`, NaN where there is no estimate.
pub(crate) fn series_arrays<'py>(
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
pub(crate) fn alternatives_dict<'py>(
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
/// The tracker's options from keyword arguments, each checked by name and
/// then all together ([`TrackerOptions::validate`]).
pub(crate) fn tracker_options_from(
    d: Option<&Bound<'_, pyo3::types::PyDict>>,
) -> PyResult<TrackerOptions> {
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
pub(crate) type SeriesResult<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<i64>>);
