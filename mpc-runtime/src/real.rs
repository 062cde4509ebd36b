//! The scalar type shared by the generated code and the runtime.
//!
//! `f64` is the host default; `f32` is what a Cortex-M4F computes in hardware. The elementary
//! functions come from `libm`, so both builds are `no_std`.

use core::fmt::Debug;
use core::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign};

/// A real scalar: the arithmetic and elementary functions that generated code and solvers use.
pub trait Real:
    Copy
    + Debug
    + Default
    + PartialOrd
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + DivAssign
    + 'static
{
    /// Zero.
    const ZERO: Self;
    /// One.
    const ONE: Self;
    /// Machine epsilon of the type.
    const EPSILON: Self;
    /// Positive infinity (an absent bound).
    const INFINITY: Self;
    /// Converts an `f64` constant (rounding for `f32`).
    fn lit(value: f64) -> Self;
    /// Converts to `f64`.
    fn to_f64(self) -> f64;
    /// Sine.
    fn sin(self) -> Self;
    /// Cosine.
    fn cos(self) -> Self;
    /// Sine and cosine of the same argument, computed together.
    fn sin_cos(self) -> (Self, Self);
    /// Arc tangent.
    fn atan(self) -> Self;
    /// Four-quadrant arc tangent of `self / x`.
    fn atan2(self, x: Self) -> Self;
    /// Hyperbolic tangent.
    fn tanh(self) -> Self;
    /// Square root.
    fn sqrt(self) -> Self;
    /// Natural exponential.
    fn exp(self) -> Self;
    /// Absolute value.
    fn abs(self) -> Self;
    /// Integer power.
    fn powi(self, n: i32) -> Self;
    /// Floor.
    fn floor(self) -> Self;
    /// True when neither NaN nor infinite.
    fn is_finite(self) -> bool;
    /// The larger of two values (NaN-ignoring, like `f64::max`).
    fn max(self, other: Self) -> Self;
    /// The smaller of two values (NaN-ignoring, like `f64::min`).
    fn min(self, other: Self) -> Self;
    /// Clamps into `[lo, hi]`.
    #[inline(always)]
    fn clamp(self, lo: Self, hi: Self) -> Self {
        self.max(lo).min(hi)
    }
}

macro_rules! impl_real {
    ($t:ty, $sin:path, $cos:path, $sincos:path, $atan:path, $atan2:path, $tanh:path,
     $sqrt:path, $exp:path, $fabs:path, $floor:path) => {
        impl Real for $t {
            const ZERO: Self = 0.0;
            const ONE: Self = 1.0;
            const EPSILON: Self = <$t>::EPSILON;
            const INFINITY: Self = <$t>::INFINITY;
            #[inline(always)]
            fn lit(value: f64) -> Self {
                value as $t
            }
            #[inline(always)]
            fn to_f64(self) -> f64 {
                self as f64
            }
            #[inline(always)]
            fn sin(self) -> Self {
                $sin(self)
            }
            #[inline(always)]
            fn cos(self) -> Self {
                $cos(self)
            }
            #[inline(always)]
            fn sin_cos(self) -> (Self, Self) {
                $sincos(self)
            }
            #[inline(always)]
            fn atan(self) -> Self {
                $atan(self)
            }
            #[inline(always)]
            fn atan2(self, x: Self) -> Self {
                $atan2(self, x)
            }
            #[inline(always)]
            fn tanh(self) -> Self {
                $tanh(self)
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                $sqrt(self)
            }
            #[inline(always)]
            fn exp(self) -> Self {
                $exp(self)
            }
            #[inline(always)]
            fn abs(self) -> Self {
                $fabs(self)
            }
            #[inline(always)]
            fn powi(self, n: i32) -> Self {
                let mut base = if n < 0 { 1.0 / self } else { self };
                let mut k = n.unsigned_abs();
                let mut acc: $t = 1.0;
                while k > 0 {
                    if k & 1 == 1 {
                        acc *= base;
                    }
                    base *= base;
                    k >>= 1;
                }
                acc
            }
            #[inline(always)]
            fn floor(self) -> Self {
                $floor(self)
            }
            #[inline(always)]
            fn is_finite(self) -> bool {
                <$t>::is_finite(self)
            }
            #[inline(always)]
            fn max(self, other: Self) -> Self {
                <$t>::max(self, other)
            }
            #[inline(always)]
            fn min(self, other: Self) -> Self {
                <$t>::min(self, other)
            }
        }
    };
}

impl_real!(
    f64,
    libm::sin,
    libm::cos,
    libm::sincos,
    libm::atan,
    libm::atan2,
    libm::tanh,
    libm::sqrt,
    libm::exp,
    libm::fabs,
    libm::floor
);
impl_real!(
    f32,
    f32_math::sin,
    f32_math::cos,
    f32_math::sin_cos,
    f32_math::atan,
    libm::atan2f,
    libm::tanhf,
    f32_math::sqrt,
    libm::expf,
    libm::fabsf,
    libm::floorf
);

/// `f32` sine, cosine and square root computed in `f32` only.
///
/// `libm`'s `sinf`/`cosf`/`sincosf` evaluate their kernels in `f64`, which a Cortex-M4F (single
/// precision FPU) emulates in software: about 2 000 instructions per call instead of about 40
/// here, and the RK4 sensitivity of the double pendulum makes 8 such calls. Arguments beyond
/// `REDUCTION_LIMIT` are reduced exactly in integers (`reduce_large`), not by `libm` (whose
/// `sincosf`, 7.2 KB of code with the `f64` routines it pulls in, was the firmware's only use). `libm::sqrtf` is a
/// bitwise software loop; with the hard-float ABI the FPU's `vsqrt.f32` is used instead.
mod f32_math {
    /// `2 / pi`.
    const FRAC_2_PI: f32 = core::f32::consts::FRAC_2_PI;
    /// `pi / 2`.
    const FRAC_PI_2: f32 = core::f32::consts::FRAC_PI_2;
    /// `pi / 2 = PIO2_1 + PIO2_2 + PIO2_3` (Cody-Waite): `PIO2_1` has 8 significant bits and
    /// `PIO2_2` 10, so `k * PIO2_1` and `k * PIO2_2` are exact for `|k| < 2^14`.
    const PIO2_1: f32 = 1.570_312_5;
    const PIO2_2: f32 = 4.837_513e-4;
    const PIO2_3: f32 = 7.549_79e-8;
    /// Beyond this magnitude (`|k| > 5216`) the reduction is [`reduce_large`]'s.
    const REDUCTION_LIMIT: f32 = 8192.0;
    /// The bits of `2 / pi` after the binary point, 24 to a word, as far as the largest `f32`
    /// needs ([`reduce_large`]: bit `e + 95` for `|x| = m 2^e`, `e <= 104`).
    const TWO_OVER_PI: [u32; 9] = [
        0xA2_F983, 0x6E_4E44, 0x15_29FC, 0x27_57D1, 0xF5_34DD, 0xC0_DB62, 0x95_993C, 0x43_9041,
        0xFE_5163,
    ];
    /// Bits of a [`TWO_OVER_PI`] word.
    const WORD_BITS: i32 = 24;
    /// Bits of `2 / pi` multiplied with the mantissa: the product's fraction keeps at least
    /// `WINDOW_BITS - 2` bits, its error below `2^-70` of a quarter turn.
    const WINDOW_BITS: i32 = 96;
    /// `2^-64`.
    const TWO_POW_MINUS_64: f32 = 5.421_011e-20;
    /// Taylor coefficients `(-1)^n / (2n + 1)!`, n = 1..4: truncation below `2e-9` on
    /// `|r| <= pi / 4`.
    const S: [f32; 4] = [-1.0 / 6.0, 1.0 / 120.0, -1.0 / 5_040.0, 1.0 / 362_880.0];
    /// Taylor coefficients `(-1)^n / (2n)!`, n = 1..5: truncation below `2e-10`.
    const C: [f32; 5] = [
        -1.0 / 2.0,
        1.0 / 24.0,
        -1.0 / 720.0,
        1.0 / 40_320.0,
        -1.0 / 3_628_800.0,
    ];

    /// Sine and cosine of `r`, `|r| <= pi / 4` (plus rounding).
    #[inline(always)]
    fn kernel(r: f32) -> (f32, f32) {
        let z = r * r;
        let s = r + r * z * (S[0] + z * (S[1] + z * (S[2] + z * S[3])));
        let c = 1.0 + z * (C[0] + z * (C[1] + z * (C[2] + z * (C[3] + z * C[4]))));
        (s, c)
    }

    /// `x = k pi / 2 + r` for a finite `|x| > REDUCTION_LIMIT`: `(k mod 4, r)`, `|r| <= pi / 4`,
    /// by the exact product of the mantissa with the bits of `2 / pi` that matter
    /// (Payne-Hanek, in integers: no `f64`, which the FPU does not have).
    #[inline(always)]
    fn reduce_large(x: f32) -> (i32, f32) {
        // The fields of an f32.
        const MANTISSA_BITS: i32 = 23;
        const MANTISSA_MASK: u32 = (1 << MANTISSA_BITS) - 1;
        const EXPONENT_MASK: u32 = 0xff;
        const EXPONENT_BIAS: i32 = 127;
        // Words of the table read at once: 120 bits hold the 96 wanted after up to 23 skipped.
        const WORDS_READ: usize = 5;
        // Bits of the fraction converted to f32 (through u64).
        const FRACTION_BITS: u32 = 64;
        // The quarter turns that matter: `k mod 4`.
        const QUADRANT_MASK: i32 = 3;
        let bits = x.to_bits();
        let mantissa = u128::from((bits & MANTISSA_MASK) | (1 << MANTISSA_BITS));
        // |x| = mantissa 2^e.
        let e = ((bits >> MANTISSA_BITS) & EXPONENT_MASK) as i32 - EXPONENT_BIAS - MANTISSA_BITS;
        // The bits of 2 / pi from `first` (1 after the point) on: earlier ones add multiples
        // of 4 quarter turns.
        let first = (e - 1).max(1);
        let word = ((first - 1) / WORD_BITS) as usize;
        let skip = (first - 1) % WORD_BITS;
        let mut run = 0u128;
        for w in &TWO_OVER_PI[word..(word + WORDS_READ).min(TWO_OVER_PI.len())] {
            run = (run << WORD_BITS) | u128::from(*w);
        }
        // The words read (fewer at the end of the table: zeros) hold `skip + WINDOW_BITS` bits.
        let held = WORD_BITS * (TWO_OVER_PI.len() - word).min(WORDS_READ) as i32;
        run <<= WORDS_READ as i32 * WORD_BITS - held;
        let window = (run >> (WORD_BITS - skip)) & ((1u128 << WINDOW_BITS) - 1);
        // |x| 2 / pi mod 4 = product 2^-point.
        let product = mantissa * window;
        let point = (first + WINDOW_BITS - 1 - e) as u32;
        let fraction = product & ((1u128 << point) - 1);
        let mut k = (product >> point) as i32 & QUADRANT_MASK;
        let (magnitude, below) = if fraction >> (point - 1) == 1 {
            k += 1;
            ((1u128 << point) - fraction, true)
        } else {
            (fraction, false)
        };
        let r = (magnitude >> (point - FRACTION_BITS)) as u64 as f32 * TWO_POW_MINUS_64 * FRAC_PI_2;
        let r = if below { -r } else { r };
        if x < 0.0 {
            (-k, -r)
        } else {
            (k, r)
        }
    }

    /// `(sin x, cos x)`.
    #[inline]
    pub fn sin_cos(x: f32) -> (f32, f32) {
        // NaN and infinities take this path too.
        if x.is_nan() || libm::fabsf(x) > REDUCTION_LIMIT {
            return sin_cos_large(x);
        }
        let half = if x < 0.0 { -0.5 } else { 0.5 };
        let k = (x * FRAC_2_PI + half) as i32;
        let kf = k as f32;
        quadrant(k, ((x - kf * PIO2_1) - kf * PIO2_2) - kf * PIO2_3)
    }

    /// [`sin_cos`] of a large or non-finite `x`, out of the fast path.
    #[cold]
    #[inline(never)]
    fn sin_cos_large(x: f32) -> (f32, f32) {
        if !x.is_finite() {
            return (f32::NAN, f32::NAN);
        }
        let (k, r) = reduce_large(x);
        quadrant(k, r)
    }

    /// `(sin, cos)` of `k pi / 2 + r`, `|r| <= pi / 4`.
    #[inline(always)]
    fn quadrant(k: i32, r: f32) -> (f32, f32) {
        let (s, c) = kernel(r);
        match k & 3 {
            0 => (s, c),
            1 => (c, -s),
            2 => (-s, -c),
            _ => (-c, s),
        }
    }

    /// `atan z ~ z P(z^2)` on `[0, 1]`: a least-squares fit of `atan(z) / z` in `z^2`, reweighted
    /// towards the least maximum relative error (1.9 ulp at most over all `f32`, with the
    /// reduction of [`atan`]).
    const ATAN: [f32; 9] = [
        1.0,
        -0.333_330_72,
        0.199_926_2,
        -0.142_036_44,
        0.106_409_34,
        -0.075_042_95,
        0.042_691_518,
        -0.016_068_63,
        0.002_849_889_7,
    ];

    /// `atan x`: `|x|` or, beyond 1, `pi / 2 - atan(1 / |x|)`, by one polynomial ([`ATAN`]),
    /// with the sign of `x`. NaN gives NaN, the infinities `+-pi / 2`. About 13 instructions per
    /// call fewer than `libm::atanf` (branches over four ranges and table look-ups) on the
    /// Cortex-M4F: the robot models' smoothed friction makes 8 calls per RK4 step with
    /// sensitivities, 3 161 -> 3 056 instructions (2026-12-21). Out of line, as
    /// `libm::atanf` was: inlined at each call, it was 6 KB more code for a few instructions.
    #[inline(never)]
    pub fn atan(x: f32) -> f32 {
        let t = libm::fabsf(x);
        let outside = t > 1.0;
        let z = if outside { 1.0 / t } else { t };
        let w = z * z;
        let mut p = ATAN[ATAN.len() - 1];
        for c in ATAN[..ATAN.len() - 1].iter().rev() {
            p = p * w + c;
        }
        let r = z * p;
        libm::copysignf(if outside { FRAC_PI_2 - r } else { r }, x)
    }

    /// `sin x`.
    #[inline]
    pub fn sin(x: f32) -> f32 {
        sin_cos(x).0
    }

    /// `cos x`.
    #[inline]
    pub fn cos(x: f32) -> f32 {
        sin_cos(x).1
    }

    /// `sqrt x` (the FPU's `vsqrt.f32` with the hard-float ABI, `libm` otherwise).
    #[inline(always)]
    pub fn sqrt(x: f32) -> f32 {
        #[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
        {
            vsqrt(x)
        }
        #[cfg(not(all(target_arch = "arm", target_abi = "eabihf")))]
        {
            libm::sqrtf(x)
        }
    }

    /// `vsqrt.f32` on the argument register: with the hard-float ABI the argument and the result
    /// are in `s0`. (Inline `asm!` cannot name single-precision registers on a target without
    /// double-precision VFP, hence a naked function: a call and a return more.)
    #[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
    #[unsafe(naked)]
    extern "C" fn vsqrt(x: f32) -> f32 {
        // The directive names the FPU of every eabihf Cortex-M (single precision, VFPv4-D16);
        // the integrated assembler does not take it from the target features here.
        core::arch::naked_asm!(".fpu fpv4-sp-d16", "vsqrt.f32 s0, s0", "bx lr")
    }

    #[cfg(test)]
    mod tests {
        use super::*;

        /// Largest error against `f64` over a dense grid and a logarithmic sweep of both signs,
        /// in ulp of the exact result; and the special values.
        #[test]
        fn atan_matches_f64_to_two_ulp() {
            let mut worst = 0.0f64;
            let mut check = |x: f32| {
                let exact = libm::atan(f64::from(x));
                // The ulp of the binade of the rounded result (its exponent bits alone, times
                // epsilon); subnormal results count in the smallest normal binade's.
                let binade = f32::from_bits((exact as f32).to_bits() & 0x7f80_0000);
                let ulp = f64::from(binade.max(f32::MIN_POSITIVE)) * f64::from(f32::EPSILON);
                worst = worst.max((f64::from(atan(x)) - exact).abs() / ulp);
            };
            for i in -400_000..=400_000 {
                check(i as f32 * 1e-5);
            }
            let mut x = 1e-30f32;
            while x < 1e30 {
                check(x);
                check(-x);
                x *= 1.0001;
            }
            assert!(worst <= 2.0, "atan off by {worst} ulp");
            assert!(atan(f32::NAN).is_nan());
            assert_eq!(atan(f32::INFINITY), FRAC_PI_2);
            assert_eq!(atan(f32::NEG_INFINITY), -FRAC_PI_2);
            assert_eq!(atan(0.0).to_bits(), 0.0f32.to_bits());
            assert_eq!(atan(-0.0).to_bits(), (-0.0f32).to_bits());
        }

        /// Largest error over a dense grid (and the reduction's edge cases) against `f64`,
        /// in units of `f32::EPSILON` (absolute, since |sin|, |cos| <= 1).
        #[test]
        fn sin_cos_match_f64_to_a_few_ulp() {
            const POINTS: i32 = 400_000;
            const RANGE: f32 = 100.0;
            const TOLERANCE_EPS: f64 = 1.0;
            let mut worst = 0.0f64;
            let mut check = |x: f32| {
                let (s, c) = sin_cos(x);
                let xd = x as f64;
                let e = (s as f64 - xd.sin()).abs().max((c as f64 - xd.cos()).abs());
                worst = worst.max(e / f32::EPSILON as f64);
            };
            for i in -POINTS..=POINTS {
                check(RANGE * i as f32 / POINTS as f32);
            }
            for k in -64..=64 {
                let centre = k as f32 * core::f32::consts::FRAC_PI_4;
                for d in -4..=4 {
                    check(centre + d as f32 * 1e-7);
                }
            }
            check(REDUCTION_LIMIT);
            check(-REDUCTION_LIMIT);
            // The split constants are exactly the f32 values they were computed as.
            assert_eq!(PIO2_2.to_bits(), 0x39fd_a000);
            assert_eq!(PIO2_3.to_bits(), 0x33a2_2169);
            assert!(worst <= TOLERANCE_EPS, "worst error {worst} eps");
        }

        #[test]
        fn sin_cos_outside_the_fast_range_and_special_values() {
            let (s, c) = sin_cos(1e6);
            assert!((s as f64 - 1e6f64.sin()).abs() < 1e-6);
            assert!((c as f64 - 1e6f64.cos()).abs() < 1e-6);
            // The reduction of large arguments, against f64 (exact for these: the f32 value's
            // reduction needs more than f64's 53 bits only far beyond 2^30), every sign.
            const STEPS: u32 = 200_000;
            const TOLERANCE_EPS: f64 = 2.0;
            let mut worst = 0.0f64;
            for i in 0..STEPS {
                let magnitude = REDUCTION_LIMIT * (1.0 + i as f32 * 1e-3);
                for x in [magnitude, -magnitude] {
                    let (s, c) = sin_cos(x);
                    let xd = x as f64;
                    let e = (s as f64 - xd.sin()).abs().max((c as f64 - xd.cos()).abs());
                    worst = worst.max(e / f32::EPSILON as f64);
                }
            }
            assert!(worst <= TOLERANCE_EPS, "worst error {worst} eps");
            // The largest finite values: |sin|^2 + |cos|^2 = 1, and libm agrees.
            for x in [f32::MAX, -f32::MAX, 1e30, 3.0e38, 16_777_216.0] {
                let (s, c) = sin_cos(x);
                let (ls, lc) = libm::sincosf(x);
                assert!((s - ls).abs() <= 2.0 * f32::EPSILON, "{x}: {s} vs {ls}");
                assert!((c - lc).abs() <= 2.0 * f32::EPSILON, "{x}: {c} vs {lc}");
            }
            assert!(sin_cos(f32::NAN).0.is_nan());
            assert!(sin_cos(f32::INFINITY).1.is_nan());
            assert_eq!(sin(0.0), 0.0);
            assert_eq!(cos(0.0), 1.0);
            assert_eq!(sqrt(4.0), 2.0);
            assert!(sqrt(-1.0).is_nan());
        }
    }
}
