//! The CSV output: one row per joint-state step and link.

use std::io::Write;

use super::fixed::Line;
use crate::pipeline::Row;

/// The CSV header.
pub const CSV_HEADER: &str =
    "t,link,in_contact,x,y,z,wx,wy,wz,n_candidates,flag,p,alt_x,alt_y,alt_z,alt_p";

/// Writes one CSV row (no allocation: numbers are formatted into a stack
/// buffer, with the text of `{:.9}` (a value that rounds to zero without
/// its sign), and written at once).
pub fn write_csv_row(w: &mut impl Write, link: &str, r: &Row) -> std::io::Result<()> {
    let mut l = Line::default();
    l.push_stamp(r.t_ns);
    l.push(b",");
    w.write_all(l.as_bytes())?;
    w.write_all(link.as_bytes())?;
    let mut l = Line::default();
    l.push(if r.in_contact { b",1" } else { b",0" });
    for v in [r.local, r.world] {
        match v {
            Some(v) => {
                for x in [v.x, v.y, v.z] {
                    l.push(b",");
                    l.push_f64_9(x);
                }
            }
            None => l.push(b",nan,nan,nan"),
        }
    }
    l.push(b",");
    l.push_u64(r.n_candidates as u64);
    l.push(b",");
    l.push(r.flag.name().as_bytes());
    let mut l2 = Line::default();
    l2.push_field(r.probability);
    match r.alternative {
        Some((a, p)) => {
            for x in [a.x, a.y, a.z, p] {
                l2.push_field(x);
            }
        }
        None => l2.push(b",nan,nan,nan,nan"),
    }
    l2.push(b"\n");
    w.write_all(l.as_bytes())?;
    w.write_all(l2.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;
    use velcontact_core::localize::TrackFlag;

    #[test]
    fn csv_rows_match_the_standard_formatting() {
        // `{:.9}`, but a value that rounds to zero without a sign (see
        // `fixed`).
        let f9 = |v: f64| {
            let s = format!("{v:.9}");
            if s == "-0.000000000" {
                "0.000000000".to_string()
            } else {
                s
            }
        };
        for (t_ns, local, flag) in [
            (
                1_700_000_000_123_456_789i64,
                Some(Vector3::new(0.012345678951, -0.5, 1e-12)),
                TrackFlag::Tracked,
            ),
            (-1_500_000_000, None, TrackFlag::NoContact),
            (
                0,
                Some(Vector3::new(-0.0, 3.0, -2.5e-10)),
                TrackFlag::Ambiguous,
            ),
        ] {
            let r = Row {
                t_ns,
                link: 0,
                in_contact: local.is_some(),
                local,
                world: local.map(|v| v * 2.0),
                n_candidates: 224,
                flag,
                probability: if local.is_some() { 0.75 } else { f64::NAN },
                alternative: local.map(|v| (v * 3.0, 0.25)),
            };
            let mut got = Vec::new();
            write_csv_row(&mut got, "foot_link", &r).unwrap();
            let mut want = format!(
                "{}.{:09},foot_link,{}",
                t_ns.div_euclid(1_000_000_000),
                t_ns.rem_euclid(1_000_000_000),
                r.in_contact as u8
            );
            for v in [r.local, r.world] {
                match v {
                    Some(v) => want += &format!(",{},{},{}", f9(v.x), f9(v.y), f9(v.z)),
                    None => want += ",nan,nan,nan",
                }
            }
            want += &format!(",224,{}", flag.name());
            match r.alternative {
                Some((a, p)) => {
                    want += &format!(
                        ",{},{},{},{},{}\n",
                        f9(r.probability),
                        f9(a.x),
                        f9(a.y),
                        f9(a.z),
                        f9(p)
                    )
                }
                None => want += ",nan,nan,nan,nan,nan\n",
            }
            assert_eq!(String::from_utf8(got).unwrap(), want);
        }
    }
}
