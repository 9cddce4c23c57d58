//! Options resolved once from the flags, the `--config` TOML file and the
//! defaults ([`Settings`]); the flags' side is `commands::localize::Args`,
//! whose `Settings::resolve` reads this module's config types.

use std::path::PathBuf;

use serde::Deserialize;

/// A `--window START:END` (s) or a config `window` entry.
pub fn parse_window(s: &str) -> std::result::Result<(f64, f64), String> {
    let (a, b) = s
        .split_once(':')
        .ok_or_else(|| format!("'{s}': expected START:END in seconds"))?;
    let p = |x: &str| {
        x.trim()
            .parse::<f64>()
            .map_err(|_| format!("'{x}' in '{s}' is not a number of seconds"))
    };
    let (a, b) = (p(a)?, p(b)?);
    if !(a.is_finite() && b.is_finite() && b > a) {
        return Err(format!("'{s}': expected START < END"));
    }
    Ok((a, b))
}

/// A `[[link]]` table of the config file.
#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub(crate) struct LinkConfig {
    pub(crate) name: String,
    pub(crate) spacing: Option<f64>,
    pub(crate) eps: Option<f64>,
}

/// The config file.
#[derive(Deserialize, Debug, Default)]
#[serde(deny_unknown_fields)]
pub(crate) struct Config {
    pub(crate) urdf: Option<PathBuf>,
    #[serde(default)]
    pub(crate) package_dirs: Vec<PathBuf>,
    #[serde(default)]
    pub(crate) link: Vec<LinkConfig>,
    pub(crate) joint_topic: Option<String>,
    pub(crate) floating_base: Option<bool>,
    pub(crate) base_odom_topic: Option<String>,
    pub(crate) base_pose_topic: Option<String>,
    pub(crate) base_twist_topic: Option<String>,
    pub(crate) contact_topic: Option<String>,
    #[serde(default)]
    pub(crate) window: Vec<String>,
    pub(crate) method: Option<String>,
    pub(crate) filter: Option<String>,
    pub(crate) spacing: Option<f64>,
    pub(crate) eps: Option<f64>,
    pub(crate) sampled: Option<bool>,
    pub(crate) detect: Option<String>,
}

/// Options resolved from the arguments, the config file and the defaults.
#[derive(Clone, Debug, Default)]
pub struct Settings {
    /// The URDF.
    pub urdf: PathBuf,
    /// Directories searched for `package://` paths.
    pub package_dirs: Vec<PathBuf>,
    /// Links with their spacing and threshold.
    pub links: Vec<(String, f64, Option<f64>)>,
    /// Joint-state topic.
    pub joint_topic: String,
    /// Floating base.
    pub floating_base: bool,
    /// Base odometry topic.
    pub base_odom_topic: Option<String>,
    /// Base pose topic.
    pub base_pose_topic: Option<String>,
    /// Base twist topic.
    pub base_twist_topic: Option<String>,
    /// Contact flag topic.
    pub contact_topic: Option<String>,
    /// Contact windows (s from the log start).
    pub windows: Vec<(f64, f64)>,
    /// Position-based rather than velocity-based twists.
    pub position: bool,
    /// The particle filter rather than the tracker, for every link.
    pub particle: bool,
    /// No `--filter` given: each link gets the method its motion calls for
    /// (see [`crate::pipeline::Prepared::particle`]).
    pub filter_auto: bool,
    /// Thresholded samples rather than the exact zero set.
    pub sampled: bool,
    /// `--link auto`: every link with collision geometry, through the
    /// run-time estimator.
    pub auto_links: bool,
    /// `--detect`: the estimator's detection (`flags`, `effort`,
    /// `always`); with `--link auto` and no `--detect`, chosen per log.
    pub detect: Option<String>,
    /// The estimator's surface spacing (m): `--spacing` when given, else
    /// the surfaces' default.
    pub estimator_spacing: Option<f64>,
}

impl Settings {
    /// Whether the run-time estimator runs (`--link auto` or `--detect`).
    pub fn estimator(&self) -> bool {
        self.auto_links || self.detect.is_some()
    }
}
