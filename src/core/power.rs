//! Powers `m^a` of a positive base with an exponent fixed per scenario, eight at a time, in
//! plain IEEE-754 double arithmetic: no libm call, no fused multiply-add, no table. Every lane
//! is the same sequence of correctly rounded additions, multiplications and divisions, so the
//! result is the same bits on every machine whether the eight lanes run as AVX2 vectors, as
//! SSE2 pairs or one by one, which a libm `pow` does not promise (glibc picks an FMA or an SSE2
//! variant at run time). The multirate integration's observer evaluates its fractional powers
//! here: 240 per follower and sample (`docs/integration.md`).
//!
//! Method: `m = 2^e x` with `x` in [√½, √2) by integer arithmetic on the bits;
//! `ln x = 2 atanh s`, `s = (x − 1)/(x + 1)`, by its odd series to `s^21` (|s| ≤ 0.1716,
//! truncation below 1e-17); `y = a e + a log2 x` with `a e` exact (the exponent is split so
//! `a_hi e` has at most 53 bits); `2^y = 2^n e^(f ln 2)`, `n = round(y)`, by the Taylor
//! polynomial to degree 13 (|f ln 2| ≤ 0.35, truncation 4e-18); both polynomials by Estrin's
//! scheme. Bases that are subnormal, or results outside the normal range, take a scalar path
//! with exact rescaling. Measured error against glibc `pow` over 1e-300..1e300 and exponents
//! −0.2..2.9: at most 3 units in the last place (`tests` below).

/// `m ↦ m^a` for one exponent `a`, prepared once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixedPow {
    a: f64,
    /// `a` with its low 11 significand bits cleared: `a_hi · e` is exact for |e| ≤ 2047.
    a_hi: f64,
    a_lo: f64,
}

const TWO_52: f64 = 4_503_599_627_370_496.0;
/// The bits of √½: subtracting them splits a double into `2^e · x`, x in [√½, √2).
const SQRT_HALF_BITS: u64 = 0x3FE6_A09E_667F_3BCD;
/// 1024 in the exponent field: keeps the offset exponent `e + 1024` non-negative.
const EXP_OFFSET: u64 = 0x400 << 52;
/// 1.5·2^52: adding and subtracting it rounds to the nearest integer (ties to even).
const ROUND_SHIFT: f64 = 6_755_399_441_055_744.0;

impl FixedPow {
    /// The power with exponent `a` (finite).
    pub fn new(a: f64) -> FixedPow {
        let a_hi = f64::from_bits(a.to_bits() & 0xFFFF_FFFF_FFFF_F800);
        FixedPow {
            a,
            a_hi,
            a_lo: a - a_hi,
        }
    }

    /// The exponent.
    pub fn exponent(&self) -> f64 {
        self.a
    }

    /// `m^a` for finite `m > 0`; NaN for any other base.
    pub fn pow(&self, m: f64) -> f64 {
        let (r, ok) = self.lane(m);
        if ok { r } else { self.pow_rescaled(m) }
    }

    /// `[m_i^a]` for eight finite positive bases, bit for bit [`FixedPow::pow`] of each.
    #[inline(always)]
    pub fn pow8(&self, m: &[f64; 8]) -> [f64; 8] {
        let (mut out, all_ok) = self.lanes_dispatched(m);
        if !all_ok {
            for (o, &mi) in out.iter_mut().zip(m) {
                *o = self.pow(mi);
            }
        }
        out
    }

    #[inline(always)]
    fn lanes_dispatched(&self, m: &[f64; 8]) -> ([f64; 8], bool) {
        #[cfg(target_arch = "x86_64")]
        {
            if crate::core::wide::available() {
                // SAFETY: the CPU has AVX2 (checked just above).
                return unsafe { self.lanes_avx2(m) };
            }
        }
        self.lanes(m)
    }

    /// [`FixedPow::lanes`] compiled for AVX2: the same operations four lanes wide (no FMA:
    /// contraction is never done without being asked for, so the bits do not change).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn lanes_avx2(&self, m: &[f64; 8]) -> ([f64; 8], bool) {
        self.lanes(m)
    }

    /// Eight lanes of [`FixedPow::lane`], written branch-free so that they vectorise.
    #[inline(always)]
    fn lanes(&self, m: &[f64; 8]) -> ([f64; 8], bool) {
        let mut out = [0.0; 8];
        let mut ok = [false; 8];
        for i in 0..8 {
            (out[i], ok[i]) = self.lane(m[i]);
        }
        (out, ok.iter().all(|&v| v))
    }

    /// The vector path of one base, and whether it applies (a normal base and a normal result).
    #[inline(always)]
    fn lane(&self, m: f64) -> (f64, bool) {
        let bits = m.to_bits();
        // k = e + 1024 with m = 2^e x, x in [√½, √2): integer arithmetic on the bits.
        let k = bits.wrapping_add(EXP_OFFSET).wrapping_sub(SQRT_HALF_BITS) >> 52;
        let x = f64::from_bits(bits.wrapping_sub(k << 52).wrapping_add(EXP_OFFSET));
        let ef = f64::from_bits(0x4330_0000_0000_0000 | (k & 0xFFF)) - (TWO_52 + 1024.0);
        let ln_x = ln_reduced(x);
        let t = self.a_hi * ef;
        let rest = self.a_lo * ef + self.a * (ln_x * std::f64::consts::LOG2_E);
        let y = t + rest;
        let shifted = y + ROUND_SHIFT;
        let n = shifted - ROUND_SHIFT;
        // t − n is exact: both are multiples of ulp(a_hi) well inside 53 bits.
        let z = ((t - n) + rest) * std::f64::consts::LN_2;
        let q = exp_reduced(z);
        // 2^n from the integer in the low bits of `shifted`.
        let ni = shifted.to_bits().wrapping_sub(ROUND_SHIFT.to_bits());
        let scale = f64::from_bits(ni.wrapping_add(1023) << 52);
        let ok = (f64::MIN_POSITIVE..=f64::MAX).contains(&m) & (y > -1021.0) & (y < 1022.0);
        (q * scale, ok)
    }

    /// The scalar path: subnormal bases scaled into the normal range first, and `2^n` applied
    /// in two exact halves when it is itself outside the normal range.
    #[cold]
    fn pow_rescaled(&self, m: f64) -> f64 {
        if !(m > 0.0 && m <= f64::MAX) {
            return f64::NAN;
        }
        let (mm, e_adj) = if m < f64::MIN_POSITIVE {
            (m * TWO_52, -52.0)
        } else {
            (m, 0.0)
        };
        // mm = 2^e' x with the lane's split; m^a = 2^(a e_adj) mm^a, both exponents exact.
        let bits = mm.to_bits();
        let k = bits.wrapping_add(EXP_OFFSET).wrapping_sub(SQRT_HALF_BITS) >> 52;
        let x = f64::from_bits(bits.wrapping_sub(k << 52).wrapping_add(EXP_OFFSET));
        let ef = (k as f64 - 1024.0) + e_adj;
        let ln_x = ln_reduced(x);
        let t = self.a_hi * ef;
        let rest = self.a_lo * ef + self.a * (ln_x * std::f64::consts::LOG2_E);
        let y = (t + rest).clamp(-4000.0, 4000.0);
        let n = (y + ROUND_SHIFT) - ROUND_SHIFT;
        let z = ((t - n) + rest) * std::f64::consts::LN_2;
        let q = exp_reduced(z);
        let n = n as i64;
        let h = n / 2;
        let p1 = f64::from_bits(((h + 1023).clamp(1, 2046) as u64) << 52);
        let p2 = f64::from_bits(((n - h + 1023).clamp(1, 2046) as u64) << 52);
        q * p1 * p2
    }
}

/// `ln x` for x in [√½, √2): `2 atanh s`, `s = (x − 1)/(x + 1)` (x − 1 exact by Sterbenz), the
/// odd series to `s^21` in `w = s²` by Estrin's scheme.
#[inline(always)]
fn ln_reduced(x: f64) -> f64 {
    let s = (x - 1.0) / (x + 1.0);
    let w = s * s;
    let w2 = w * w;
    let w4 = w2 * w2;
    let p01 = 1.0 / 3.0 + w * (1.0 / 5.0);
    let p23 = 1.0 / 7.0 + w * (1.0 / 9.0);
    let p45 = 1.0 / 11.0 + w * (1.0 / 13.0);
    let p67 = 1.0 / 15.0 + w * (1.0 / 17.0);
    let p89 = 1.0 / 19.0 + w * (1.0 / 21.0);
    let p = (p01 + w2 * p23) + w4 * ((p45 + w2 * p67) + w4 * p89);
    let two_s = s + s;
    two_s + two_s * w * p
}

/// `e^z` for |z| ≤ 0.35: the Taylor polynomial to degree 13 by Estrin's scheme.
#[inline(always)]
fn exp_reduced(z: f64) -> f64 {
    let z2 = z * z;
    let z4 = z2 * z2;
    let z8 = z4 * z4;
    let q01 = 1.0 + z;
    let q23 = 1.0 / 2.0 + z * (1.0 / 6.0);
    let q45 = 1.0 / 24.0 + z * (1.0 / 120.0);
    let q67 = 1.0 / 720.0 + z * (1.0 / 5040.0);
    let q89 = 1.0 / 40320.0 + z * (1.0 / 362_880.0);
    let q1011 = 1.0 / 3_628_800.0 + z * (1.0 / 39_916_800.0);
    let q1213 = 1.0 / 479_001_600.0 + z * (1.0 / 6_227_020_800.0);
    ((q01 + z2 * q23) + z4 * (q45 + z2 * q67)) + z8 * ((q89 + z2 * q1011) + z4 * q1213)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ulps(a: f64, b: f64) -> u64 {
        (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs()
    }

    /// Error against glibc `pow` over a log-spaced sweep of bases and the exponents the
    /// observer uses (a1, 2a1−1, 3a1−2 of both presets, and b1 likewise).
    #[test]
    fn within_three_ulps_of_libm() {
        let exps = [
            -0.2, 0.05, 0.1, 0.2, 0.6, 0.7, 0.8, 0.9, 1.1, 1.2, 1.3, 1.4, 1.8, 2.2, 2.9,
        ];
        let mut worst = 0;
        for &a in &exps {
            let p = FixedPow::new(a);
            let mut m = 1e-300f64;
            while m < 1e300 {
                for k in [
                    1.0,
                    1.000_000_1,
                    1.37,
                    std::f64::consts::SQRT_2,
                    std::f64::consts::SQRT_2 * 1.000_000_1,
                    1.9999,
                ] {
                    let b = m * k;
                    let want = b.powf(a);
                    let got = p.pow(b);
                    let u = ulps(got, want);
                    assert!(u <= 3, "{b:e}^{a}: {got:e} vs {want:e} ({u} ulp)");
                    worst = worst.max(u);
                }
                m *= 3.3;
            }
        }
        assert!(worst >= 1, "the sweep should see some rounding difference");
    }

    /// Eight lanes at once are the scalar results bit for bit (on this machine's widest path),
    /// including lanes that take the rescaled path.
    #[test]
    fn eight_lanes_are_eight_scalars() {
        let p = FixedPow::new(0.7);
        let mut m = [0.0; 8];
        let mut seed = 0x9E37_79B9_7F4A_7C15u64;
        for round in 0..2000 {
            for v in m.iter_mut() {
                seed ^= seed << 13;
                seed ^= seed >> 7;
                seed ^= seed << 17;
                // Positive finite doubles of every magnitude, subnormals included.
                *v = f64::from_bits(seed % 0x7FEF_FFFF_FFFF_FFFF + 1);
            }
            if round % 3 == 0 {
                m[5] = 1e-320;
            }
            let got = p.pow8(&m);
            for i in 0..8 {
                assert_eq!(got[i].to_bits(), p.pow(m[i]).to_bits(), "{:e}", m[i]);
            }
        }
    }

    #[test]
    fn exact_cases_subnormals_and_the_range_edges() {
        let p = FixedPow::new(0.5);
        assert_eq!(p.pow(4.0), 2.0);
        assert_eq!(p.pow(1.0), 1.0);
        assert!(ulps(FixedPow::new(2.0).pow(3.0), 9.0) <= 1);
        for (a, m) in [(0.9, 5e-324), (1.1, 1e-310), (0.9, f64::MAX), (2.9, 1e-200)] {
            let want = f64::powf(m, a);
            assert!(ulps(FixedPow::new(a).pow(m), want) <= 3, "{m:e}^{a}");
        }
        assert!(FixedPow::new(0.9).pow(0.0).is_nan());
        assert!(FixedPow::new(0.9).pow(-1.0).is_nan());
    }

    /// Large |a e|: the exact split keeps the relative error at a few ulp, not |a e| ulp.
    #[test]
    fn negative_exponents_on_tiny_bases() {
        let p = FixedPow::new(-0.2);
        for m in [1e-6, 1e-100, 1e-300] {
            assert!(ulps(p.pow(m), m.powf(-0.2)) <= 3, "{m}");
        }
    }
}
