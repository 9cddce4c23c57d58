//! Limits on what an argument may ask to allocate.
//!
//! A spacing of a micrometre, a count of 10^12 samples or 10^8 particles
//! would abort the process when the allocation fails (Rust aborts on out of
//! memory), which kills a Python interpreter with it. So sizes are
//! estimated before anything is allocated and refused with
//! [`Error::TooLarge`], naming the argument and the bytes needed, past a
//! cap or past the memory the machine has available.

use crate::{Error, Result};

/// The most surface samples one surface may hold: 2^26 (about 67 million,
/// several GB). A link sampled at 0.1 mm over 0.1 m^2 of surface needs
/// 10^7.
pub const MAX_SAMPLES: usize = 1 << 26;

/// The most particles one filter may hold: 2^26. A filter localizes well
/// with 10^3 to 10^5.
pub const MAX_PARTICLES: usize = 1 << 26;

/// What a size check is about: the argument (with its value), the items it
/// counts, their size and cap, and what to ask for instead.
#[derive(Clone, Copy, Debug)]
pub struct Request<'a> {
    /// The argument and its value, as the message shows them.
    pub what: &'a str,
    /// The items counted (`"samples"`, `"particles"`).
    pub items: &'a str,
    /// Bytes each item takes.
    pub bytes_each: usize,
    /// The most items allowed.
    pub cap: usize,
    /// What to do instead (`"a coarser spacing"`).
    pub instead: &'a str,
}

/// Surface samples: [`MAX_SAMPLES`], 256 bytes each (point, normal, weight,
/// kind, element, the velocity constraint's row, the hierarchy's share).
pub fn samples(what: &str) -> Request<'_> {
    Request {
        what,
        items: "samples",
        bytes_each: 256,
        cap: MAX_SAMPLES,
        instead: "ask for a coarser spacing or a smaller count",
    }
}

/// Filter particles: [`MAX_PARTICLES`], 128 bytes each with their scratch.
pub fn particles(what: &str) -> Request<'_> {
    Request {
        what,
        items: "particles",
        bytes_each: 128,
        cap: MAX_PARTICLES,
        instead: "ask for fewer particles",
    }
}

/// Checks that `count` items of `r` may be allocated: at most its cap, and
/// within the memory available now (`MemAvailable` of `/proc/meminfo`
/// where there is one).
pub fn check(r: Request<'_>, count: f64) -> Result<()> {
    let Request {
        what,
        items,
        bytes_each,
        cap,
        instead,
    } = r;
    let n = if count.is_finite() {
        count.max(0.0).ceil()
    } else {
        f64::MAX
    };
    let count = n.min(u128::MAX as f64) as u128;
    let bytes = count.saturating_mul(bytes_each as u128);
    if count > cap as u128 {
        return Err(Error::TooLarge {
            what: what.into(),
            count,
            items: items.into(),
            bytes,
            limit: format!("the cap is {cap} {items}; {instead}"),
        });
    }
    if let Some(avail) = available_memory() {
        if bytes > avail as u128 {
            return Err(Error::TooLarge {
                what: what.into(),
                count,
                items: items.into(),
                bytes,
                limit: format!(
                    "only {} is available; {instead}",
                    human_bytes(avail as u128)
                ),
            });
        }
    }
    Ok(())
}

/// The memory available to a new allocation (bytes), where the system says.
pub fn available_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb.saturating_mul(1024))
}

/// `bytes` in B, KiB, MiB, GiB or TiB.
pub fn human_bytes(bytes: u128) -> String {
    let units = ["B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"];
    let mut v = bytes as f64;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < units.len() {
        v /= 1024.0;
        u += 1;
    }
    if u == 0 {
        format!("{bytes} B")
    } else {
        format!("{v:.1} {}", units[u])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refuses_past_the_cap_and_names_the_argument() {
        assert!(check(samples("spacing"), 1000.0).is_ok());
        let e = check(samples("spacing 1e-06"), 3e12).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.starts_with("spacing 1e-06: 3000000000000 samples would need 698.5 TiB"),
            "{msg}"
        );
        assert!(
            msg.contains("the cap is 67108864 samples; ask for a coarser spacing"),
            "{msg}"
        );
        let e = check(particles("num_particles"), f64::INFINITY).unwrap_err();
        assert!(matches!(e, Error::TooLarge { .. }));
    }

    #[test]
    fn bytes_read_as_people_write_them() {
        assert_eq!(human_bytes(512), "512 B");
        assert_eq!(human_bytes(1536), "1.5 KiB");
        assert_eq!(human_bytes(3 << 30), "3.0 GiB");
    }
}
