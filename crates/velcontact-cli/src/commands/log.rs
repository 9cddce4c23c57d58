//! Reading ROS 2 robot logs from MCAP files: joint states and contact flags,
//! decoded from CDR (or JSON) by hand, without a ROS install.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, Result, bail};
use mcap::read::{Options, RawMessageStream};

/// `sensor_msgs/msg/JointState`, as much of it as localization needs.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct JointState {
    /// Header stamp (ns), or the log time where the stamp is zero.
    pub stamp_ns: i64,
    /// Joint names.
    pub name: Vec<String>,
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

/// What was read from one file.
#[derive(Debug, Default)]
pub struct Log {
    /// Joint states of the joint topic, in log order.
    pub joint_states: Vec<JointState>,
    /// Contact flags `(header stamp or log time ns, value)` of the contact
    /// topic.
    pub contact: Vec<(i64, bool)>,
    /// Every topic.
    pub topics: BTreeMap<String, TopicStats>,
    /// First log time (ns), the origin of `--window`.
    pub start_ns: Option<u64>,
    /// Messages or records skipped, with the reason.
    pub skipped: Vec<String>,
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

    fn string(&mut self) -> Result<String> {
        let n = self.u32()? as usize;
        let s = self.take(n, 1)?;
        let s = s.strip_suffix(&[0]).unwrap_or(s);
        Ok(String::from_utf8_lossy(s).into_owned())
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
        out.reserve(n);
        for _ in 0..n {
            out.push(self.f64()?);
        }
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
    let _frame = r.string()?;
    let n = r.seq_len(4)?;
    out.name.clear();
    for _ in 0..n {
        out.name.push(r.string()?);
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
    out.name = v["name"]
        .as_array()
        .context("'name' is not an array")?
        .iter()
        .map(|x| x.as_str().unwrap_or_default().to_string())
        .collect();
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

/// Reads `path`: every topic's counts, and the joint states and contact
/// flags of the named topics. A corrupt or truncated file yields what could
/// be read, with the reason in `skipped`.
pub fn read(path: &Path, joint_topic: &str, contact_topic: Option<&str>) -> Result<Log> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    if bytes.is_empty() {
        bail!("{}: empty file, not an MCAP log", path.display());
    }
    let stream = RawMessageStream::new_with_options(&bytes, Options::IgnoreEndMagic.into())
        .with_context(|| format!("{}: not an MCAP file", path.display()))?;
    let mut log = Log::default();
    let mut stream = stream;
    let mut index = 0u64;
    let mut js = JointState::default();
    loop {
        let msg = match stream.next() {
            None => break,
            Some(Ok(m)) => m,
            Some(Err(e)) => {
                log.skipped.push(format!(
                    "{}: reading stopped after message {index}: {e}",
                    path.display()
                ));
                break;
            }
        };
        index += 1;
        let Some(ch) = stream.get_channel(msg.header.channel_id) else {
            log.skipped.push(format!(
                "{}: message {index} on unknown channel {}",
                path.display(),
                msg.header.channel_id
            ));
            continue;
        };
        let t = msg.header.log_time;
        log.start_ns = Some(log.start_ns.map_or(t, |s| s.min(t)));
        let st = log
            .topics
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
        st.count += 1;
        st.first = st.first.min(t);
        st.last = st.last.max(t);
        let fail = |what: &str, e: anyhow::Error| {
            format!(
                "{}: topic {}, message {index}: undecodable {what}: {e}",
                path.display(),
                ch.topic
            )
        };
        if ch.topic == joint_topic {
            let r = match ch.message_encoding.as_str() {
                "cdr" => decode_joint_state_cdr(&msg.data, &mut js),
                "json" => decode_joint_state_json(&msg.data, &mut js),
                e => Err(anyhow::anyhow!("message encoding '{e}'")),
            };
            match r {
                Ok(()) => {
                    if js.stamp_ns == 0 {
                        js.stamp_ns = t as i64;
                    }
                    log.joint_states.push(js.clone());
                }
                Err(e) => log.skipped.push(fail("JointState", e)),
            }
        } else if Some(ch.topic.as_str()) == contact_topic {
            match decode_bool(&ch.message_encoding, &msg.data) {
                Ok(b) => log.contact.push((t as i64, b)),
                Err(e) => log.skipped.push(fail("Bool", e)),
            }
        }
    }
    Ok(log)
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
