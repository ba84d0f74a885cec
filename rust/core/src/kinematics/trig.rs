//! `sin`/`cos` of one angle together and `atan2`, for the kinematics' hot loops (the library
//! calls dominate an IK solve otherwise), one at a time or `N` in lanes the compiler
//! vectorises. Accurate to a few ulp, so FK checks at 1e-9 are unaffected.
//!
//! `sin_cos` reduction: `x = k·π/2 + r` with `|r| ≤ π/4`, π/2 split into three parts (33, 33 and 53
//! significant bits) so `k·P1` and `k·P2` are exact for `|k| < 2^20`; then Taylor series in
//! `r` (through `r^15` for sin, `r^16` for cos; truncation below 5e-17 on `|r| ≤ π/4`).
//!
//! `atan2`: reduction to `t = min/max ∈ [0, 1]`, then `u = (t−1)/(t+1)` above 0.66, and a
//! degree-4/5 rational approximation of `atan u` on `|u| ≤ 0.66` (the classic Cephes
//! coefficients).

use std::f64::consts::{FRAC_2_PI, FRAC_PI_2, FRAC_PI_4, PI};

/// `atan2(y, x)` in (−π, π], as the standard library's (0 for `(0, 0)`): one lane of
/// [`atan2_lanes`].
#[inline]
pub fn atan2(y: f64, x: f64) -> f64 {
    atan2_lanes([y], [x])[0]
}

/// Adding 1.5·2⁵² to a double below 2⁵¹ in magnitude rounds it to an integer (ties to even),
/// left in the low mantissa bits.
const ROUNDING_MAGIC: f64 = 6_755_399_441_055_744.0;

const P1: f64 = 1.570_796_326_734_125_6;
const P2: f64 = 6.077_100_506_303_966e-11;
const P3: f64 = 2.022_266_248_795_950_6e-21;

/// Beyond this |x| (rad) the standard library's functions are used.
const FAST_RANGE: f64 = 1e5;

// 1/n! with alternating signs.
const S: [f64; 7] = [
    -1.0 / 6.0,
    1.0 / 120.0,
    -1.0 / 5040.0,
    1.0 / 362_880.0,
    -1.0 / 39_916_800.0,
    1.0 / 6_227_020_800.0,
    -1.0 / 1_307_674_368_000.0,
];
const C: [f64; 8] = [
    -1.0 / 2.0,
    1.0 / 24.0,
    -1.0 / 720.0,
    1.0 / 40_320.0,
    -1.0 / 3_628_800.0,
    1.0 / 479_001_600.0,
    -1.0 / 87_178_291_200.0,
    1.0 / 20_922_789_888_000.0,
];

/// Nearest integer of a finite `v` with |v| < 2^62, by truncating casts: `f64::round` is a
/// library call on baseline x86-64 (no SSE4.1).
#[inline]
pub fn round_to_int(v: f64) -> i64 {
    if v >= 0.0 {
        (v + 0.5) as i64
    } else {
        (v - 0.5) as i64
    }
}

/// `v` rounded to the nearest integer (ties to even), without a branch on its sign (see
/// [`ROUNDING_MAGIC`]). Values beyond 2⁵¹ are integers already.
#[inline(always)]
pub fn round_nearest(v: f64) -> f64 {
    if v.abs() < 2_251_799_813_685_248.0 {
        (v + ROUNDING_MAGIC) - ROUNDING_MAGIC
    } else {
        v
    }
}

/// `(sin r, cos r)` of `r = x − k·π/2` (`k` the integer nearest `x·2/π`, so `|r| ≤ π/4`).
#[inline(always)]
fn reduced_sin_cos(x: f64, k: f64) -> (f64, f64) {
    let r = ((x - k * P1) - k * P2) - k * P3;
    let r2 = r * r;
    let mut ps = S[6];
    for &c in S[..6].iter().rev() {
        ps = ps * r2 + c;
    }
    let mut pc = C[7];
    for &c in C[..7].iter().rev() {
        pc = pc * r2 + c;
    }
    (r + r * r2 * ps, 1.0 + r2 * pc)
}

/// `(sin x, cos x)`.
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    if x.abs() >= FAST_RANGE || x.is_nan() {
        return x.sin_cos();
    }
    let ki = round_to_int(x * FRAC_2_PI);
    let (s, c) = reduced_sin_cos(x, ki as f64);
    match ki & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

/// `atan2` of `N` pairs at once, branch-free so the compiler vectorises it (see the module
/// notes). Non-finite inputs go to the standard library.
#[inline(always)]
pub fn atan2_lanes<const N: usize>(y: [f64; N], x: [f64; N]) -> [f64; N] {
    let mut out = [0.0; N];
    let mut special = false;
    for i in 0..N {
        let (ay, ax) = (y[i].abs(), x[i].abs());
        special |= !(ay.is_finite() && ax.is_finite());
        let swap = ay > ax;
        let (num, den) = if swap { (ax, ay) } else { (ay, ax) };
        let t = if den > 0.0 { num / den } else { 0.0 };
        let big = t > 0.66;
        let u = if big { (t - 1.0) / (t + 1.0) } else { t };
        let z = u * u;
        let p = (((ATAN_P[0] * z + ATAN_P[1]) * z + ATAN_P[2]) * z + ATAN_P[3]) * z + ATAN_P[4];
        let q =
            ((((z + ATAN_Q[0]) * z + ATAN_Q[1]) * z + ATAN_Q[2]) * z + ATAN_Q[3]) * z + ATAN_Q[4];
        let mut a = u + u * z * p / q;
        a += if big { FRAC_PI_4 + 0.5 * PI_TAIL } else { 0.0 };
        a = if swap {
            FRAC_PI_2 + 0.5 * PI_TAIL - a
        } else {
            a
        };
        a = if x[i].is_sign_negative() {
            PI + PI_TAIL - a
        } else {
            a
        };
        out[i] = if y[i].is_sign_negative() { -a } else { a };
    }
    if special {
        for i in 0..N {
            if !(y[i].is_finite() && x[i].is_finite()) {
                out[i] = y[i].atan2(x[i]);
            }
        }
    }
    out
}

/// π − `PI` (the part of π a double misses), added where a multiple of π/4 is.
const PI_TAIL: f64 = 1.224_646_799_147_353_2e-16;

/// `atan u = u + u·z·P(z)/Q(z)`, `z = u²`, on `|u| ≤ 0.66` (Q monic).
const ATAN_P: [f64; 5] = [
    -8.750_608_600_031_904e-1,
    -1.615_753_718_733_365e1,
    -7.500_855_792_314_705e1,
    -1.228_866_684_490_136_2e2,
    -6.485_021_904_942_025e1,
];
const ATAN_Q: [f64; 5] = [
    2.485_846_490_142_306_3e1,
    1.650_270_098_316_988_5e2,
    4.328_810_604_912_903e2,
    4.853_903_996_359_137e2,
    1.945_506_571_482_614e2,
];

/// `(sin, cos)` of `N` angles at once, branch-free (the same reduction and series as
/// [`sin_cos`]; the quadrant by integer bits instead of a match). `|x| ≥ 1e5` and NaN go to
/// the standard library.
#[inline(always)]
pub fn sin_cos_lanes<const N: usize>(x: [f64; N]) -> ([f64; N], [f64; N]) {
    let (mut sin, mut cos) = ([0.0; N], [0.0; N]);
    let mut special = false;
    for i in 0..N {
        special |= x[i].is_nan() || x[i].abs() >= FAST_RANGE;
        let shifted = x[i] * FRAC_2_PI + ROUNDING_MAGIC;
        let k = shifted - ROUNDING_MAGIC;
        let quadrant = shifted.to_bits();
        let (s, c) = reduced_sin_cos(x[i], k);
        // Odd quadrants swap sin and cos; quadrants 2, 3 negate sin; 1, 2 negate cos.
        let odd = 0u64.wrapping_sub(quadrant & 1);
        let (sb, cb) = (s.to_bits(), c.to_bits());
        let sin_bits = (sb & !odd) | (cb & odd);
        let cos_bits = (cb & !odd) | (sb & odd);
        sin[i] = f64::from_bits(sin_bits ^ ((quadrant & 2) << 62));
        cos[i] = f64::from_bits(cos_bits ^ ((quadrant.wrapping_add(1) & 2) << 62));
    }
    if special {
        for i in 0..N {
            if x[i].is_nan() || x[i].abs() >= FAST_RANGE {
                (sin[i], cos[i]) = x[i].sin_cos();
            }
        }
    }
    (sin, cos)
}

#[cfg(test)]
mod tests {
    use super::{atan2, atan2_lanes, sin_cos, sin_cos_lanes};

    #[test]
    fn lane_versions_match_the_standard_library() {
        let (mut worst_sc, mut worst_at): (f64, f64) = (0.0, 0.0);
        let n = 100_000;
        for i in 0..n {
            let x: [f64; 4] =
                std::array::from_fn(|k| -40.0 + 80.0 * (4 * i + k) as f64 / (4 * n) as f64);
            let (s, c) = sin_cos_lanes(x);
            for k in 0..4 {
                worst_sc = worst_sc
                    .max((s[k] - x[k].sin()).abs())
                    .max((c[k] - x[k].cos()).abs());
            }
            let a: [f64; 4] =
                std::array::from_fn(|k| -3.2 + 6.4 * (4 * i + k) as f64 / (4 * n) as f64);
            for r in [1e-9, 0.3, 1.0, 7e3] {
                let (y, x) = (a.map(|a| r * a.sin()), a.map(|a| r * a.cos()));
                let got = atan2_lanes(y, x);
                for k in 0..4 {
                    worst_at = worst_at.max((got[k] - y[k].atan2(x[k])).abs());
                }
            }
        }
        assert!(worst_sc < 4e-16, "sin_cos {worst_sc:e}");
        assert!(worst_at < 5e-16, "atan2 {worst_at:e}");
        let special = [
            0.0,
            -0.0,
            2e5,
            -3e6,
            f64::NAN,
            f64::INFINITY,
            1e-300,
            -1e-300,
        ];
        let (s, c) = sin_cos_lanes(special);
        for k in 0..8 {
            let (es, ec) = special[k].sin_cos();
            assert!(
                s[k] == es || (s[k] - es).abs() < 4e-16 || (s[k].is_nan() && es.is_nan()),
                "{}",
                special[k]
            );
            assert!(
                c[k] == ec || (c[k] - ec).abs() < 4e-16 || (c[k].is_nan() && ec.is_nan()),
                "{}",
                special[k]
            );
        }
        let ys = [0.0, 0.0, -0.0, 1.0, -1.0, 0.0, f64::NAN, f64::INFINITY];
        let xs = [0.0, -1.0, -1.0, 0.0, 0.0, -0.0, 1.0, f64::INFINITY];
        let got = atan2_lanes(ys, xs);
        for k in 0..8 {
            let e = ys[k].atan2(xs[k]);
            assert!(
                got[k] == e || (got[k].is_nan() && e.is_nan()),
                "({}, {}): {} vs {e}",
                ys[k],
                xs[k],
                got[k]
            );
        }
    }

    #[test]
    fn matches_the_standard_library() {
        let mut worst: f64 = 0.0;
        let n = 200_000;
        for i in 0..=n {
            let x = -40.0 + 80.0 * i as f64 / n as f64;
            let (s, c) = sin_cos(x);
            worst = worst.max((s - x.sin()).abs()).max((c - x.cos()).abs());
        }
        assert!(worst < 4e-16, "{worst:e}");
        for x in [0.0, -0.0, 1e-300, std::f64::consts::FRAC_PI_4, 2e5, -3e6] {
            let (s, c) = sin_cos(x);
            assert!(
                (s - x.sin()).abs() < 4e-16 && (c - x.cos()).abs() < 4e-16,
                "{x}"
            );
        }
        assert!(sin_cos(f64::NAN).0.is_nan());
    }

    #[test]
    fn atan2_matches_the_standard_library() {
        let mut worst: f64 = 0.0;
        let n = 100_000;
        for i in 0..n {
            let a = -3.2 + 6.4 * i as f64 / n as f64;
            for r in [1e-9, 0.3, 1.0, 7e3] {
                let (y, x) = (r * a.sin(), r * a.cos());
                worst = worst.max((atan2(y, x) - y.atan2(x)).abs());
            }
        }
        assert!(worst < 5e-16, "{worst:e}");
        for (y, x) in [
            (0.0, 0.0),
            (0.0, -1.0),
            (-0.0, -1.0),
            (1.0, 0.0),
            (-1.0, 0.0),
            (0.0, 1.0),
            (1e-300, 1.0),
        ] {
            assert_eq!(atan2(y, x), f64::atan2(y, x), "({y}, {x})");
        }
        assert!(atan2(f64::NAN, 1.0).is_nan());
    }
}
