//! Python bindings of velcontact: a thin pyo3 layer over `velcontact-core`.
//!
//! The compiled module is `velcontact._velcontact`; users import
//! `velcontact`, whose `__init__.py` re-exports it beside the exception
//! classes of `velcontact.errors`.

mod arrays;
mod cli;
mod errors;
mod estimator;
mod filter;
mod localize;
mod logs;
pub(crate) mod robot;
mod signal;
mod state;
mod surface;

use pyo3::prelude::*;

/// The compiled core of the `velcontact` package.
#[pymodule]
fn _velcontact(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<robot::RobotModel>()?;
    m.add_class::<surface::Surface>()?;
    m.add_class::<localize::VelocityLocalizer>()?;
    m.add_class::<localize::Candidates>()?;
    m.add_class::<localize::Cluster>()?;
    m.add_class::<localize::PositionLocalizer>()?;
    m.add_class::<localize::TorqueLocalizer>()?;
    m.add_class::<localize::MomentumObserver>()?;
    m.add_class::<filter::ParticleFilter>()?;
    m.add_class::<filter::SpatialLocalizer>()?;
    m.add_class::<estimator::ContactEstimator>()?;
    m.add_class::<estimator::Contact>()?;
    m.add_class::<estimator::Alternative>()?;
    m.add_class::<signal::LowPass>()?;
    m.add_class::<signal::FiniteDifference>()?;
    m.add_function(wrap_pyfunction!(signal::quantize, m)?)?;
    m.add_function(wrap_pyfunction!(signal::finite_difference, m)?)?;
    m.add_function(wrap_pyfunction!(cli::run_cli, m)?)?;
    m.add_function(wrap_pyfunction!(logs::read_joint_states, m)?)?;
    m.add_class::<logs::LogRun>()?;
    m.add_function(wrap_pyfunction!(logs::localize_file, m)?)?;
    Ok(())
}
