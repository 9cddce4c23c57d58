//! The localization pipeline of `velcontact localize`, between its flags
//! and its files: [`settings`] (the flags and the TOML config resolved
//! once), [`series`] (a log decoded into joint-state steps, with the base
//! interpolated onto them) and [`run`] (the model and surfaces prepared once,
//! then per step kinematics, candidates, the tracker or the particle filter,
//! and a [`Sink`] that takes every row), and [`estimate`] (`--link auto`
//! and `--detect`: the run-time contact estimator, which names the link),
//! and [`mod@file`] (one log from its file to its rows, for every output).

pub mod estimate;
pub mod file;
pub(crate) mod joints;
pub mod run;
pub mod series;
pub mod settings;
pub mod steps;
pub mod stream;

pub use joints::ModelJoints;
pub use run::{Outcome, Prepared, Row, Sink, StepCandidates, localize, prepare, prepare_model};
pub use series::{
    Series, decode, decode_path, read_joint_states, read_model_joint_states, reasons,
    unused_joint_notes,
};
pub use settings::Settings;
