//! `velcontact localize`: contacts in MCAP robot logs, from joint states.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use nalgebra::{Point3, Vector3};
use velcontact_core::geometry::{SamplingOptions, Surface};
use velcontact_core::kinematics::{Data, link_twist};
use velcontact_core::localize::{
    ContactTracker, LocalizerOptions, TrackFlag, TrackerOptions, VelocityLocalizer,
};
use velcontact_core::model::{LinkId, LoadOptions, Model};
use velcontact_core::signal::finite_difference;

use super::log::{self, JointState};

/// Arguments of `velcontact localize`.
#[derive(clap::Args, Clone)]
pub struct Args {
    /// MCAP files recorded by ROS 2; each gets its own outputs.
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    /// The robot's URDF.
    #[arg(long)]
    pub urdf: PathBuf,
    /// Link whose contact to localize (repeatable).
    #[arg(long = "link", required = true)]
    pub links: Vec<String>,
    /// Output MCAP: the estimate per link as `geometry_msgs/msg/PointStamped`
    /// in the link frame on `/velcontact/<link>/contact`. With several
    /// inputs, `{stem}` in the name is replaced by each input's file stem.
    #[arg(short = 'o', long)]
    pub output: Option<PathBuf>,
    /// Output CSV, one row per joint-state step and link (`{stem}` as for
    /// `-o`). Default: standard output.
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Topic of the `sensor_msgs/msg/JointState` messages.
    #[arg(long, default_value = "/joint_states")]
    pub joint_topic: String,
    /// Topic of `std_msgs/msg/Bool` contact flags.
    #[arg(long)]
    pub contact_topic: Option<String>,
    /// A contact window `START:END` in seconds from the log start
    /// (repeatable). Without windows or a contact topic every step counts as
    /// contact.
    #[arg(long = "window", value_parser = parse_window)]
    pub windows: Vec<(f64, f64)>,
    /// Localization method (only `velocity` is built so far).
    #[arg(long, default_value = "velocity", value_parser = ["velocity"])]
    pub method: String,
    /// Surface sample spacing (m).
    #[arg(long, default_value_t = 0.002)]
    pub spacing: f64,
    /// Algorithm 1's fixed threshold (m/s); default relative to the motion.
    #[arg(long)]
    pub eps: Option<f64>,
    /// More detail on standard error.
    #[arg(short, long)]
    pub verbose: bool,
}

fn parse_window(s: &str) -> std::result::Result<(f64, f64), String> {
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

/// One row of results.
#[derive(Clone, Debug)]
pub struct Row {
    /// Header stamp (ns).
    pub t_ns: i64,
    /// Link index into the arguments' links.
    pub link: usize,
    /// Whether the step is in a contact window.
    pub in_contact: bool,
    /// Estimate in the link frame.
    pub local: Option<Vector3<f64>>,
    /// Estimate in the world.
    pub world: Option<Vector3<f64>>,
    /// Candidate samples.
    pub n_candidates: usize,
    /// Tracker flag.
    pub flag: TrackFlag,
}

/// A file's results and what was skipped.
pub struct Outcome {
    /// Rows, step-major.
    pub rows: Vec<Row>,
    /// Joint-state steps.
    pub steps: usize,
    /// Skipped messages and why.
    pub skipped: Vec<String>,
    /// Names in the messages that the model does not have.
    pub extra_names: Vec<String>,
}

/// The model and the links' localizers.
pub struct Prepared {
    model: Model,
    links: Vec<(LinkId, VelocityLocalizer)>,
}

/// Loads the URDF and builds each link's surface.
pub fn prepare(args: &Args) -> Result<Prepared> {
    let model = Model::from_urdf_file(&args.urdf, &LoadOptions::default())
        .with_context(|| format!("loading {}", args.urdf.display()))?;
    if model.is_floating_base() {
        bail!(
            "{}: floating-base robots are not supported by `localize` yet",
            args.urdf.display()
        );
    }
    if !(args.spacing > 0.0 && args.spacing.is_finite()) {
        bail!(
            "--spacing: expected a positive length in m, got {}",
            args.spacing
        );
    }
    let mut links = Vec::new();
    for name in &args.links {
        let id = model
            .link_id(name)
            .with_context(|| format!("--link {name}"))?;
        let surface = Surface::from_link(
            &model,
            id,
            &SamplingOptions {
                spacing: Some(args.spacing),
                ..Default::default()
            },
        )
        .with_context(|| format!("surface of link '{name}'"))?;
        let opts = LocalizerOptions {
            eps: args.eps,
            ..Default::default()
        };
        links.push((
            id,
            VelocityLocalizer::new(surface, opts).with_context(|| "--eps")?,
        ));
    }
    Ok(Prepared { model, links })
}

/// Maps each message's names to model coordinates.
fn map_names(model: &Model, js: &JointState, path: &Path) -> Result<(Vec<usize>, Vec<String>)> {
    let mut idx = Vec::with_capacity(model.nq());
    let mut missing = Vec::new();
    for n in model.joint_names() {
        match js.name.iter().position(|m| m == n) {
            Some(i) => idx.push(i),
            None => missing.push(n.clone()),
        }
    }
    if !missing.is_empty() {
        bail!(
            "{}: the joint states lack the model's movable joints {missing:?} (they have {:?})",
            path.display(),
            js.name
        );
    }
    let extra = js
        .name
        .iter()
        .filter(|n| !model.joint_names().contains(n))
        .cloned()
        .collect();
    Ok((idx, extra))
}

/// Runs one file.
pub fn run_file(args: &Args, p: &Prepared, path: &Path) -> Result<Outcome> {
    let log = log::read(path, &args.joint_topic, args.contact_topic.as_deref())?;
    let mut skipped = log.skipped.clone();
    if log.joint_states.is_empty() {
        let topics: Vec<String> = log
            .topics
            .iter()
            .map(|(t, s)| format!("{t} ({})", s.schema))
            .collect();
        bail!(
            "{}: no decodable messages on the joint topic '{}'; the log has {topics:?}",
            path.display(),
            args.joint_topic
        );
    }
    if let Some(ct) = &args.contact_topic {
        if !log.topics.contains_key(ct) {
            bail!("{}: no contact topic '{ct}' in the log", path.display());
        }
    }
    let m = &p.model;
    let nq = m.nq();
    // Joint order per message (recomputed when the names change).
    let mut q = Vec::with_capacity(log.joint_states.len() * nq);
    let mut qd = Vec::with_capacity(log.joint_states.len() * nq);
    let mut stamps: Vec<i64> = Vec::with_capacity(log.joint_states.len());
    let mut have_vel = true;
    let mut names: Vec<String> = Vec::new();
    let mut idx = Vec::new();
    let mut extra_names = Vec::new();
    for (k, js) in log.joint_states.iter().enumerate() {
        if js.name != names {
            let (i, extra) = map_names(m, js, path)?;
            idx = i;
            for e in extra {
                if !extra_names.contains(&e) {
                    extra_names.push(e);
                }
            }
            names = js.name.clone();
        }
        let ok = js.position.len() == js.name.len()
            && (js.velocity.is_empty() || js.velocity.len() == js.name.len());
        let finite = js
            .position
            .iter()
            .chain(&js.velocity)
            .all(|v| v.is_finite());
        if !ok || !finite || stamps.last().is_some_and(|&l| js.stamp_ns <= l) {
            skipped.push(format!(
                "{}: topic {}, joint state {k}: {}",
                path.display(),
                args.joint_topic,
                if !ok {
                    "array lengths differ from the names"
                } else if !finite {
                    "non-finite values"
                } else {
                    "stamp not after the previous one"
                }
            ));
            continue;
        }
        have_vel &= !js.velocity.is_empty();
        stamps.push(js.stamp_ns);
        q.extend(idx.iter().map(|&i| js.position[i]));
        qd.extend(
            idx.iter()
                .map(|&i| js.velocity.get(i).copied().unwrap_or(f64::NAN)),
        );
    }
    let steps = stamps.len();
    // Seconds from the log start, for differences and windows.
    let origin = log.start_ns.unwrap_or(0) as i64;
    let t: Vec<f64> = stamps.iter().map(|&s| (s - origin) as f64 * 1e-9).collect();
    if !have_vel && steps >= 2 {
        qd = finite_difference(&q, &t, nq, 1)?;
    } else if !have_vel {
        bail!(
            "{}: one usable joint state and no velocities",
            path.display()
        );
    }
    let in_contact: Vec<bool> = (0..steps)
        .map(|k| {
            if !args.windows.is_empty() {
                args.windows.iter().any(|&(a, b)| t[k] >= a && t[k] <= b)
            } else if args.contact_topic.is_some() {
                // The last flag at or before the step.
                let i = log.contact.partition_point(|c| c.0 <= stamps[k]);
                i > 0 && log.contact[i - 1].1
            } else {
                true
            }
        })
        .collect();
    let mut data = Data::new(m);
    let mut rows = Vec::with_capacity(steps * p.links.len());
    let mut trackers: Vec<ContactTracker> = p
        .links
        .iter()
        .map(|(_, l)| ContactTracker::new(l.clone(), TrackerOptions::default()))
        .collect();
    for k in 0..steps {
        let (qk, qdk) = (&q[k * nq..(k + 1) * nq], &qd[k * nq..(k + 1) * nq]);
        for (li, ((id, _), tr)) in p.links.iter().zip(trackers.iter_mut()).enumerate() {
            let tw = link_twist(m, &mut data, *id, qk, qdk, None, None)
                .with_context(|| format!("{}: joint state {k}", path.display()))?;
            let pose = data.link_pose(m, *id);
            let s = tr.step(&tw, in_contact[k])?;
            rows.push(Row {
                t_ns: stamps[k],
                link: li,
                in_contact: in_contact[k],
                local: s.estimate,
                world: s.estimate.map(|e| (pose * Point3::from(e)).coords),
                n_candidates: s.num_candidates,
                flag: s.flag,
            });
        }
    }
    Ok(Outcome {
        rows,
        steps,
        skipped,
        extra_names,
    })
}

fn flag_name(f: TrackFlag) -> &'static str {
    match f {
        TrackFlag::NoContact => "no_contact",
        TrackFlag::Acquired => "acquired",
        TrackFlag::Tracked => "tracked",
        TrackFlag::Paused => "paused",
        TrackFlag::Held => "held",
        TrackFlag::Ambiguous => "ambiguous",
    }
}

/// Writes the CSV of `rows` to `w`.
pub fn write_csv(w: &mut impl Write, links: &[String], rows: &[Row]) -> Result<()> {
    writeln!(w, "t,link,in_contact,x,y,z,wx,wy,wz,n_candidates,flag")?;
    let f = |v: Option<f64>| v.map_or("nan".to_string(), |x| format!("{x:.9}"));
    for r in rows {
        let (l, g) = (r.local, r.world);
        writeln!(
            w,
            "{}.{:09},{},{},{},{},{},{},{},{},{},{}",
            r.t_ns.div_euclid(1_000_000_000),
            r.t_ns.rem_euclid(1_000_000_000),
            links[r.link],
            r.in_contact as u8,
            f(l.map(|v| v.x)),
            f(l.map(|v| v.y)),
            f(l.map(|v| v.z)),
            f(g.map(|v| v.x)),
            f(g.map(|v| v.y)),
            f(g.map(|v| v.z)),
            r.n_candidates,
            flag_name(r.flag)
        )?;
    }
    Ok(())
}

const POINT_STAMPED: &str = "std_msgs/Header header
geometry_msgs/Point point
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
================================================================================
MSG: geometry_msgs/Point
float64 x
float64 y
float64 z
";

/// CDR of a `geometry_msgs/msg/PointStamped`.
fn point_stamped(t_ns: i64, frame: &str, p: &Vector3<f64>) -> Vec<u8> {
    let mut b = vec![0u8, 1, 0, 0];
    b.extend_from_slice(&(t_ns.div_euclid(1_000_000_000) as i32).to_le_bytes());
    b.extend_from_slice(&(t_ns.rem_euclid(1_000_000_000) as u32).to_le_bytes());
    b.extend_from_slice(&(frame.len() as u32 + 1).to_le_bytes());
    b.extend_from_slice(frame.as_bytes());
    b.push(0);
    while (b.len() - 4) % 8 != 0 {
        b.push(0);
    }
    for v in p.iter() {
        b.extend_from_slice(&v.to_le_bytes());
    }
    b
}

/// Writes the MCAP of `rows` to `path` (through a temporary file).
pub fn write_mcap(path: &Path, links: &[String], rows: &[Row]) -> Result<()> {
    atomic_write(path, |file| {
        let mut w = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .profile("ros2")
            .create(std::io::BufWriter::new(file))?;
        let schema = w.add_schema(
            "geometry_msgs/msg/PointStamped",
            "ros2msg",
            POINT_STAMPED.as_bytes(),
        )?;
        let channels = links
            .iter()
            .map(|l| {
                w.add_channel(
                    schema,
                    &format!("/velcontact/{l}/contact"),
                    "cdr",
                    &BTreeMap::new(),
                )
            })
            .collect::<mcap::McapResult<Vec<u16>>>()?;
        let mut seq = 0u32;
        for r in rows {
            if let Some(e) = r.local {
                let ns = r.t_ns.max(0) as u64;
                w.write_to_known_channel(
                    &mcap::records::MessageHeader {
                        channel_id: channels[r.link],
                        sequence: seq,
                        log_time: ns,
                        publish_time: ns,
                    },
                    &point_stamped(r.t_ns, &links[r.link], &e),
                )?;
                seq += 1;
            }
        }
        w.finish()?;
        Ok(())
    })
}

/// Writes through `<path>.tmp` and renames, so a failure leaves no half file.
pub fn atomic_write(path: &Path, f: impl FnOnce(std::fs::File) -> Result<()>) -> Result<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    let file =
        std::fs::File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
    match f(file) {
        Ok(()) => {
            std::fs::rename(&tmp, path).with_context(|| format!("writing {}", path.display()))
        }
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            Err(e.context(format!("writing {}", path.display())))
        }
    }
}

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
            .map(|e| e.to_string_lossy().into_owned())
            .unwrap_or_default();
        template.with_file_name(format!(
            "{}-{stem}.{ext}",
            template
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default()
        ))
    } else {
        template.to_path_buf()
    }
}

/// Runs the command; returns whether input was skipped (exit code 3).
pub fn run(args: &Args) -> Result<bool> {
    let prepared = prepare(args)?;
    let many = args.inputs.len() > 1;
    if many && args.csv.is_none() {
        bail!("--csv: needed with several inputs (standard output holds one table)");
    }
    // Files in parallel, each to its own outputs.
    let results: Vec<Result<Outcome>> = std::thread::scope(|s| {
        let handles: Vec<_> = args
            .inputs
            .iter()
            .map(|path| s.spawn(|| run_file(args, &prepared, path)))
            .collect();
        handles
            .into_iter()
            .map(|h| {
                h.join()
                    .unwrap_or_else(|_| Err(anyhow::anyhow!("a worker panicked")))
            })
            .collect()
    });
    let mut any_skipped = false;
    for (path, res) in args.inputs.iter().zip(results) {
        let out = res?;
        match &args.csv {
            Some(c) => {
                let c = name_for(c, path, many);
                atomic_write(&c, |f| {
                    let mut w = std::io::BufWriter::new(f);
                    write_csv(&mut w, &args.links, &out.rows)?;
                    w.flush()?;
                    Ok(())
                })?;
            }
            None => {
                let stdout = std::io::stdout();
                let mut w = std::io::BufWriter::new(stdout.lock());
                write_csv(&mut w, &args.links, &out.rows)?;
                w.flush()?;
            }
        }
        if let Some(o) = &args.output {
            write_mcap(&name_for(o, path, many), &args.links, &out.rows)?;
        }
        let contacts = out.rows.iter().filter(|r| r.local.is_some()).count();
        eprintln!(
            "velcontact: {}: {} steps, {} estimates over {} link(s), {} skipped",
            path.display(),
            out.steps,
            contacts,
            args.links.len(),
            out.skipped.len()
        );
        if !out.extra_names.is_empty() && args.verbose {
            eprintln!(
                "velcontact: ignored joints not in the model: {:?}",
                out.extra_names
            );
        }
        for s in out
            .skipped
            .iter()
            .take(if args.verbose { usize::MAX } else { 5 })
        {
            eprintln!("velcontact: skipped: {s}");
        }
        any_skipped |= !out.skipped.is_empty();
    }
    Ok(any_skipped)
}
