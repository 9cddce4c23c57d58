//! Scalar kernels shared by the hot loops, written to vectorize and to give
//! the same bits on every build.

/// `exp(x)` for `x <= 0`, within 3e-16 relative of the true value, as
/// plain arithmetic that vectorizes (the libm call does not), and 0 below
/// -708 (where `exp` nears the smallest normal number). Cody-Waite range
/// reduction `x = k ln 2 + r`, `|r| <= ln 2 / 2`, with `k` rounded through
/// the `1.5 * 2^52` shifter (whose low bits then hold `k`), the Taylor
/// polynomial of degree 13 for `e^r`, and `2^k` built from its bits. No
/// fused multiply-add, so every build gives the same bits.
#[inline(always)]
pub(crate) fn exp_neg(x: f64) -> f64 {
    const SHIFT: f64 = 6_755_399_441_055_744.0;
    // ln 2 split as in fdlibm: the high part has 32 trailing zero bits,
    // so `k * LN2_HI` is exact for the `k` here.
    const LN2_HI: f64 = f64::from_bits(0x3FE6_2E42_FEE0_0000);
    const LN2_LO: f64 = f64::from_bits(0x3DEA_39EF_3579_3C76);
    let xc = x.max(-708.0);
    let t = xc * std::f64::consts::LOG2_E + SHIFT;
    let kf = t - SHIFT;
    let k = (t.to_bits() as i64).wrapping_sub(SHIFT.to_bits() as i64);
    let r = (xc - kf * LN2_HI) - kf * LN2_LO;
    // 1/13!, ..., 1/2!, then 1 + r (1 + r (1/2 + ...)).
    const C: [f64; 12] = [
        1.0 / 6_227_020_800.0,
        1.0 / 479_001_600.0,
        1.0 / 39_916_800.0,
        1.0 / 3_628_800.0,
        1.0 / 362_880.0,
        1.0 / 40_320.0,
        1.0 / 5_040.0,
        1.0 / 720.0,
        1.0 / 120.0,
        1.0 / 24.0,
        1.0 / 6.0,
        0.5,
    ];
    let mut p = C[0];
    for c in &C[1..] {
        p = p * r + c;
    }
    let p = (p * r + 1.0) * r + 1.0;
    let scale = f64::from_bits((k.wrapping_add(1023) as u64) << 52);
    if x < -708.0 { 0.0 } else { p * scale }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    #[test]
    fn exp_neg_is_exp() {
        let mut r = SplitMix64::new(9);
        let mut worst = 0.0f64;
        for k in 0..200_000 {
            // Uniform in [-708, 0], and near 0 and the halfway points of
            // the range reduction.
            let x = match k % 3 {
                0 => -708.0 * r.uniform(),
                1 => -1e-3 * r.uniform(),
                _ => -(0.5 + (k % 1000) as f64) * std::f64::consts::LN_2 + 1e-12 * r.uniform(),
            };
            let (got, want) = (exp_neg(x), x.exp());
            worst = worst.max((got - want).abs() / want);
        }
        assert!(worst < 4e-16, "worst relative error {worst:e}");
        assert_eq!(exp_neg(0.0), 1.0);
        assert_eq!(exp_neg(-708.5), 0.0);
        assert_eq!(exp_neg(-1e300), 0.0);
        assert!(exp_neg(-708.0) > 0.0);
    }
}
