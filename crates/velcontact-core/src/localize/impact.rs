//! Finding the impact in the twists themselves, rather than trusting the
//! contact flag's timing (detectors lag, simulators with a collision margin
//! lead, and aligning a flag to joint-state stamps can shift it by a
//! sample).
//!
//! An impact stops the struck point's normal velocity: the link's twist
//! jumps. The jump into step `k` is measured in point speed over the
//! surface, `|dv| + |dw| R`, per second, and weighed by how fast the link
//! was moving before it relative to after (`min(1, |V_{k-1}| / |V_k|)`, in
//! the same point speed): an impact stops a moving link, while a commanded
//! motion that starts from rest is as abrupt and stops nothing.
//!
//! Flags also flicker: a force threshold near the contact force, or a
//! simulator's contact that is lost for a sample while the body rests on
//! the edge, drops the flag for a few milliseconds inside one contact.
//! Such a drop, from the last set sample before it to the first after it
//! no longer than [`FLAG_DROPOUT`], is bridged ([`bridge_dropouts`]): the
//! contact goes on, rather than ending and starting again (which would
//! throw away what the estimate has gathered and test eq. 9 on a twist
//! taken in contact).

use crate::spatial::Twist;

/// The longest drop of a contact flag (s), from the last set sample before
/// it to the first set one after, that is taken for flicker and bridged.
/// Long enough for a one-sample drop at 100 Hz; a real lift-off and
/// re-contact within it is a bounce, whose contact is where it was.
pub const FLAG_DROPOUT: f64 = 0.02;

/// Whether a flag set at `last_set` and again (or still unset) at `t` is
/// within a drop of at most `hold` seconds: the one rule of the batch
/// bridging ([`bridge_dropouts`]) and the tracker's streaming hold. A
/// nanosecond's slack, as stamps are rounded to it.
#[inline]
pub fn within_dropout(last_set: f64, t: f64, hold: f64) -> bool {
    t - last_set <= hold + 1e-9
}

/// Whether each step is inside a contact once the flag's drops of at most
/// `hold` seconds between two set samples are bridged (`t` the sample
/// times, increasing, as long as `in_contact`). Drops before the first or
/// after the last set sample are not drops.
pub fn bridge_dropouts(in_contact: &[bool], t: &[f64], hold: f64) -> Vec<bool> {
    let mut held = in_contact.to_vec();
    let mut last_set: Option<usize> = None;
    for k in 0..in_contact.len().min(t.len()) {
        if !in_contact[k] {
            continue;
        }
        if let Some(i) = last_set {
            if k > i + 1 && within_dropout(t[i], t[k], hold) {
                held[i + 1..k].fill(true);
            }
        }
        last_set = Some(k);
    }
    held
}

/// The largest point speed of twist `tw` over a surface of radius `r`:
/// `|v| + |w| r` (m/s).
#[inline]
pub fn point_speed(tw: &Twist, r: f64) -> f64 {
    tw.linear.norm() + tw.angular.norm() * r
}

/// The weighed jump rate (m/s^2) from `(t0, a)` to `(t1, b)` (see the
/// module docs).
pub fn jump_rate(r: f64, (t0, a): (f64, &Twist), (t1, b): (f64, &Twist)) -> f64 {
    let d = Twist::new(b.linear - a.linear, b.angular - a.angular);
    let (sa, sb) = (point_speed(a, r), point_speed(b, r));
    let moving = if sb > 0.0 { (sa / sb).min(1.0) } else { 1.0 };
    moving * point_speed(&d, r) / (t1 - t0).max(1e-9)
}

/// The impact among steps `first..end` of a series (`at(k)` gives step
/// `k`'s time and twist; `first >= 1`): the first step of the latest run of
/// steps whose jumps are at least half the largest, when that largest
/// clearly stands out (three times the median jump); `None` otherwise. The latest, because the window
/// before a flag may also hold the start of a commanded motion; bounces
/// after an impact are smaller than it. Returns the largest jump too.
/// `scratch` keeps its capacity between calls.
pub fn find_impact<'a>(
    r: f64,
    first: usize,
    end: usize,
    at: impl Fn(usize) -> (f64, &'a Twist),
    scratch: &mut Vec<f64>,
) -> (Option<usize>, f64) {
    find_impact_by(r, first, end, at, scratch, true)
}

/// [`find_impact`] choosing the first step whose jump is at least half the
/// largest (`latest` false), for a window after a flag that leads: there
/// the impact comes before its bounces.
pub fn find_impact_by<'a>(
    r: f64,
    first: usize,
    end: usize,
    at: impl Fn(usize) -> (f64, &'a Twist),
    scratch: &mut Vec<f64>,
    latest: bool,
) -> (Option<usize>, f64) {
    scratch.clear();
    let first = first.max(1);
    if first >= end {
        return (None, 0.0);
    }
    scratch.extend((first..end).map(|k| jump_rate(r, at(k - 1), at(k))));
    let max = scratch.iter().copied().fold(0.0, f64::max);
    let big = |j: f64| j >= 0.5 * max;
    let mut k = if latest {
        scratch.iter().rposition(|&j| big(j))
    } else {
        scratch.iter().position(|&j| big(j))
    }
    .unwrap_or(0);
    // An impact may spread over a few samples: its first.
    while latest && k > 0 && big(scratch[k - 1]) {
        k -= 1;
    }
    scratch.sort_by(f64::total_cmp);
    let median = scratch[scratch.len() / 2];
    if max > 3.0 * median && max > 0.0 {
        (Some(first + k), max)
    } else {
        (None, max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    /// Drops up to the hold between two set samples are bridged, longer
    /// ones and those at the ends are not; the rate does not matter, only
    /// the seconds.
    #[test]
    fn bridges_short_drops_by_time() {
        let f = |s: &str| s.bytes().map(|b| b == b'1').collect::<Vec<bool>>();
        let ms = |n: usize, dt: f64| (0..n).map(|k| k as f64 * dt).collect::<Vec<f64>>();
        // 1 kHz: a 2 ms and a 20 ms drop bridged, a 21 ms one not.
        let mut flags = f("0011");
        flags.extend(f("0").repeat(1));
        flags.extend(f("11"));
        flags.extend(vec![false; 19]);
        flags.extend(f("11"));
        flags.extend(vec![false; 20]);
        flags.extend(f("110"));
        let held = bridge_dropouts(&flags, &ms(flags.len(), 1e-3), FLAG_DROPOUT);
        let mut want = f("0011111");
        want.extend(vec![true; 19]);
        want.extend(f("11"));
        want.extend(vec![false; 20]);
        want.extend(f("110"));
        assert_eq!(held, want);
        // 100 Hz: one sample (20 ms between set samples) bridged, two not.
        let flags = f("1101100110");
        let held = bridge_dropouts(&flags, &ms(flags.len(), 1e-2), FLAG_DROPOUT);
        assert_eq!(held, f("1111100110"));
    }

    /// A link moving steadily that is stopped at step 30 is found there; the
    /// same series that starts from rest at step 5 (as abrupt) is not
    /// misled by the start.
    #[test]
    fn finds_the_stop_not_the_start() {
        let tw: Vec<Twist> = (0..60)
            .map(|k| {
                let w = if k < 5 {
                    0.0
                } else if k < 30 {
                    2.0
                } else {
                    0.2
                };
                Twist::new(Vector3::new(0.0, 0.1 * w, 0.0), Vector3::new(0.0, 0.0, w))
            })
            .collect();
        let t: Vec<f64> = (0..60).map(|k| k as f64 * 1e-3).collect();
        let mut s = Vec::new();
        let (k, max) = find_impact(0.2, 1, 60, |k| (t[k], &tw[k]), &mut s);
        assert_eq!(k, Some(30));
        assert!(max > 0.0);
        // Smooth motion: no impact stands out.
        let smooth: Vec<Twist> = (0..60)
            .map(|k| {
                Twist::new(
                    Vector3::zeros(),
                    Vector3::new(0.0, 0.0, 1.0 + 0.01 * k as f64),
                )
            })
            .collect();
        let (k, _) = find_impact(0.2, 1, 60, |k| (t[k], &smooth[k]), &mut s);
        assert_eq!(k, None);
    }
}
