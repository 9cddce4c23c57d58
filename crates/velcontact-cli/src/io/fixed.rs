//! Fast fixed-point decimal formatting for the CSV: the same text as
//! `format!("{:.9}", v)` (exact rounding of the binary value, ties to
//! even), without the general formatter's machinery, which was a third of
//! the serial work per step; except that a value that rounds to zero is
//! written without a sign: `-0.000000000` would read as another number to
//! a diff and to a person, for a coordinate that is 1e-19 one way or the
//! other of zero.

/// A small output buffer on the stack (a CSV row is well under its size).
pub struct Line {
    buf: [u8; 512],
    len: usize,
}

impl Default for Line {
    fn default() -> Self {
        Self {
            buf: [0; 512],
            len: 0,
        }
    }
}

impl Line {
    /// The text so far.
    pub fn as_bytes(&self) -> &[u8] {
        &self.buf[..self.len]
    }

    /// Appends bytes; a row that would overflow the buffer is cut (rows
    /// are bounded: numbers, a link name of at most 256 bytes, a flag).
    pub fn push(&mut self, b: &[u8]) {
        let n = b.len().min(self.buf.len() - self.len);
        self.buf[self.len..self.len + n].copy_from_slice(&b[..n]);
        self.len += n;
    }

    /// Appends `v` in decimal.
    pub fn push_u64(&mut self, mut v: u64) {
        let mut d = [0u8; 20];
        let mut i = d.len();
        loop {
            i -= 1;
            d[i] = b'0' + (v % 10) as u8;
            v /= 10;
            if v == 0 {
                break;
            }
        }
        self.push(&d[i..]);
    }

    /// Appends `v` zero-padded to nine digits (`v < 10^9`).
    pub fn push_9(&mut self, mut v: u64) {
        let mut d = [b'0'; 9];
        for k in (0..9).rev() {
            d[k] = b'0' + (v % 10) as u8;
            v /= 10;
        }
        self.push(&d);
    }

    /// Appends a stamp in ns as seconds with nine decimals (`-` before
    /// stamps before the epoch).
    pub fn push_stamp(&mut self, t_ns: i64) {
        let secs = t_ns.div_euclid(1_000_000_000);
        if secs < 0 {
            self.push(b"-");
        }
        self.push_u64(secs.unsigned_abs());
        self.push(b".");
        self.push_9(t_ns.rem_euclid(1_000_000_000) as u64);
    }

    /// Appends a CSV field: a comma, then `v` as [`Line::push_f64_9`]
    /// writes it, or `nan` for a value that is not finite.
    pub fn push_field(&mut self, v: f64) {
        self.push(b",");
        if v.is_finite() {
            self.push_f64_9(v);
        } else {
            self.push(b"nan");
        }
    }

    /// Appends `v` as `format!("{:.9}", v)` would, a value that rounds to
    /// zero without its sign.
    pub fn push_f64_9(&mut self, v: f64) {
        match fixed9(v) {
            Some((neg, q)) => {
                if neg && q != 0 {
                    self.push(b"-");
                }
                self.push_u64(q / 1_000_000_000);
                self.push(b".");
                self.push_9(q % 1_000_000_000);
            }
            None => {
                let s = format!("{v:.9}");
                self.push(s.as_bytes());
            }
        }
    }
}

/// `|v| * 10^9` rounded exactly (ties to even), with the sign bit; `None`
/// for values the fast path does not cover (non-finite, `|v| >= 2^30`).
fn fixed9(v: f64) -> Option<(bool, u64)> {
    if !v.is_finite() || v.abs() >= (1u64 << 30) as f64 {
        return None;
    }
    let bits = v.to_bits();
    let neg = bits >> 63 == 1;
    let exp = ((bits >> 52) & 0x7ff) as i64;
    let frac = bits & ((1u64 << 52) - 1);
    // |v| = m 2^e exactly.
    let (m, e) = if exp == 0 {
        (frac, -1074)
    } else {
        (frac | (1u64 << 52), exp - 1075)
    };
    if m == 0 {
        return Some((neg, 0));
    }
    // |v| < 2^30, so e < 0 here; below 2^-75 the value rounds to 0.
    let shift = -e;
    if shift >= 127 {
        return Some((neg, 0));
    }
    let num = m as u128 * 1_000_000_000u128;
    let q = num >> shift;
    let rem = num & ((1u128 << shift) - 1);
    let half = 1u128 << (shift - 1);
    let q = if rem > half || (rem == half && q & 1 == 1) {
        q + 1
    } else {
        q
    };
    Some((neg, q as u64))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fast(v: f64) -> String {
        let mut l = Line::default();
        l.push_f64_9(v);
        String::from_utf8(l.as_bytes().to_vec()).unwrap()
    }

    #[test]
    fn matches_the_standard_formatter() {
        let mut x = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        let mut cases = vec![
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.5e-9,
            -0.5e-9,
            1e-9,
            4.9999999e-10,
            5.0000001e-10,
            0.1,
            0.2,
            0.3,
            123456.789,
            f64::MIN_POSITIVE,
            5e-324,
            -5e-324,
            (1u64 << 30) as f64 - 0.5,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            1e300,
        ];
        // Exact ties at the ninth decimal: k / 1024 for odd k.
        for k in (1..4000).step_by(2) {
            cases.push(k as f64 / 1024.0);
            cases.push(-(k as f64) / 1024.0);
        }
        for _ in 0..200_000 {
            let r = next();
            // Random bit patterns, and values of link-sized magnitude.
            cases.push(f64::from_bits(r));
            let u = (r >> 11) as f64 / (1u64 << 53) as f64;
            cases.push((u - 0.5) * 2.0 * 10f64.powi((r % 12) as i32 - 9));
        }
        for v in cases {
            let std = format!("{v:.9}");
            // The one difference: no sign on a value that rounds to zero.
            let want = if std == "-0.000000000" {
                "0.000000000".to_string()
            } else {
                std
            };
            assert_eq!(fast(v), want, "{v:e} ({:#x})", v.to_bits());
        }
    }

    #[test]
    fn integers() {
        let mut l = Line::default();
        l.push_u64(0);
        l.push(b",");
        l.push_u64(u64::MAX);
        l.push(b",");
        l.push_9(1234);
        assert_eq!(l.as_bytes(), b"0,18446744073709551615,000001234");
    }
}
