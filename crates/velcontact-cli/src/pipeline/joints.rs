//! A joint-state message as a row of the series' columns, or why it is
//! skipped: one rule for the in-memory decoding, the streaming survey and
//! the streaming pass, so that they keep and skip the same messages.

use anyhow::Result;
use velcontact_core::model::{JointCoordinate, Model};

use crate::io::mcap_scan::JointState;

/// A model's joint-state columns: the names of `q`, and the mimic joints
/// whose logged efforts fold into their leaders' columns.
///
/// A driver logs a mimic follower as a joint of its own (the Panda's
/// second finger); the model has no coordinate for it. By virtual work,
/// with `theta_f = m q_l + offset`, the generalized effort on `q_l` is
/// `tau_l + m tau_f`: dropping the follower's effort leaves its share in
/// the leader's residual, which reads as an external force.
pub struct ModelJoints {
    /// The names of `q`, in order.
    pub(crate) names: Vec<String>,
    /// Per mimic joint: its name, its leader's column and its multiplier.
    followers: Vec<(String, usize, f64)>,
}

impl ModelJoints {
    /// The columns of `model`'s configuration.
    pub fn of(model: &Model) -> Self {
        let followers = model
            .joints()
            .iter()
            .filter_map(|j| match &j.coordinate {
                JointCoordinate::Mimic {
                    index, multiplier, ..
                } => Some((j.name.clone(), *index, *multiplier)),
                JointCoordinate::Independent { .. } => None,
            })
            .collect();
        Self {
            names: model.joint_names().to_vec(),
            followers,
        }
    }

    /// The number of columns.
    pub(crate) fn len(&self) -> usize {
        self.names.len()
    }
}

/// Which joints the series' columns hold.
#[derive(Clone, Copy)]
pub(crate) enum Columns<'a> {
    /// The model's movable joints, in `q` order, with the efforts of mimic
    /// joints folded into their leaders'.
    Model(&'a ModelJoints),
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
    /// Per mimic follower in the message: its index there, its leader's
    /// column and its multiplier.
    fidx: Vec<(usize, usize, f64)>,
    file: &'a str,
    topic: &'a str,
}

impl<'a> JointRows<'a> {
    /// Rows of `columns` for the joint states on `topic` of the log `file`.
    pub(crate) fn new(columns: Columns<'a>, file: &'a str, topic: &'a str) -> Self {
        let names = match columns {
            Columns::Model(j) => j.names.clone(),
            Columns::Given(j) => j.to_vec(),
            Columns::First => Vec::new(),
        };
        Self {
            named: !matches!(columns, Columns::First),
            columns,
            names,
            extra_names: Vec::new(),
            idx: Vec::new(),
            fidx: Vec::new(),
            file,
            topic,
        }
    }

    /// Appends message `index`'s positions, velocities (NaN where it has
    /// none) and efforts (NaN unless finite for every column) to `q`, `qd`
    /// and `tau`, or says why it is skipped (arrays that do not match its
    /// names, non-finite positions or velocities, a column's joint missing
    /// from its names). For
    /// [`Columns::Model`], a mimic follower's effort is added to its
    /// leader's, times the multiplier ([`ModelJoints`]).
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
                // Skipped, not fatal: one message with another name set
                // (a corrupted byte, another publisher on the topic) is
                // that message's fault, not the log's; a log whose every
                // message lacks them fails as having no usable joint
                // states, with this reason.
                self.idx.clear();
                return Ok(Kept::Skipped(format!(
                    "{}: topic {}, message {index}: the joint states lack the {whose} {missing:?} (they have {:?})",
                    self.file, self.topic, js.name
                )));
            }
            self.fidx.clear();
            if let Columns::Model(m) = self.columns {
                for (f, col, mult) in &m.followers {
                    if let Some(i) = js.name.iter().position(|n| n == f) {
                        self.fidx.push((i, *col, *mult));
                    }
                }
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
        let effort = js.effort.len() == js.name.len()
            && idx
                .iter()
                .chain(self.fidx.iter().map(|(i, ..)| i))
                .all(|&i| js.effort[i].is_finite());
        let row = tau.len();
        tau.extend(
            idx.iter()
                .map(|&i| if effort { js.effort[i] } else { f64::NAN }),
        );
        if effort {
            for &(i, col, mult) in &self.fidx {
                tau[row + col] += mult * js.effort[i];
            }
        }
        Ok(Kept::Row {
            velocity: !js.velocity.is_empty(),
            effort,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The fixture's fingers: `finger_2 = -2 finger_1 + 0.01`, and
    /// `finger_3 = 3 finger_2`, so `-6 finger_1` (plus an offset).
    fn model() -> Model {
        let urdf = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../../tests/fixtures/mimic_gripper.urdf");
        Model::from_urdf_file(&urdf, &Default::default()).unwrap()
    }

    fn message(model: &Model, extra: &[(&str, f64)]) -> (JointState, Vec<f64>) {
        let mut name: Vec<String> = model.joint_names().to_vec();
        let mut effort: Vec<f64> = (0..name.len()).map(|i| 1.0 + i as f64).collect();
        let base = effort.clone();
        for (n, e) in extra {
            name.push(n.to_string());
            effort.push(*e);
        }
        let n = name.len();
        let js = JointState {
            stamp_ns: 0,
            name,
            names_changed: true,
            position: vec![0.0; n],
            velocity: vec![0.0; n],
            effort,
        };
        (js, base)
    }

    #[test]
    fn a_mimic_followers_effort_is_added_to_its_leaders() {
        let model = model();
        let cols = ModelJoints::of(&model);
        let leader = model
            .joint_names()
            .iter()
            .position(|n| n == "finger_1")
            .unwrap();
        let (js, base) = message(&model, &[("finger_2", 0.5), ("finger_3", 0.25)]);
        let mut rows = JointRows::new(Columns::Model(&cols), "f", "/joint_states");
        let (mut q, mut qd, mut tau) = (Vec::new(), Vec::new(), Vec::new());
        let kept = rows.push(&js, 0, &mut q, &mut qd, &mut tau).unwrap();
        assert!(matches!(kept, Kept::Row { effort: true, .. }));
        let mut want = base;
        // Virtual work: tau_l + m_2 tau_2 + m_3 tau_3, with m_3 = 3 * -2.
        want[leader] += -2.0 * 0.5 + -6.0 * 0.25;
        assert_eq!(tau, want);
        assert_eq!(rows.extra_names, ["finger_2", "finger_3"]);

        // A follower whose effort is not finite makes the row's efforts
        // unknown, not the leader's alone wrong.
        let (js, _) = message(&model, &[("finger_2", f64::NAN)]);
        let mut rows = JointRows::new(Columns::Model(&cols), "f", "/joint_states");
        tau.clear();
        let kept = rows.push(&js, 0, &mut q, &mut qd, &mut tau).unwrap();
        assert!(matches!(kept, Kept::Row { effort: false, .. }));
        assert!(tau.iter().all(|t| t.is_nan()));

        // Asked-for columns are the log's, unchanged.
        let names = model.joint_names().to_vec();
        let (js, base) = message(&model, &[("finger_2", 0.5)]);
        let mut rows = JointRows::new(Columns::Given(&names), "f", "/joint_states");
        tau.clear();
        rows.push(&js, 0, &mut q, &mut qd, &mut tau).unwrap();
        assert_eq!(tau, base);
    }
}
