//! A joint-state message as a row of the series' columns, or why it is
//! skipped: one rule for the in-memory decoding, the streaming survey and
//! the streaming pass, so that they keep and skip the same messages.

use anyhow::{Result, bail};

use crate::io::mcap_scan::JointState;

/// Which joints the series' columns hold.
#[derive(Clone, Copy)]
pub(crate) enum Columns<'a> {
    /// The model's movable joints, in `q` order.
    Model(&'a [String]),
    /// The joints a caller asked for.
    Given(&'a [String]),
    /// The first joint state's names.
    First,
}

/// What [`JointRows::push`] did with a message.
pub(crate) enum Kept {
    /// Its row was appended; whether it carried velocities, and finite
    /// efforts for every column.
    Row { velocity: bool, effort: bool },
    /// It was skipped, for this reason ("file: topic T, message N: why").
    Skipped(String),
}

/// The columns of a log's joint states and the map from each message's
/// names to them (rebuilt when a message's names change).
pub(crate) struct JointRows<'a> {
    columns: Columns<'a>,
    /// The columns' joint names (for [`Columns::First`], empty until the
    /// first message).
    pub(crate) names: Vec<String>,
    /// Names in the messages that are not columns, in order of appearance.
    pub(crate) extra_names: Vec<String>,
    named: bool,
    idx: Vec<usize>,
    file: &'a str,
    topic: &'a str,
}

impl<'a> JointRows<'a> {
    /// Rows of `columns` for the joint states on `topic` of the log `file`.
    pub(crate) fn new(columns: Columns<'a>, file: &'a str, topic: &'a str) -> Self {
        let names = match columns {
            Columns::Model(j) | Columns::Given(j) => j.to_vec(),
            Columns::First => Vec::new(),
        };
        Self {
            named: !matches!(columns, Columns::First),
            columns,
            names,
            extra_names: Vec::new(),
            idx: Vec::new(),
            file,
            topic,
        }
    }

    /// Appends message `index`'s positions, velocities (NaN where it has
    /// none) and efforts (NaN unless finite for every column) to `q`, `qd`
    /// and `tau`, or says why it is skipped (arrays that do not match its
    /// names, non-finite positions or velocities). A message that lacks a
    /// column's joint is an error: the log does not fit the columns.
    pub(crate) fn push(
        &mut self,
        js: &JointState,
        index: u64,
        q: &mut Vec<f64>,
        qd: &mut Vec<f64>,
        tau: &mut Vec<f64>,
    ) -> Result<Kept> {
        if !self.named {
            self.named = true;
            self.names = js.name.clone();
            self.idx.clear();
        }
        let nq = self.names.len();
        if js.names_changed || self.idx.is_empty() && nq > 0 {
            self.idx.clear();
            let mut missing = Vec::new();
            for n in &self.names {
                match js.name.iter().position(|m| m == n) {
                    Some(i) => self.idx.push(i),
                    None => missing.push(n.clone()),
                }
            }
            if !missing.is_empty() {
                let whose = match self.columns {
                    Columns::Model(_) => "model's movable joints",
                    Columns::Given(_) => "joints asked for",
                    Columns::First => "first message's joints",
                };
                bail!(
                    "{}: topic {}, message {index}: the joint states lack the {whose} {missing:?} (they have {:?})",
                    self.file,
                    self.topic,
                    js.name
                );
            }
            for e in js.name.iter().filter(|n| !self.names.contains(n)) {
                if !self.extra_names.contains(e) {
                    self.extra_names.push(e.clone());
                }
            }
        }
        let idx = &self.idx;
        let ok = js.position.len() == js.name.len()
            && (js.velocity.is_empty() || js.velocity.len() == js.name.len());
        let finite = ok
            && idx.iter().all(|&i| {
                js.position[i].is_finite() && js.velocity.get(i).is_none_or(|v| v.is_finite())
            });
        if !(ok && finite) {
            return Ok(Kept::Skipped(format!(
                "{}: topic {}, message {index}: {}",
                self.file,
                self.topic,
                if !ok {
                    "array lengths differ from the names"
                } else {
                    "non-finite values"
                }
            )));
        }
        q.extend(idx.iter().map(|&i| js.position[i]));
        qd.extend(
            idx.iter()
                .map(|&i| js.velocity.get(i).copied().unwrap_or(f64::NAN)),
        );
        let effort =
            js.effort.len() == js.name.len() && idx.iter().all(|&i| js.effort[i].is_finite());
        tau.extend(
            idx.iter()
                .map(|&i| if effort { js.effort[i] } else { f64::NAN }),
        );
        Ok(Kept::Row {
            velocity: !js.velocity.is_empty(),
            effort,
        })
    }
}
