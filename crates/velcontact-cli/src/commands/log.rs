//! Reading ROS 2 robot logs from MCAP files: joint states and contact flags,
//! decoded from CDR (or JSON) by hand, without a ROS install.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, Result, bail};
use mcap::read::{Options, RawMessageStream};
use nalgebra::{Isometry3, Quaternion, UnitQuaternion, Vector3};
use velcontact_core::spatial::Twist;

/// `sensor_msgs/msg/JointState`, as much of it as localization needs.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct JointState {
    /// Header stamp (ns), or the log time where the stamp is zero.
    pub stamp_ns: i64,
    /// Joint names.
    pub name: Vec<String>,
    /// Whether `name` differs from the previous message's (the decoder
    /// reuses one `JointState`, so unchanged names cost no allocation).
    pub names_changed: bool,
    /// Positions (rad or m).
    pub position: Vec<f64>,
    /// Velocities; empty when the driver does not publish them.
    pub velocity: Vec<f64>,
}

/// Per-topic counts of a log.
#[derive(Clone, Debug, Default)]
pub struct TopicStats {
    /// Schema name.
    pub schema: String,
    /// Message encoding.
    pub encoding: String,
    /// Messages.
    pub count: u64,
    /// First and last log time (ns).
    pub first: u64,
    /// Last log time (ns).
    pub last: u64,
}

/// A little-endian or big-endian CDR reader over one message, alignment
/// counted from after the 4-byte encapsulation header.
struct Cdr<'a> {
    buf: &'a [u8],
    pos: usize,
    le: bool,
}

impl<'a> Cdr<'a> {
    fn new(data: &'a [u8]) -> Result<Self> {
        if data.len() < 4 {
            bail!("{} bytes, shorter than the CDR header", data.len());
        }
        let le = match data[1] {
            0x01 | 0x03 => true,
            0x00 | 0x02 => false,
            k => bail!("unknown CDR encapsulation kind {k:#04x}"),
        };
        Ok(Self {
            buf: &data[4..],
            pos: 0,
            le,
        })
    }

    fn take(&mut self, n: usize, align: usize) -> Result<&'a [u8]> {
        self.pos = self.pos.div_ceil(align) * align;
        let end = self.pos.checked_add(n).filter(|&e| e <= self.buf.len());
        let Some(end) = end else {
            bail!("message ends at byte {} of {}", self.pos, self.buf.len());
        };
        let s = &self.buf[self.pos..end];
        self.pos = end;
        Ok(s)
    }

    fn u32(&mut self) -> Result<u32> {
        let b: [u8; 4] = self.take(4, 4)?.try_into().expect("4 bytes");
        Ok(if self.le {
            u32::from_le_bytes(b)
        } else {
            u32::from_be_bytes(b)
        })
    }

    fn f64(&mut self) -> Result<f64> {
        let b: [u8; 8] = self.take(8, 8)?.try_into().expect("8 bytes");
        Ok(if self.le {
            f64::from_le_bytes(b)
        } else {
            f64::from_be_bytes(b)
        })
    }

    fn str_bytes(&mut self) -> Result<&'a [u8]> {
        let n = self.u32()? as usize;
        let s = self.take(n, 1)?;
        Ok(s.strip_suffix(&[0]).unwrap_or(s))
    }

    fn string(&mut self) -> Result<String> {
        Ok(String::from_utf8_lossy(self.str_bytes()?).into_owned())
    }

    fn skip_string(&mut self) -> Result<()> {
        self.str_bytes().map(|_| ())
    }

    fn seq_len(&mut self, elem: usize) -> Result<usize> {
        let n = self.u32()? as usize;
        if n.saturating_mul(elem) > self.buf.len() - self.pos.min(self.buf.len()) {
            bail!("a sequence of {n} elements is longer than the message");
        }
        Ok(n)
    }

    fn f64_seq(&mut self, out: &mut Vec<f64>) -> Result<()> {
        let n = self.seq_len(8)?;
        out.clear();
        if n == 0 {
            return Ok(());
        }
        // One bounds check for the whole sequence.
        let raw = self.take(8 * n, 8)?;
        let le = self.le;
        out.extend(raw.chunks_exact(8).map(|c| {
            let b: [u8; 8] = c.try_into().expect("8 bytes");
            if le {
                f64::from_le_bytes(b)
            } else {
                f64::from_be_bytes(b)
            }
        }));
        Ok(())
    }

    fn stamp(&mut self) -> Result<i64> {
        let sec = self.u32()? as i32;
        let nsec = self.u32()?;
        Ok(sec as i64 * 1_000_000_000 + nsec as i64)
    }
}

/// Decodes a CDR `sensor_msgs/msg/JointState`.
pub fn decode_joint_state_cdr(data: &[u8], out: &mut JointState) -> Result<()> {
    let mut r = Cdr::new(data)?;
    out.stamp_ns = r.stamp()?;
    r.skip_string()?; // frame_id
    let n = r.seq_len(4)?;
    out.names_changed = n != out.name.len();
    out.name.resize(n, String::new());
    for i in 0..n {
        let s = r.str_bytes()?;
        if out.name[i].as_bytes() != s {
            out.name[i] = String::from_utf8_lossy(s).into_owned();
            out.names_changed = true;
        }
    }
    r.f64_seq(&mut out.position)?;
    r.f64_seq(&mut out.velocity)?;
    Ok(())
}

/// Decodes a CDR `geometry_msgs/msg/PointStamped`: `(stamp ns, frame, point)`.
pub fn decode_point_stamped_cdr(data: &[u8]) -> Result<(i64, String, [f64; 3])> {
    let mut r = Cdr::new(data)?;
    let t = r.stamp()?;
    let frame = r.string()?;
    Ok((t, frame, [r.f64()?, r.f64()?, r.f64()?]))
}

/// Every `geometry_msgs/msg/PointStamped` on `topic` of the MCAP `bytes`.
pub fn read_points(bytes: &[u8], topic: &str) -> Result<Vec<(i64, String, [f64; 3])>> {
    let mut stream = RawMessageStream::new_with_options(bytes, Options::IgnoreEndMagic.into())?;
    let mut out = Vec::new();
    while let Some(m) = stream.next() {
        let m = m?;
        if stream
            .get_channel(m.header.channel_id)
            .is_some_and(|c| c.topic == topic)
        {
            out.push(decode_point_stamped_cdr(&m.data)?);
        }
    }
    Ok(out)
}

fn decode_joint_state_json(data: &[u8], out: &mut JointState) -> Result<()> {
    let v: serde_json::Value = serde_json::from_slice(data)?;
    let stamp = &v["header"]["stamp"];
    out.stamp_ns =
        stamp["sec"].as_i64().unwrap_or(0) * 1_000_000_000 + stamp["nanosec"].as_i64().unwrap_or(0);
    let arr = |k: &str| -> Result<Vec<f64>> {
        match v.get(k) {
            None | Some(serde_json::Value::Null) => Ok(Vec::new()),
            Some(a) => a
                .as_array()
                .with_context(|| format!("'{k}' is not an array"))?
                .iter()
                .map(|x| x.as_f64().with_context(|| format!("'{k}' holds {x}")))
                .collect(),
        }
    };
    let names: Vec<String> = v["name"]
        .as_array()
        .context("'name' is not an array")?
        .iter()
        .map(|x| x.as_str().unwrap_or_default().to_string())
        .collect();
    out.names_changed = names != out.name;
    out.name = names;
    out.position = arr("position")?;
    out.velocity = arr("velocity")?;
    Ok(())
}

fn decode_bool(encoding: &str, data: &[u8]) -> Result<bool> {
    if encoding == "json" {
        let v: serde_json::Value = serde_json::from_slice(data)?;
        return v["data"].as_bool().context("'data' is not a boolean");
    }
    let mut r = Cdr::new(data)?;
    Ok(r.take(1, 1)?[0] != 0)
}

/// A base state sample: the pose and/or the body twist of the floating
/// base at a time (ns).
#[derive(Clone, Copy, Debug)]
pub struct BaseSample {
    /// Header stamp (or log time) in ns.
    pub t_ns: i64,
    /// Pose of the base in the world.
    pub pose: Option<Isometry3<f64>>,
    /// Body twist `[v; w]` of the base (ROS: the odometry twist is in the
    /// child frame, i.e. the base's own).
    pub twist: Option<Twist>,
}

/// Topic names to decode.
#[derive(Clone, Copy, Debug, Default)]
pub struct Topics<'a> {
    /// `sensor_msgs/msg/JointState`.
    pub joint: &'a str,
    /// `std_msgs/msg/Bool` contact flags.
    pub contact: Option<&'a str>,
    /// `nav_msgs/msg/Odometry` of the floating base.
    pub odom: Option<&'a str>,
    /// `geometry_msgs/msg/PoseStamped` of the floating base.
    pub pose: Option<&'a str>,
    /// `geometry_msgs/msg/TwistStamped` of the floating base (body frame).
    pub twist: Option<&'a str>,
}

/// One decoded message.
pub enum Msg<'m> {
    /// A joint state (reused between calls).
    Joint(&'m JointState),
    /// A contact flag at a time (ns).
    Contact(i64, bool),
    /// A base state.
    Base(BaseSample),
}

fn read_stamp_cdr(r: &mut Cdr<'_>) -> Result<(i64, String)> {
    Ok((r.stamp()?, r.string()?))
}

fn read_pose_cdr(r: &mut Cdr<'_>) -> Result<Isometry3<f64>> {
    let p = Vector3::new(r.f64()?, r.f64()?, r.f64()?);
    let (x, y, z, w) = (r.f64()?, r.f64()?, r.f64()?, r.f64()?);
    let q = Quaternion::new(w, x, y, z);
    if !(q.norm() > 0.5 && q.norm() < 1.5 && p.iter().all(|v| v.is_finite())) {
        bail!("not a pose: position {p:?}, quaternion [{x}, {y}, {z}, {w}] (x, y, z, w)");
    }
    Ok(Isometry3::from_parts(
        p.into(),
        UnitQuaternion::from_quaternion(q),
    ))
}

fn read_twist_cdr(r: &mut Cdr<'_>) -> Result<Twist> {
    let v = Vector3::new(r.f64()?, r.f64()?, r.f64()?);
    let w = Vector3::new(r.f64()?, r.f64()?, r.f64()?);
    if !v.iter().chain(w.iter()).all(|x| x.is_finite()) {
        bail!("non-finite twist");
    }
    Ok(Twist::new(v, w))
}

/// Decodes a CDR `nav_msgs/msg/Odometry`.
pub fn decode_odometry_cdr(data: &[u8]) -> Result<BaseSample> {
    let mut r = Cdr::new(data)?;
    let (t, _frame) = read_stamp_cdr(&mut r)?;
    let _child = r.string()?;
    let pose = read_pose_cdr(&mut r)?;
    for _ in 0..36 {
        r.f64()?;
    }
    let twist = read_twist_cdr(&mut r)?;
    Ok(BaseSample {
        t_ns: t,
        pose: Some(pose),
        twist: Some(twist),
    })
}

fn json_f64(v: &serde_json::Value, path: &[&str]) -> Result<f64> {
    let mut x = v;
    for k in path {
        x = &x[*k];
    }
    x.as_f64()
        .with_context(|| format!("'{}' is not a number", path.join(".")))
}

fn json_stamp(v: &serde_json::Value) -> i64 {
    let s = &v["header"]["stamp"];
    s["sec"].as_i64().unwrap_or(0) * 1_000_000_000 + s["nanosec"].as_i64().unwrap_or(0)
}

fn json_pose(v: &serde_json::Value) -> Result<Isometry3<f64>> {
    let f = |k: &[&str]| json_f64(v, k);
    let p = Vector3::new(
        f(&["position", "x"])?,
        f(&["position", "y"])?,
        f(&["position", "z"])?,
    );
    let q = Quaternion::new(
        f(&["orientation", "w"])?,
        f(&["orientation", "x"])?,
        f(&["orientation", "y"])?,
        f(&["orientation", "z"])?,
    );
    if !(q.norm() > 0.5 && q.norm() < 1.5) {
        bail!("not a unit quaternion: {q:?}");
    }
    Ok(Isometry3::from_parts(
        p.into(),
        UnitQuaternion::from_quaternion(q),
    ))
}

fn json_twist(v: &serde_json::Value) -> Result<Twist> {
    let f = |k: &[&str]| json_f64(v, k);
    Ok(Twist::new(
        Vector3::new(
            f(&["linear", "x"])?,
            f(&["linear", "y"])?,
            f(&["linear", "z"])?,
        ),
        Vector3::new(
            f(&["angular", "x"])?,
            f(&["angular", "y"])?,
            f(&["angular", "z"])?,
        ),
    ))
}

#[derive(Clone, Copy, PartialEq)]
enum Kind {
    Joint,
    Contact,
    Odom,
    Pose,
    Twist,
    Other,
}

fn decode_base(kind: Kind, encoding: &str, data: &[u8]) -> Result<BaseSample> {
    if encoding == "json" {
        let v: serde_json::Value = serde_json::from_slice(data)?;
        let t = json_stamp(&v);
        return Ok(match kind {
            Kind::Odom => BaseSample {
                t_ns: t,
                pose: Some(json_pose(&v["pose"]["pose"])?),
                twist: Some(json_twist(&v["twist"]["twist"])?),
            },
            Kind::Pose => BaseSample {
                t_ns: t,
                pose: Some(json_pose(&v["pose"])?),
                twist: None,
            },
            _ => BaseSample {
                t_ns: t,
                pose: None,
                twist: Some(json_twist(&v["twist"])?),
            },
        });
    }
    if encoding != "cdr" {
        bail!("message encoding '{encoding}' (expected cdr or json)");
    }
    match kind {
        Kind::Odom => decode_odometry_cdr(data),
        Kind::Pose => {
            let mut r = Cdr::new(data)?;
            let (t, _) = read_stamp_cdr(&mut r)?;
            Ok(BaseSample {
                t_ns: t,
                pose: Some(read_pose_cdr(&mut r)?),
                twist: None,
            })
        }
        _ => {
            let mut r = Cdr::new(data)?;
            let (t, _) = read_stamp_cdr(&mut r)?;
            Ok(BaseSample {
                t_ns: t,
                pose: None,
                twist: Some(read_twist_cdr(&mut r)?),
            })
        }
    }
}

/// What a scan found besides the decoded messages.
#[derive(Debug, Default)]
pub struct Scan {
    /// Every topic.
    pub topics: BTreeMap<String, TopicStats>,
    /// First log time (ns), the origin of `--window`.
    pub start_ns: Option<u64>,
    /// Messages or records skipped, with the reason.
    pub skipped: Vec<String>,
}

/// Reads the MCAP file at `path` from memory, calling `f` for every decoded
/// message of the named topics, in log order. A corrupt or truncated file
/// yields what could be read, the reason in [`Scan::skipped`]; an error from
/// `f` stops the scan and is returned.
pub fn scan(
    path: &Path,
    topics: &Topics<'_>,
    f: impl FnMut(Msg<'_>, u64) -> Result<()>,
) -> Result<Scan> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    scan_bytes(&bytes, &path.display().to_string(), topics, f)
}

/// [`scan`] over bytes already in memory; `name` names them in messages.
pub fn scan_bytes(
    bytes: &[u8],
    name: &str,
    topics: &Topics<'_>,
    mut f: impl FnMut(Msg<'_>, u64) -> Result<()>,
) -> Result<Scan> {
    if bytes.is_empty() {
        bail!("{name}: empty file, not an MCAP log");
    }
    let mut stream = RawMessageStream::new_with_options(bytes, Options::IgnoreEndMagic.into())
        .with_context(|| format!("{name}: not an MCAP file"))?;
    let mut out = Scan::default();
    let mut kinds: BTreeMap<u16, (Kind, String)> = BTreeMap::new();
    let mut index = 0u64;
    let mut js = JointState::default();
    loop {
        let msg = match stream.next() {
            None => break,
            Some(Ok(m)) => m,
            Some(Err(e)) => {
                out.skipped.push(format!(
                    "{name}: reading stopped after message {index}: {e}"
                ));
                break;
            }
        };
        index += 1;
        let id = msg.header.channel_id;
        let t = msg.header.log_time;
        out.start_ns = Some(out.start_ns.map_or(t, |s| s.min(t)));
        #[allow(clippy::map_entry)] // the entry would borrow `kinds` across the channel lookup
        if !kinds.contains_key(&id) {
            let Some(ch) = stream.get_channel(id) else {
                out.skipped
                    .push(format!("{name}: message {index} on unknown channel {id}"));
                continue;
            };
            let topic = ch.topic.as_str();
            let kind = if topic == topics.joint {
                Kind::Joint
            } else if Some(topic) == topics.contact {
                Kind::Contact
            } else if Some(topic) == topics.odom {
                Kind::Odom
            } else if Some(topic) == topics.pose {
                Kind::Pose
            } else if Some(topic) == topics.twist {
                Kind::Twist
            } else {
                Kind::Other
            };
            out.topics
                .entry(ch.topic.clone())
                .or_insert_with(|| TopicStats {
                    schema: ch
                        .schema
                        .as_ref()
                        .map(|s| s.name.clone())
                        .unwrap_or_default(),
                    encoding: ch.message_encoding.clone(),
                    first: t,
                    last: t,
                    ..Default::default()
                });
            kinds.insert(id, (kind, ch.topic.clone()));
        }
        let (kind, topic) = &kinds[&id];
        let st = out.topics.get_mut(topic).expect("registered");
        st.count += 1;
        st.first = st.first.min(t);
        st.last = st.last.max(t);
        if *kind == Kind::Other {
            continue;
        }
        let encoding = &st.encoding;
        let decoded: Result<Msg<'_>> = match kind {
            Kind::Joint => match encoding.as_str() {
                "cdr" => decode_joint_state_cdr(&msg.data, &mut js),
                "json" => decode_joint_state_json(&msg.data, &mut js),
                e => Err(anyhow::anyhow!(
                    "message encoding '{e}' (expected cdr or json)"
                )),
            }
            .map(|()| {
                if js.stamp_ns == 0 {
                    js.stamp_ns = t as i64;
                }
                Msg::Joint(&js)
            }),
            Kind::Contact => decode_bool(encoding, &msg.data).map(|b| Msg::Contact(t as i64, b)),
            _ => decode_base(*kind, encoding, &msg.data).map(|mut b| {
                if b.t_ns == 0 {
                    b.t_ns = t as i64;
                }
                Msg::Base(b)
            }),
        };
        match decoded {
            Ok(m) => f(m, index)?,
            Err(e) => out.skipped.push(format!(
                "{name}: topic {topic}, message {index}: undecodable ({}): {e}",
                st.schema
            )),
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cdr_joint_state(names: &[&str], pos: &[f64], vel: &[f64]) -> Vec<u8> {
        let mut b = vec![0u8, 1, 0, 0];
        let mut body: Vec<u8> = Vec::new();
        let align = |body: &mut Vec<u8>, a: usize| {
            while body.len() % a != 0 {
                body.push(0);
            }
        };
        let u32le = |body: &mut Vec<u8>, v: u32| {
            align(body, 4);
            body.extend_from_slice(&v.to_le_bytes());
        };
        u32le(&mut body, 12);
        u32le(&mut body, 500_000_000);
        u32le(&mut body, 5);
        body.extend_from_slice(b"base\0");
        u32le(&mut body, names.len() as u32);
        for n in names {
            u32le(&mut body, n.len() as u32 + 1);
            body.extend_from_slice(n.as_bytes());
            body.push(0);
        }
        for seq in [pos, vel, &[]] {
            u32le(&mut body, seq.len() as u32);
            for v in seq {
                align(&mut body, 8);
                body.extend_from_slice(&v.to_le_bytes());
            }
        }
        b.extend(body);
        b
    }

    #[test]
    fn decodes_cdr_joint_states_and_rejects_short_ones() {
        let data = cdr_joint_state(&["a", "bc"], &[0.5, -1.0], &[2.0, 3.0]);
        let mut js = JointState::default();
        decode_joint_state_cdr(&data, &mut js).unwrap();
        assert_eq!(js.name, ["a", "bc"]);
        assert_eq!(js.position, [0.5, -1.0]);
        assert_eq!(js.velocity, [2.0, 3.0]);
        assert_eq!(js.stamp_ns, 12_500_000_000);
        for cut in [3, 10, data.len() - 9] {
            assert!(decode_joint_state_cdr(&data[..cut], &mut js).is_err());
        }
    }
}
