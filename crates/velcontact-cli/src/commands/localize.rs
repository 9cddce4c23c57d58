//! `velcontact localize`: contacts in MCAP robot logs, from joint states
//! (and, for a floating base, its odometry).
//!
//! Per joint-state step and link: the link's body twist from kinematics
//! (eq. 5), Algorithm 1's candidate set with eq. 9 at first contact, a
//! contact tracker (or the particle filter of Sec. VI-B), then one CSV row
//! and, with `-o`, MCAP messages that Foxglove and ROS tools open.
//!
//! This file holds the flags and the run over files; the pipeline is
//! [`crate::pipeline`] and the outputs [`crate::io`]. The items below keep
//! their earlier paths through re-exports.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use rayon::prelude::*;

use super::UsageError;
use std::io::Write;

pub use crate::io::csv::{CSV_HEADER, write_csv_row};
use crate::io::mcap_estimate::EstimateMcap;
use crate::io::mcap_out::{McapOut, McapSink};
use crate::io::outfile::{Target, check_distinct};
use crate::io::parquet::ParquetOut;
use crate::io::table::Layout;
use crate::pipeline::estimate::{ESTIMATE_CSV_HEADER, write_estimate_step};
use crate::pipeline::file::{Emit, process};
use crate::pipeline::settings::Config;
pub use crate::pipeline::settings::parse_window;
pub use crate::pipeline::{
    Outcome, Prepared, Row, Series, Settings, StepCandidates, decode, decode_path, localize,
    prepare, reasons, unused_joint_notes,
};

/// Arguments of `velcontact localize`. Options left out fall back to the
/// `--config` file, then to the defaults shown.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct Args {
    /// ROS 2 logs: MCAP files, rosbag2 folders (with their
    /// `metadata.yaml`) or rosbag2 `.db3` files; each gets its own outputs,
    /// and several run in parallel.
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    /// The robot's URDF.
    #[arg(long)]
    pub urdf: Option<PathBuf>,
    /// A directory that holds ROS packages, for `package://` mesh paths
    /// (repeatable; searched before `VELCONTACT_PACKAGE_PATH`,
    /// `ROS_PACKAGE_PATH`, `AMENT_PREFIX_PATH`'s `share/` folders and the
    /// package the URDF lies in).
    #[arg(long = "package-dir")]
    pub package_dirs: Vec<PathBuf>,
    /// Link whose contact to localize (repeatable). `auto`: every link
    /// with collision geometry that a joint moves, through the run-time
    /// estimator, which isolates the touched link (the CSV's `link`
    /// column names it).
    #[arg(long = "link")]
    pub links: Vec<String>,
    /// How the run-time estimator detects contact: `auto` [default with
    /// `--link auto`: flags when a contact topic or windows are given, else
    /// effort when the log has efforts, else an error; the summary says
    /// which ran], `flags` (the contact topic or the windows), `effort` (the
    /// momentum observer on the joint states' efforts, calibrated on the
    /// first 0.2 s, which must be free of contact; fixed base) or `always`
    /// (a contact at every step: a probe held against the world).
    #[arg(long, value_parser = ["auto", "flags", "effort", "always"])]
    pub detect: Option<String>,
    /// Output MCAP, per link: the estimate as `geometry_msgs/msg/PointStamped`
    /// (link frame) on `/velcontact/<link>/contact`; the candidate set as
    /// `foxglove.PointCloud` on `/velcontact/<link>/candidates`; the estimate
    /// and the link's collision shapes as `foxglove.SceneUpdate` on
    /// `/velcontact/<link>/scene`; the link frames as
    /// `foxglove.FrameTransform` on `/tf_velcontact`. With `--link auto` or
    /// `--detect` (the run-time estimator): every contact on
    /// `/velcontact/contact` (link frame), its force as
    /// `geometry_msgs/msg/Vector3Stamped` (world, N) on `/velcontact/force`,
    /// and the links' shapes, the contacts and their forces as arrows on
    /// `/velcontact/scene`. With several inputs `{stem}` is replaced by each
    /// input's file stem (else `-<stem>` is appended).
    #[arg(short = 'o', long)]
    pub output: Option<PathBuf>,
    /// Output CSV, one row per joint-state step and link (`{stem}` as for
    /// `-o`). Default: standard output.
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Output Parquet file with the CSV's columns and types (and the stamp
    /// also as int64 ns in `t_ns`), zstd-compressed, written as the rows
    /// come; a number the CSV writes as nan is null (`{stem}` as for
    /// `-o`). With `--parquet` and no `--csv`, no CSV is written.
    #[arg(long)]
    pub parquet: Option<PathBuf>,
    /// Topic of the `sensor_msgs/msg/JointState` messages [default:
    /// /joint_states].
    #[arg(long)]
    pub joint_topic: Option<String>,
    /// The robot has a floating base, whose state comes from
    /// `--base-odom-topic` or `--base-pose-topic` (+ `--base-twist-topic`).
    #[arg(long)]
    pub floating_base: bool,
    /// `nav_msgs/msg/Odometry` of the base (twist in the child frame, as
    /// ROS specifies).
    #[arg(long)]
    pub base_odom_topic: Option<String>,
    /// `geometry_msgs/msg/PoseStamped` of the base.
    #[arg(long)]
    pub base_pose_topic: Option<String>,
    /// `geometry_msgs/msg/TwistStamped` of the base, in the base frame;
    /// without it the twist is differentiated from the poses.
    #[arg(long)]
    pub base_twist_topic: Option<String>,
    /// Topic of `std_msgs/msg/Bool` contact flags.
    #[arg(long)]
    pub contact_topic: Option<String>,
    /// A contact window `START:END` in seconds from the log start
    /// (repeatable). Without windows or a contact topic every step counts as
    /// contact.
    #[arg(long = "window", value_parser = parse_window)]
    pub windows: Vec<(f64, f64)>,
    /// `velocity` (the link twist from joint velocities, eq. 5) or
    /// `position` (the finite motion between consecutive poses, `log(H0^-1
    /// H1) / dt`) [default: velocity].
    #[arg(long, value_parser = ["velocity", "position"])]
    pub method: Option<String>,
    /// `none` (the contact tracker: every zero-set hypothesis scored over
    /// the contact, eq. 9 at impact) or `particle` (the particle filter of
    /// Sec. VI-B) [default: per link, `particle` when its motion is spatial,
    /// `none` when it is planar; the summary says which ran and why].
    #[arg(long, value_parser = ["none", "particle"])]
    pub filter: Option<String>,
    /// Surface sample spacing (m) [default: 0.002].
    #[arg(long)]
    pub spacing: Option<f64>,
    /// Algorithm 1's fixed threshold (m/s); default relative to the motion.
    #[arg(long)]
    pub eps: Option<f64>,
    /// Candidates from the thresholded samples instead of the exact zero
    /// set of the velocity constraint: faster (no zero-set extraction),
    /// accurate to about the sample spacing rather than to the velocity
    /// noise.
    #[arg(long)]
    pub sampled: bool,
    /// A TOML file with any of the options above, and `[[link]]` tables
    /// (`name`, optional `spacing`, `eps`) for several links at once.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// More detail on standard error.
    #[arg(short, long)]
    pub verbose: bool,
}

/// `localize`'s arguments alone, for [`parse_args`].
#[derive(clap::Parser)]
#[command(name = "localize", no_binary_name = true)]
struct ArgsOnly {
    #[command(flatten)]
    args: Args,
}

/// Parses `argv` (without a program name) as `velcontact localize`'s
/// arguments, for callers in process (Python's `localize_log`); the error
/// is clap's message.
pub fn parse_args<I, T>(argv: I) -> std::result::Result<Args, String>
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    use clap::Parser;
    ArgsOnly::try_parse_from(argv)
        .map(|a| a.args)
        .map_err(|e| e.render().to_string())
}

impl Settings {
    /// Resolves `args` against their config file.
    pub fn resolve(args: &Args) -> Result<Self> {
        // Every mistake below is in the arguments or the config: exit 2.
        let usage = |m: String| anyhow::Error::new(UsageError(m));
        let cfg: Config = match &args.config {
            Some(p) => {
                let text = std::fs::read_to_string(p)
                    .with_context(|| format!("--config: reading {}", p.display()))?;
                let mut c: Config =
                    toml::from_str(&text).with_context(|| format!("--config {}", p.display()))?;
                // Paths in the config are relative to it.
                if let Some(dir) = p.parent() {
                    if let Some(u) = &c.urdf
                        && u.is_relative()
                    {
                        c.urdf = Some(dir.join(u));
                    }
                    for d in &mut c.package_dirs {
                        if d.is_relative() {
                            *d = dir.join(&*d);
                        }
                    }
                }
                c
            }
            None => Config::default(),
        };
        let urdf = args
            .urdf
            .clone()
            .or(cfg.urdf)
            .ok_or_else(|| UsageError("--urdf: needed (or `urdf` in the config)".into()))?;
        let spacing = args.spacing.or(cfg.spacing).unwrap_or(0.002);
        let eps = args.eps.or(cfg.eps);
        let auto_links = args.links.iter().any(|l| l == "auto");
        if auto_links && args.links.len() > 1 {
            return Err(usage(
                "--link auto: every link already; give it alone".to_string(),
            ));
        }
        let mut links: Vec<(String, f64, Option<f64>)> = args
            .links
            .iter()
            .filter(|l| *l != "auto")
            .map(|l| (l.clone(), spacing, eps))
            .collect();
        if links.is_empty() {
            links = cfg
                .link
                .iter()
                .map(|l| (l.name.clone(), l.spacing.unwrap_or(spacing), l.eps.or(eps)))
                .collect();
        }
        if links.is_empty() && !auto_links {
            return Err(usage(
                "--link: at least one link, or auto (or `[[link]]` tables in the config)"
                    .to_string(),
            ));
        }
        for (i, (name, ..)) in links.iter().enumerate() {
            if links[..i].iter().any(|l| &l.0 == name) {
                return Err(usage(format!(
                    "--link {name}: given twice; each link is localized once"
                )));
            }
        }
        for (name, s, e) in &links {
            if !(*s > 0.0 && s.is_finite()) {
                return Err(usage(format!(
                    "spacing of link '{name}': expected a positive length in m, got {s}"
                )));
            }
            if let Some(e) = e
                && !(*e > 0.0 && e.is_finite())
            {
                return Err(usage(format!(
                    "eps of link '{name}': expected a positive speed in m/s, got {e}"
                )));
            }
        }
        let mut windows = args.windows.clone();
        if windows.is_empty() {
            for w in &cfg.window {
                windows.push(parse_window(w).map_err(|e| anyhow::anyhow!("config window: {e}"))?);
            }
        }
        let method = args
            .method
            .clone()
            .or(cfg.method)
            .unwrap_or("velocity".into());
        let filter_given = args.filter.clone().or(cfg.filter);
        let filter_auto = filter_given.is_none();
        let filter = filter_given.unwrap_or("none".into());
        if !["velocity", "position"].contains(&method.as_str()) {
            return Err(usage(format!(
                "method: expected velocity or position, got '{method}'"
            )));
        }
        if !["none", "particle"].contains(&filter.as_str()) {
            return Err(usage(format!(
                "filter: expected none or particle, got '{filter}'"
            )));
        }
        let mut package_dirs = args.package_dirs.clone();
        package_dirs.extend(cfg.package_dirs.iter().cloned());
        let s = Self {
            urdf,
            package_dirs,
            links,
            joint_topic: args
                .joint_topic
                .clone()
                .or(cfg.joint_topic)
                .unwrap_or("/joint_states".into()),
            floating_base: args.floating_base || cfg.floating_base.unwrap_or(false),
            base_odom_topic: args.base_odom_topic.clone().or(cfg.base_odom_topic),
            base_pose_topic: args.base_pose_topic.clone().or(cfg.base_pose_topic),
            base_twist_topic: args.base_twist_topic.clone().or(cfg.base_twist_topic),
            contact_topic: args.contact_topic.clone().or(cfg.contact_topic),
            windows,
            position: method == "position",
            particle: filter == "particle",
            filter_auto,
            sampled: args.sampled || cfg.sampled.unwrap_or(false),
            auto_links,
            detect: args.detect.clone().or(cfg.detect),
            estimator_spacing: args.spacing.or(cfg.spacing),
        };
        if let Some(d) = &s.detect
            && !["auto", "flags", "effort", "always"].contains(&d.as_str())
        {
            return Err(usage(format!(
                "detect: expected auto, flags, effort or always, got '{d}'"
            )));
        }
        if s.estimator() && (args.filter.is_some() || args.method.is_some() || s.sampled) {
            return Err(usage(
                "--filter, --method and --sampled choose the per-link localizers; the run-time \
                 estimator (--link auto, --detect) has its own"
                    .to_string(),
            ));
        }
        if s.floating_base && s.base_odom_topic.is_none() && s.base_pose_topic.is_none() {
            return Err(usage(
                "--floating-base: needs --base-odom-topic or --base-pose-topic".to_string(),
            ));
        }
        if !s.floating_base
            && (s.base_odom_topic.is_some()
                || s.base_pose_topic.is_some()
                || s.base_twist_topic.is_some())
        {
            return Err(usage(
                "--base-odom-topic, --base-pose-topic and --base-twist-topic need --floating-base"
                    .to_string(),
            ));
        }
        Ok(s)
    }
}

/// The outputs of one input, resolved before anything is written.
#[derive(Clone, Debug, Default)]
pub struct Outputs {
    /// The CSV (standard output without `--csv`, unless `--parquet` is
    /// given).
    pub csv: Option<Target>,
    /// The MCAP (`-o`).
    pub mcap: Option<Target>,
    /// The Parquet file (`--parquet`).
    pub parquet: Option<Target>,
}

/// One input with its outputs and progress bar.
type Job = (PathBuf, Outputs, Option<indicatif::ProgressBar>);

fn name_for(template: &Path, input: &Path, many: bool) -> PathBuf {
    let stem = input
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let s = template.to_string_lossy();
    if s.contains("{stem}") {
        PathBuf::from(s.replace("{stem}", &stem))
    } else if many {
        let ext = template
            .extension()
            .map(|e| format!(".{}", e.to_string_lossy()))
            .unwrap_or_default();
        let base = template
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        template.with_file_name(format!("{base}-{stem}{ext}"))
    } else {
        template.to_path_buf()
    }
}

/// Processes the log at `path` to its outputs (regular files through
/// temporary files renamed at the end, see [`crate::io::outfile`], so a
/// failed run leaves none half-written). Returns the outcome.
pub fn localize_file(
    s: &Settings,
    p: &Prepared,
    path: &Path,
    outputs: &Outputs,
    progress: Option<&indicatif::ProgressBar>,
) -> Result<Outcome> {
    let (layout, names) = crate::pipeline::file::layout(s, p);
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    // The pending temporary files are removed if anything below fails
    // (dropped uncommitted), and renamed only when all went well.
    let mut pending = Vec::new();
    let mut csv = match &outputs.csv {
        Some(t) => {
            let (mut w, done) = t.open()?;
            pending.push(done);
            let header = match layout {
                Layout::Tracker => CSV_HEADER,
                Layout::Estimate => ESTIMATE_CSV_HEADER,
            };
            writeln!(w, "{header}").with_context(|| format!("writing {}", t.shown()))?;
            Some((w, t.shown()))
        }
        None => None,
    };
    let (mut mcap, mut estimate_mcap) = (None, None);
    if let Some(t) = &outputs.mcap {
        let (w, done) = t.open()?;
        pending.push(done);
        let sink = McapSink::new(w, matches!(t, Target::Replace(_)));
        match (layout, &p.estimator) {
            (Layout::Estimate, Some(est)) => {
                estimate_mcap = Some((EstimateMcap::create(sink, &p.model, est)?, t.shown()));
            }
            _ => mcap = Some((McapOut::create(sink, p, &names)?, t.shown())),
        }
    }
    let mut parquet = match &outputs.parquet {
        Some(t) => {
            let (w, done) = t.open()?;
            pending.push(done);
            Some(ParquetOut::create(w, layout, &names, t.shown())?)
        }
        None => None,
    };
    let out = process(s, p, path, progress, |e| {
        match e {
            Emit::Track(row, pose, cands) => {
                if let Some((w, shown)) = &mut csv {
                    write_csv_row(w, names[row.link], row)
                        .with_context(|| format!("writing {shown}"))?;
                }
                if let Some((m, shown)) = &mut mcap {
                    m.step(row, pose, cands)
                        .with_context(|| format!("writing {shown}"))?;
                }
                if let Some(pq) = &mut parquet {
                    pq.table().push_row(row);
                }
            }
            Emit::Estimate(t_ns, input, contacts) => {
                if let Some((w, shown)) = &mut csv {
                    write_estimate_step(w, t_ns, contacts, &names)
                        .with_context(|| format!("writing {shown}"))?;
                }
                if let Some((m, shown)) = &mut estimate_mcap {
                    m.step(t_ns, input, contacts)
                        .with_context(|| format!("writing {shown}"))?;
                }
                if let Some(pq) = &mut parquet {
                    pq.table().push_step(t_ns, contacts);
                }
            }
        }
        match &mut parquet {
            Some(pq) => pq.flush_full(),
            None => Ok(()),
        }
    })?;
    if let Some((w, _)) = csv {
        w.finish()?;
    }
    if let Some((m, shown)) = mcap {
        m.finish().with_context(|| format!("writing {shown}"))?;
    }
    if let Some((m, shown)) = estimate_mcap {
        m.finish().with_context(|| format!("writing {shown}"))?;
    }
    if let Some(pq) = parquet {
        pq.finish()?.finish()?;
    }
    for done in pending {
        done.commit()?;
    }
    Ok(out)
}

/// The process's peak resident memory (MB), where the system says it
/// (Linux: `VmHWM` of `/proc/self/status`): what a fleet's machine must
/// hold per run, shown with `-v`.
fn peak_memory_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

/// Runs the command; returns whether input was skipped (exit code 3).
pub fn run(args: &Args) -> Result<bool> {
    let s = Settings::resolve(args)?;
    let many = args.inputs.len() > 1;
    let stdout_csv = args
        .csv
        .as_deref()
        .map_or(args.parquet.is_none(), |c| c.as_os_str() == "-");
    if many
        && (stdout_csv
            || args
                .parquet
                .as_deref()
                .is_some_and(|q| q.as_os_str() == "-"))
    {
        return Err(UsageError(
            "--csv, --parquet: a file is needed with several inputs (standard output holds one \
             table)"
                .into(),
        )
        .into());
    }
    let terminal = std::io::stderr().is_terminal();
    let bars = indicatif::MultiProgress::new();
    // Until the log is decoded its step count is unknown: a spinner, then
    // the bar sized from the decoded steps (see `run_file`).
    let style = indicatif::ProgressStyle::with_template("{prefix:>20} {spinner} reading the log")
        .expect("template");
    let jobs: Vec<Job> = args
        .inputs
        .iter()
        .map(|path| {
            let pb = terminal.then(|| {
                let pb = bars.add(indicatif::ProgressBar::new(0));
                pb.enable_steady_tick(std::time::Duration::from_millis(120));
                pb.set_style(style.clone());
                pb.set_prefix(
                    path.file_name()
                        .map(|n| n.to_string_lossy().into_owned())
                        .unwrap_or_default(),
                );
                pb
            });
            let csv = match args.csv.as_deref() {
                Some(c) => Some(Target::resolve(&name_for(c, path, many), "--csv")?),
                None if args.parquet.is_some() => None,
                None => Some(Target::Stdout),
            };
            let resolve = |o: Option<&Path>, flag: &str| {
                o.map(|o| Target::resolve(&name_for(o, path, many), flag))
                    .transpose()
            };
            let outputs = Outputs {
                csv,
                mcap: resolve(args.output.as_deref(), "-o")?,
                parquet: resolve(args.parquet.as_deref(), "--parquet")?,
            };
            Ok((path.clone(), outputs, pb))
        })
        .collect::<Result<_>>()?;
    // No output may be an input (a log, the URDF, the config) or another
    // output: checked before anything is written.
    let mut inputs: Vec<&Path> = args.inputs.iter().map(PathBuf::as_path).collect();
    inputs.push(&s.urdf);
    if let Some(c) = &args.config {
        inputs.push(c);
    }
    let outputs: Vec<(&str, &Target)> = jobs
        .iter()
        .flat_map(|(_, o, _)| {
            let csv_flag = if args.csv.is_some() {
                "--csv"
            } else {
                "the CSV (standard output without --csv)"
            };
            let csv = o.csv.iter().map(move |c| (csv_flag, c));
            let mcap = o.mcap.iter().map(|m| ("-o", m));
            csv.chain(mcap)
                .chain(o.parquet.iter().map(|q| ("--parquet", q)))
        })
        .collect();
    check_distinct(&inputs, &outputs)?;
    let prepared = prepare(&s)?;
    // Files in parallel on the pool, each to its own outputs (each file's
    // batches run on the same pool).
    let results: Vec<Result<Outcome>> = jobs
        .par_iter()
        .map(|(path, outputs, pb)| {
            let r = localize_file(&s, &prepared, path, outputs, pb.as_ref());
            if let Some(pb) = pb {
                pb.finish_and_clear();
            }
            r
        })
        .collect();
    let mut any_skipped = false;
    let mut first_error = None;
    let mut failed = 0;
    for ((path, ..), r) in jobs.iter().zip(results) {
        match r {
            Ok(out) => {
                eprintln!(
                    "velcontact: {}: {} steps, {} in contact, {} estimates over {} link(s); {} skipped",
                    path.display(),
                    out.steps,
                    out.in_contact,
                    out.estimates,
                    prepared
                        .estimator
                        .as_ref()
                        .map_or(s.links.len(), |e| e.links().len()),
                    out.skipped.len()
                );
                if !out.extra_names.is_empty() {
                    eprintln!(
                        "velcontact: {}: {} logged joint(s) not read: {}",
                        path.display(),
                        out.extra_names.len(),
                        unused_joint_notes(&prepared.model, &out.extra_names).join(", ")
                    );
                }
                for (i, sk) in out.skipped.iter().enumerate() {
                    if i >= 5 && !args.verbose {
                        eprintln!(
                            "velcontact: ... {} more (-v lists them)",
                            out.skipped.len() - 5
                        );
                        break;
                    }
                    eprintln!("velcontact: skipped: {sk}");
                }
                for n in &out.notes {
                    eprintln!("velcontact: {}: {n}", path.display());
                }
                any_skipped |= !out.skipped.is_empty();
            }
            Err(e) => {
                if many {
                    eprintln!("velcontact: error: {}", super::report(&e));
                }
                failed += 1;
                first_error.get_or_insert(e);
            }
        }
    }
    if first_error.is_none() || many {
        for c in &prepared.choice {
            eprintln!("velcontact: {c}");
        }
    }
    if args.verbose
        && let Some(mb) = peak_memory_mb()
    {
        eprintln!("velcontact: peak memory {mb:.0} MB");
    }
    match first_error {
        Some(e) if !many => Err(e),
        Some(_) => bail!("{failed} of {} inputs failed (see above)", jobs.len()),
        None => Ok(any_skipped),
    }
}
