//! The steps a run reads, one at a time in stamp order, and where they
//! come from: a series decoded in memory ([`SeriesSteps`]) or a file
//! streamed in bounded memory ([`super::stream::StreamSteps`]). Both give
//! the same steps, to the bit, so a run does not depend on which it had.

use anyhow::Result;

use super::series::{BaseState, Series, step_inputs};

/// One joint-state step, with what its kinematics need.
pub struct Step<'a> {
    /// Header stamp (ns).
    pub stamp_ns: i64,
    /// Time (s) from the log's first message.
    pub t: f64,
    /// Positions, in the model's `q` order.
    pub q: &'a [f64],
    /// Velocities: the logged ones, or differentiated from the positions
    /// (backward difference, zero at the first step) when some joint state
    /// of the log has none.
    pub qd: &'a [f64],
    /// Efforts (NaN unless the message had finite ones for every joint).
    pub tau: &'a [f64],
    /// A floating base's pose and body twist at the stamp, or why the step
    /// has none; `None` for a fixed base.
    pub base: Option<BaseState>,
    /// The contact topic's last flag at or before the stamp (false before
    /// the first, or without a contact topic).
    pub contact: bool,
}

/// What a log holds beside its steps, known before the first step.
#[derive(Clone, Debug, Default)]
pub struct LogInfo {
    /// Joint states kept (duplicates of a stamp included): the length of a
    /// progress bar.
    pub steps: usize,
    /// Whether every joint state carried finite efforts for every joint.
    pub have_effort: bool,
    /// Names in the messages that the model does not have.
    pub extra_names: Vec<String>,
    /// The log's `std_msgs/msg/Bool` topics: contact flags that
    /// `--contact-topic` could name, for the summary's hint.
    pub flag_topics: Vec<String>,
}

/// The topics of `scan` that carry `std_msgs/msg/Bool`.
pub fn flag_topics(scan: &crate::io::mcap_scan::Scan) -> Vec<String> {
    scan.topics
        .iter()
        .filter(|(_, s)| s.schema == "std_msgs/msg/Bool")
        .map(|(t, _)| t.clone())
        .collect()
}

/// A log's steps, handed over one at a time.
pub trait StepSource {
    /// What the log holds.
    fn info(&self) -> &LogInfo;
    /// Calls `f` with every step in stamp order; returns the log's skipped
    /// messages with the reason (the scan's notes, then the joint states
    /// skipped, then the duplicates of a stamp).
    fn run(&mut self, f: &mut dyn FnMut(&Step<'_>) -> Result<()>) -> Result<Vec<String>>;
}

/// The steps of a series decoded in memory.
pub struct SeriesSteps<'a> {
    series: &'a Series,
    info: LogInfo,
    floating_base: bool,
    nq: usize,
    name: &'a str,
}

impl<'a> SeriesSteps<'a> {
    /// The steps of `series` (of the log `name`) for a model of `nq`
    /// coordinates, with a floating base or not.
    pub fn new(series: &'a Series, floating_base: bool, nq: usize, name: &'a str) -> Self {
        Self {
            info: LogInfo {
                steps: series.stamps.len(),
                have_effort: series.have_effort,
                extra_names: series.extra_names.clone(),
                flag_topics: flag_topics(&series.scan),
            },
            series,
            floating_base,
            nq,
            name,
        }
    }
}

impl StepSource for SeriesSteps<'_> {
    fn info(&self) -> &LogInfo {
        &self.info
    }

    fn run(&mut self, f: &mut dyn FnMut(&Step<'_>) -> Result<()>) -> Result<Vec<String>> {
        let (series, nq) = (self.series, self.nq);
        let (t, qd, base) = step_inputs(series, self.floating_base, nq, self.name)?;
        for (k, &stamp_ns) in series.stamps.iter().enumerate() {
            let i = series.contact.partition_point(|c| c.0 <= stamp_ns);
            f(&Step {
                stamp_ns,
                t: t[k],
                q: &series.q[k * nq..(k + 1) * nq],
                qd: &qd[k * nq..(k + 1) * nq],
                tau: &series.tau[k * nq..(k + 1) * nq],
                base: base.as_ref().map(|b| b[k]),
                contact: i > 0 && series.contact[i - 1].1,
            })?;
        }
        Ok(series.scan.skipped.clone())
    }
}
