//! One log from its file to its rows: decoded ([`super::decode_path`]),
//! then localized per link ([`super::localize`]) or run through the
//! run-time estimator ([`super::estimate::estimate`]), every row handed to
//! the caller as an [`Emit`]. The command's outputs and Python's
//! `localize_log` both take their rows from here, so they cannot differ.

use std::path::Path;

use anyhow::{Context, Result};
use nalgebra::Isometry3;
use velcontact_core::estimator::{ContactEstimate, StepInput};

use super::estimate::{choose_detection, estimate};
use super::joints::ModelJoints;
use super::run::{Outcome, Prepared, Row, StepCandidates, localize_steps};
use super::series::decode_path;
use super::settings::Settings;
use super::steps::{SeriesSteps, StepSource};
use super::stream::{StreamSteps, survey};
use crate::io::table::Layout;

/// One row of results, as the run produced it.
pub enum Emit<'a> {
    /// A step of one link of the per-link localizers, with the link's pose
    /// (world) and the candidate set its tracker used (link frame).
    Track(&'a Row, &'a Isometry3<f64>, &'a StepCandidates<'a>),
    /// A step of the run-time estimator: its stamp (ns), its input and
    /// its contacts (empty without contact).
    Estimate(i64, &'a StepInput<'a>, &'a [ContactEstimate]),
}

/// The rows' layout for these settings.
pub fn layout_of(s: &Settings) -> Layout {
    if s.estimator() {
        Layout::Estimate
    } else {
        Layout::Tracker
    }
}

/// The rows' layout, and the names their link indices refer to: the
/// settings' links, or the model's for the estimator.
pub fn layout(s: &Settings, p: &Prepared) -> (Layout, Vec<String>) {
    match layout_of(s) {
        Layout::Estimate => (
            Layout::Estimate,
            p.model.links().iter().map(|l| l.name.clone()).collect(),
        ),
        Layout::Tracker => (
            Layout::Tracker,
            s.links.iter().map(|l| l.0.clone()).collect(),
        ),
    }
}

/// Streams the log at `path` and localizes over it, calling `emit` with
/// every row in order; `progress` (when given) is sized from the survey's
/// steps and advanced per step. The log is read twice, a survey and then
/// the steps ([`super::stream`]), so memory does not grow with its
/// length. Returns what the file gave.
pub fn process(
    s: &Settings,
    p: &Prepared,
    path: &Path,
    progress: Option<&indicatif::ProgressBar>,
    emit: impl FnMut(Emit<'_>) -> Result<()> + Send,
) -> Result<Outcome> {
    let name = path.display().to_string();
    // A pipe or a device cannot be read twice.
    if let Ok(meta) = std::fs::metadata(path)
        && !meta.is_file()
        && !meta.is_dir()
    {
        anyhow::bail!(
            "{name}: not a regular file (a pipe or a device?); a log is read twice, a survey and \
             then its steps, so save it to a file first"
        );
    }
    let joints = ModelJoints::of(&p.model);
    let survey = velcontact_core::on_pool(|| survey(path, &name, s, &joints))?;
    let mut steps = StreamSteps::new(path, &name, s, &joints, survey);
    process_steps(s, p, &mut steps, &name, progress, emit)
}

/// [`process`] over the steps of a series decoded in memory: the same
/// rows, to the bit (the reference the streaming is tested against).
pub fn process_in_memory(
    s: &Settings,
    p: &Prepared,
    path: &Path,
    progress: Option<&indicatif::ProgressBar>,
    emit: impl FnMut(Emit<'_>) -> Result<()> + Send,
) -> Result<Outcome> {
    let name = path.display().to_string();
    let series = decode_path(path, s, &p.model)?;
    let mut steps = SeriesSteps::new(&series, s.floating_base, p.model.nq(), &name);
    process_steps(s, p, &mut steps, &name, progress, emit)
}

/// [`process`] over any source of steps.
fn process_steps(
    s: &Settings,
    p: &Prepared,
    steps: &mut (dyn StepSource + Send),
    name: &str,
    progress: Option<&indicatif::ProgressBar>,
    mut emit: impl FnMut(Emit<'_>) -> Result<()> + Send,
) -> Result<Outcome> {
    if let Some(pb) = progress {
        pb.set_style(
            indicatif::ProgressStyle::with_template(
                "{prefix:>20} [{bar:30}] {pos}/{len} steps, {eta} left",
            )
            .expect("template")
            .progress_chars("=> "),
        );
        // Sized from the survey's steps; its rate (and so its ETA) counts
        // from here, not from the start of the survey, when no step
        // advanced.
        pb.set_length(steps.info().steps as u64);
        pb.set_position(0);
        pb.reset_eta();
    }
    match &p.estimator {
        Some(est) => {
            let (detect, note) =
                choose_detection(s, steps.info(), &p.model).with_context(|| name.to_string())?;
            let mut out = velcontact_core::on_pool(|| {
                estimate(
                    s,
                    est,
                    &p.model,
                    steps,
                    name,
                    detect,
                    progress,
                    |t_ns, input, c| emit(Emit::Estimate(t_ns, input, c)),
                )
            })?;
            out.notes.push(note);
            Ok(out)
        }
        None => localize_steps(s, p, steps, name, progress, |row, pose, cands| {
            emit(Emit::Track(row, pose, cands))
        }),
    }
}
