//! The ROS 2 messages the scan reads, decoded by hand from CDR (or JSON)
//! without a ROS install: `sensor_msgs/msg/JointState`, `std_msgs/msg/Bool`,
//! `nav_msgs/msg/Odometry`, `geometry_msgs/msg/PoseStamped`,
//! `geometry_msgs/msg/TwistStamped` and `geometry_msgs/msg/PointStamped`.
//! Any bytes give a value or an error, never a panic.

use anyhow::{Context, Result, bail};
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
    /// Efforts (motor torques, N m or N); empty when the driver does not
    /// publish them (or the message ends before them).
    pub effort: Vec<f64>,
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
    // Efforts are optional to localization: a message cut before them
    // reads as one without (the series then says efforts are missing).
    if r.f64_seq(&mut out.effort).is_err() {
        out.effort.clear();
    }
    Ok(())
}

/// Decodes a CDR `geometry_msgs/msg/PointStamped`: `(stamp ns, frame, point)`.
pub fn decode_point_stamped_cdr(data: &[u8]) -> Result<(i64, String, [f64; 3])> {
    let mut r = Cdr::new(data)?;
    let t = r.stamp()?;
    let frame = r.string()?;
    Ok((t, frame, [r.f64()?, r.f64()?, r.f64()?]))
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
    out.effort = arr("effort").unwrap_or_default();
    Ok(())
}

pub(crate) fn decode_bool(encoding: &str, data: &[u8]) -> Result<bool> {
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
pub(crate) enum Kind {
    Joint,
    Contact,
    Odom,
    Pose,
    Twist,
    Other,
}

pub(crate) fn decode_base(kind: Kind, encoding: &str, data: &[u8]) -> Result<BaseSample> {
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

/// The role of a topic, which says how its payloads decode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// `sensor_msgs/msg/JointState`.
    Joint,
    /// `std_msgs/msg/Bool`.
    Contact,
    /// `nav_msgs/msg/Odometry`.
    Odom,
    /// `geometry_msgs/msg/PoseStamped`.
    Pose,
    /// `geometry_msgs/msg/TwistStamped`.
    Twist,
}

/// One payload, decoded.
#[derive(Clone, Debug)]
pub enum Decoded {
    /// A joint state.
    Joint(JointState),
    /// A contact flag.
    Contact(bool),
    /// A base state.
    Base(BaseSample),
}

/// Decodes one payload of a topic of `role` in `encoding` (`cdr` or
/// `json`), as the scan does: any bytes give a value or an error, never a
/// panic (the fuzz targets and property tests hold it to that).
pub fn decode_payload(role: Role, encoding: &str, data: &[u8]) -> Result<Decoded> {
    Ok(match role {
        Role::Joint => {
            let mut js = JointState::default();
            decode_joint(encoding, data, &mut js)?;
            Decoded::Joint(js)
        }
        Role::Contact => Decoded::Contact(decode_bool(encoding, data)?),
        Role::Odom => Decoded::Base(decode_base(Kind::Odom, encoding, data)?),
        Role::Pose => Decoded::Base(decode_base(Kind::Pose, encoding, data)?),
        Role::Twist => Decoded::Base(decode_base(Kind::Twist, encoding, data)?),
    })
}

/// A joint state in `encoding` into `js`.
pub(crate) fn decode_joint(encoding: &str, data: &[u8], js: &mut JointState) -> Result<()> {
    match encoding {
        "cdr" => decode_joint_state_cdr(data, js),
        "json" => decode_joint_state_json(data, js),
        e => bail!("message encoding '{e}' (expected cdr or json)"),
    }
}
