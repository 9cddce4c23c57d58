//! `--link auto` and `--detect`: the run-time contact estimator over a
//! decoded series, one step at a time, as a robot would run it. Which link
//! is touched is the estimator's answer, so each row names it; a step with
//! no contact gets one row with an empty link.

use std::io::Write;

use anyhow::{Context, Result, bail};
use velcontact_core::estimator::{
    ContactEstimate, ContactEstimator, Detection, EstimatorOptions, StepInput,
};
use velcontact_core::geometry::{SamplingOptions, Surface};
use velcontact_core::model::Model;

use super::Outcome;
use super::steps::{LogInfo, Step, StepSource};

use super::settings::Settings;
use crate::io::fixed::Line;

/// The estimator mode's CSV header: the tracker's columns (the alternative
/// in its own link's frame), then the force (world, N), the point's
/// standard deviation (m) and the alternative's link.
pub const ESTIMATE_CSV_HEADER: &str = "t,link,in_contact,x,y,z,wx,wy,wz,n_candidates,flag,p,\
    alt_x,alt_y,alt_z,alt_p,fx,fy,fz,std,alt_link";

/// The estimator built once for the settings' links (every link with
/// collision geometry for `--link auto`), cloned for each file.
pub fn prepare_estimator(s: &Settings, model: &Model) -> Result<ContactEstimator> {
    let ids = if s.auto_links {
        ContactEstimator::default_links(model)
    } else {
        s.links
            .iter()
            .map(|(n, ..)| model.link_id(n).with_context(|| format!("--link {n}")))
            .collect::<Result<_>>()?
    };
    if ids.is_empty() {
        bail!(
            "--link auto: {} has no link with collision geometry that a joint moves",
            s.urdf.display()
        );
    }
    let mut pairs = Vec::with_capacity(ids.len());
    for id in ids {
        let name = &model.link(id).name;
        let surface = Surface::from_link(
            model,
            id,
            &SamplingOptions {
                spacing: s.estimator_spacing,
                ..Default::default()
            },
        )
        .with_context(|| format!("surface of link '{name}' ({})", s.urdf.display()))?;
        pairs.push((id, surface));
    }
    // The detection is chosen per file (it depends on what the log holds);
    // `Always` here only builds the estimator.
    let opts = EstimatorOptions {
        detect: Detection::Always,
        ..Default::default()
    };
    Ok(ContactEstimator::with_surfaces(model, pairs, opts)?)
}

/// Why `auto` chose the efforts: no contact topic was given; the log's
/// Bool topics, if any, are named so a user whose log has its flags sees
/// how to use them.
fn auto_effort_why(flag_topics: &[String]) -> String {
    match flag_topics {
        [] => {
            " (no --contact-topic given; the log has efforts and no std_msgs/msg/Bool topic)".into()
        }
        [t] => format!(
            " (no --contact-topic given; the log's Bool topic {t} is used with --contact-topic {t})"
        ),
        ts => format!(
            " (no --contact-topic given; the log's Bool topics {} are used with --contact-topic NAME)",
            ts.join(", ")
        ),
    }
}

/// Which detection runs on this series, and why (for the summary).
pub fn choose_detection(s: &Settings, log: &LogInfo, model: &Model) -> Result<(Detection, String)> {
    let flags = s.contact_topic.is_some() || !s.windows.is_empty();
    let efforts = log.have_effort && log.steps > 0;
    let detect = match s.detect.as_deref() {
        Some(d) if d != "auto" => {
            Detection::parse(d).map_err(|e| anyhow::anyhow!("--detect: {e}"))?
        }
        _ if flags => Detection::Flags,
        _ if efforts && !model.is_floating_base() => Detection::Effort,
        // Detecting `always` reports a contact at every step: never
        // chosen for the user.
        _ if efforts => bail!(
            "no contact flags, and a floating base has no momentum observer for the efforts on {}: pass --contact-topic or --window, or --detect always (a contact at every step)",
            s.joint_topic
        ),
        _ => bail!(
            "no contact flags and no efforts: the joint states on {} carry no finite effort for every model joint; pass --contact-topic or --window, or --detect always (a contact at every step)",
            s.joint_topic
        ),
    };
    let why = match detect {
        Detection::Flags if !flags => {
            bail!("--detect flags: needs --contact-topic or --window")
        }
        Detection::Flags => {
            if s.contact_topic.is_some() {
                "the contact topic".to_string()
            } else {
                "the --window list".to_string()
            }
        }
        Detection::Effort if model.is_floating_base() => bail!(
            "--detect effort: needs a fixed base (the momentum observer); use --contact-topic or --detect always"
        ),
        Detection::Effort if !efforts => bail!(
            "--detect effort: the joint states on {} carry no finite effort for every model joint",
            s.joint_topic
        ),
        Detection::Effort => format!(
            "the momentum observer on {} efforts{}",
            s.joint_topic,
            if s.detect.as_deref().is_none_or(|d| d == "auto") {
                auto_effort_why(&log.flag_topics)
            } else {
                String::new()
            }
        ),
        Detection::Always => "every step".to_string(),
        // `auto` is resolved above; never a panic if that changes.
        Detection::Auto => bail!("--detect auto: no detection was chosen"),
    };
    Ok((detect, format!("detection: {} ({why})", detect.name())))
}

/// Runs the estimator over the steps of `source`, calling `emit` with
/// every step's stamp (ns), its input and its contacts (none, one, or one
/// per touched link): the CSV writes a row per contact, or one empty row
/// ([`write_estimate_row`]), as does the Parquet table; the MCAP draws
/// them.
#[allow(clippy::too_many_arguments)]
pub fn estimate(
    s: &Settings,
    template: &ContactEstimator,
    model: &Model,
    source: &mut (dyn StepSource + Send),
    name: &str,
    detect: Detection,
    progress: Option<&indicatif::ProgressBar>,
    mut emit: impl FnMut(i64, &StepInput<'_>, &[ContactEstimate]) -> Result<()>,
) -> Result<Outcome> {
    let mut opts = template.options().clone();
    opts.detect = detect;
    let surfaces: Vec<_> = template
        .links()
        .iter()
        .copied()
        .zip(template.surfaces().iter().cloned())
        .collect();
    let mut est = ContactEstimator::with_surfaces(model, surfaces, opts)?;
    let have_effort = source.info().have_effort;
    let mut skipped = Vec::new();
    let (mut steps, mut in_contact_steps, mut estimates) = (0usize, 0usize, 0usize);
    let mut log_skipped = source.run(&mut |st: &Step<'_>| {
        steps += 1;
        let (bp, bt) = match &st.base {
            Some(Ok((p, v))) => (Some(*p), Some(*v)),
            Some(Err(why)) => {
                skipped.push(format!("{name}: joint state at t = {:.6} s: {why}", st.t));
                return Ok(());
            }
            None => (None, None),
        };
        let flag = if !s.windows.is_empty() {
            s.windows.iter().any(|&(a, b)| st.t >= a && st.t <= b)
        } else {
            s.contact_topic.is_some() && st.contact
        };
        let flags = [flag];
        let input = StepInput {
            t: st.t,
            q: st.q,
            qd: st.qd,
            // Every row is finite when the log has efforts, and effort
            // detection was refused without them.
            tau: have_effort.then_some(st.tau),
            base_pose: bp,
            base_twist: bt,
            in_contact: (detect == Detection::Flags).then_some(&flags[..]),
        };
        let contacts = est
            .step(&input)
            .with_context(|| format!("{name}: joint state at t = {:.6} s", st.t))?;
        let live = contacts.iter().filter(|c| c.flag.name() != "lost").count();
        in_contact_steps += usize::from(live > 0);
        estimates += live;
        emit(st.stamp_ns, &input, contacts)?;
        if let Some(pb) = progress {
            pb.inc(1);
        }
        Ok(())
    })?;
    log_skipped.extend(skipped);
    Ok(Outcome {
        steps,
        estimates,
        in_contact: in_contact_steps,
        skipped: log_skipped,
        extra_names: source.info().extra_names.clone(),
        notes: Vec::new(),
    })
}

/// Writes a step's rows of the estimator's CSV: one per contact, or one
/// empty row when there is none (as [`crate::io::table::Table::push_step`]
/// gathers them).
pub fn write_estimate_step(
    w: &mut impl Write,
    t_ns: i64,
    contacts: &[ContactEstimate],
    names: &[&str],
) -> std::io::Result<()> {
    if contacts.is_empty() {
        return write_estimate_row(w, t_ns, None, names);
    }
    contacts
        .iter()
        .try_for_each(|c| write_estimate_row(w, t_ns, Some(c), names))
}

/// Writes one row of the estimator's CSV ([`ESTIMATE_CSV_HEADER`]): the
/// contact `c` at stamp `t_ns`, or a step without contact (an empty link);
/// `names` are the model's link names.
pub fn write_estimate_row(
    w: &mut impl Write,
    t_ns: i64,
    c: Option<&ContactEstimate>,
    names: &[&str],
) -> std::io::Result<()> {
    let mut l = Line::default();
    l.push_stamp(t_ns);
    l.push(b",");
    w.write_all(l.as_bytes())?;
    w.write_all(c.map_or("", |c| names[c.link.index()]).as_bytes())?;
    let mut l = Line::default();
    let nan3 = [f64::NAN; 3];
    l.push(if c.is_some() { b",1" } else { b",0" });
    let p = c.map_or(nan3, |c| c.point.into());
    let pw = c.map_or(nan3, |c| c.point_world.into());
    for x in p.into_iter().chain(pw) {
        l.push_field(x);
    }
    l.push(b",0,");
    l.push(c.map_or("no_contact", |c| c.flag.name()).as_bytes());
    w.write_all(l.as_bytes())?;
    let mut l = Line::default();
    l.push_field(c.map_or(f64::NAN, |c| c.probability));
    let alt = c.and_then(|c| c.alternatives[0]);
    let a = alt.map_or(nan3, |a| a.point.into());
    for x in a {
        l.push_field(x);
    }
    l.push_field(alt.map_or(f64::NAN, |a| a.probability));
    let f = c.and_then(|c| c.force).map_or(nan3, |f| f.into());
    for x in f {
        l.push_field(x);
    }
    l.push_field(c.map_or(f64::NAN, |c| c.std));
    l.push(b",");
    w.write_all(l.as_bytes())?;
    if let Some(a) = alt {
        w.write_all(names[a.link.index()].as_bytes())?;
    }
    w.write_all(b"\n")
}
