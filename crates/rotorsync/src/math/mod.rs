//! Elementary functions for the stepping loop: `sin_cos`, `tanh` and the
//! `exp` it uses, inlined.
//!
//! Every RK4 stage of every agent takes the sines and cosines of the three
//! Euler angles (Eq. 1), and every control period of a leader takes 16
//! `tanh` in its four tracking differentiators (Eq. 20, by RK4). Through the
//! platform's libm each is an out-of-line call, and glibc's `sin`/`cos`
//! also save and restore the rounding mode around the computation. The
//! versions here are plain `f64` arithmetic that the compiler inlines:
//!
//! * [`sin_cos`] is the fdlibm/musl algorithm and gives the bits of the
//!   [`libm`] crate's `sincos` (a test compares them), within an ulp of
//!   `f64`'s, the same on every platform;
//! * [`tanh`] is Cephes' rational form below 0.625 and `1 − 2/(e^{2x} + 1)`
//!   above, with [`exp`], a table method. Measured by the tests below over
//!   millions of arguments, they are within 2 ulps (tanh) and 1 ulp (exp) of
//!   `f64`'s own.
//!
//! So results are no longer bit-identical to a build on the platform's
//! libm, but they differ in the last bits only, far below anything a
//! controller or an RK4 step at dt = 1 ms resolves (`docs/performance.md`
//! gives the measured differences). The `powf` and `exp` of the gain terms
//! of Eq. (17) stay on the platform's libm: portable replacements (and
//! SSE2 versions taking two terms at a time) were tried and were no faster
//! than glibc's FMA code. Arguments outside each fast path (NaN,
//! infinities, large or tiny values) go to `f64`'s methods or to
//! [`libm::sincos`], so the special cases are those of IEEE 754.
//!
//! The cargo feature `std-math` routes every function to `f64`'s methods
//! instead, to check that a result does not hang on the last bits:
//! `cargo run --release --features rotorsync/std-math -- …`.

#[cfg(not(feature = "std-math"))]
// The coefficients are quoted with the digits of their sources (fdlibm,
// Cephes); they round to the same doubles.
#[allow(clippy::excessive_precision)]
mod fast {
    /// `2^(j/32)`, `j = 0..32`, rounded to nearest from a 60-digit
    /// computation (the test `exp_table_is_correctly_rounded` compares them
    /// with `f64::exp2` and checks the size of the tails below).
    pub(super) const EXP_HI: [u64; 32] = [
        0x3ff0000000000000,
        0x3ff059b0d3158574,
        0x3ff0b5586cf9890f,
        0x3ff11301d0125b51,
        0x3ff172b83c7d517b,
        0x3ff1d4873168b9aa,
        0x3ff2387a6e756238,
        0x3ff29e9df51fdee1,
        0x3ff306fe0a31b715,
        0x3ff371a7373aa9cb,
        0x3ff3dea64c123422,
        0x3ff44e086061892d,
        0x3ff4bfdad5362a27,
        0x3ff5342b569d4f82,
        0x3ff5ab07dd485429,
        0x3ff6247eb03a5585,
        0x3ff6a09e667f3bcd,
        0x3ff71f75e8ec5f74,
        0x3ff7a11473eb0187,
        0x3ff82589994cce13,
        0x3ff8ace5422aa0db,
        0x3ff93737b0cdc5e5,
        0x3ff9c49182a3f090,
        0x3ffa5503b23e255d,
        0x3ffae89f995ad3ad,
        0x3ffb7f76f2fb5e47,
        0x3ffc199bdd85529c,
        0x3ffcb720dcef9069,
        0x3ffd5818dcfba487,
        0x3ffdfc97337b9b5f,
        0x3ffea4afa2a490da,
        0x3fff50765b6e4540,
    ];

    /// `2^(j/32) − EXP_HI[j]`, rounded to nearest.
    pub(super) const EXP_LO: [u64; 32] = [
        0x0000000000000000,
        0x3c8d73e2a475b465,
        0x3c98a62e4adc610b,
        0xbc96c51039449b3a,
        0xbc819041b9d78a76,
        0x3c9e016e00a2643c,
        0x3c99b07eb6c70573,
        0x3c8612e8afad1255,
        0x3c86f46ad23182e4,
        0xbc963aeabf42eae2,
        0x3c8ada0911f09ebc,
        0x3c489b7a04ef80d0,
        0x3c7d4397afec42e2,
        0xbc807abe1db13cad,
        0x3c96324c054647ad,
        0xbc9383c17e40b497,
        0xbc9bdd3413b26456,
        0xbc816e4786887a99,
        0xbc841577ee04992f,
        0xbc9d4c1dd41532d8,
        0x3c96e9f156864b27,
        0xbc675fc781b57ebc,
        0x3c7c7c46b071f2be,
        0xbc9d2f6edb8d41e1,
        0x3c97a1cd345dcc81,
        0xbc75584f7e54ac3b,
        0x3c811065895048dd,
        0x3c7503cbd1e949db,
        0x3c82ed02d75b3707,
        0xbc91a5cd4f184b5c,
        0xbc9e9c23179c2893,
        0x3c99d3e12dd8a18b,
    ];

    /// `32/ln 2`.
    const INV_L: f64 = f64::from_bits(0x40471547652b82fe);
    /// `ln 2 / 32` in two parts; the high part has 32 significant bits, so
    /// `k·L_HI` is exact for `|k| < 2^21`.
    const L_HI: f64 = f64::from_bits(0x3f962e42fef00000);
    const L_LO: f64 = f64::from_bits(0x3d8473de6af278ed);
    /// `1.5·2^52`: adding it rounds to an integer held in the low bits.
    const SHIFT: f64 = 6755399441055744.0;

    /// `e^x` by table: `x = (32·m + j)·ln2/32 + r`, `|r| ≤ ln2/64`, so
    /// `e^x = 2^m · 2^(j/32) · e^r` with `e^r − 1` from its Taylor series to
    /// degree 6 (truncation below 4·10⁻¹⁸ relative) and `2^(j/32)` from a
    /// two-part table. Fast path for `|x| < 708`; elsewhere `f64::exp`.
    #[inline(always)]
    pub fn exp(x: f64) -> f64 {
        let in_range = x.abs() < 708.0; // false for NaN
        if !in_range {
            return exp_slow(x);
        }
        let kd = x * INV_L + SHIFT;
        // The low bits of kd hold k = round(x·32/ln2); the bits of SHIFT
        // above them shift out of the exponent field below.
        let ki = kd.to_bits();
        let kd = kd - SHIFT;
        let r = (x - kd * L_HI) - kd * L_LO;
        let r2 = r * r;
        let p = r + r2
            * ((0.5 + r * (1.0 / 6.0))
                + r2 * ((1.0 / 24.0 + r * (1.0 / 120.0)) + r2 * (1.0 / 720.0)));
        let j = (ki & 31) as usize;
        let hi = f64::from_bits(EXP_HI[j]);
        let lo = f64::from_bits(EXP_LO[j]);
        let y = hi + (lo + hi * p);
        // 2^m with m = k >> 5, a normal number: |x| < 708 gives −1022 ≤ m ≤ 1021.
        y * f64::from_bits((ki >> 5).wrapping_add(1023) << 52)
    }

    /// `f64::exp`, out of line and cold: inlined, the compiler may evaluate
    /// it speculatively on every call.
    #[cold]
    #[inline(never)]
    fn exp_slow(x: f64) -> f64 {
        x.exp()
    }

    const S1: f64 = -1.66666666666666324348e-01;
    const S2: f64 = 8.33333333332248946124e-03;
    const S3: f64 = -1.98412698298579493134e-04;
    const S4: f64 = 2.75573137070700676789e-06;
    const S5: f64 = -2.50507602534068634195e-08;
    const S6: f64 = 1.58969099521155010221e-10;
    const C1: f64 = 4.16666666666666019037e-02;
    const C2: f64 = -1.38888888888741095749e-03;
    const C3: f64 = 2.48015872894767294178e-05;
    const C4: f64 = -2.75573143513906633035e-07;
    const C5: f64 = 2.08757232129817482790e-09;
    const C6: f64 = -1.13596475577881948265e-11;

    /// `(sin x, cos x)`. For `|x| ≤ π/4` (every tilt angle of a flying
    /// quadrotor, and most headings) fdlibm's `__kernel_sin(x, 0, 0)` and
    /// `__kernel_cos(x, 0)` inlined, which is exactly what [`libm::sincos`]
    /// computes there; larger arguments go to [`libm::sincos`] itself
    /// (argument reduction by π/2). So the result is `libm::sincos(x)` bit
    /// for bit, on every platform.
    #[inline(always)]
    pub fn sin_cos(x: f64) -> (f64, f64) {
        let ix = ((x.to_bits() >> 32) as u32) & 0x7fff_ffff;
        if ix > 0x3fe9_21fb {
            return libm::sincos(x); // |x| ≳ π/4, NaN or ∞
        }
        if ix < 0x3e46_a09e {
            return (x, 1.0); // |x| < 2^-27·√2: correctly rounded, as libm
        }
        let z = x * x;
        let w = z * z;
        let rs = S2 + z * (S3 + z * S4) + z * w * (S5 + z * S6);
        let sin = x + z * x * (S1 + z * rs);
        let rc = z * (C1 + z * (C2 + z * C3)) + w * w * (C4 + z * (C5 + z * C6));
        let hz = 0.5 * z;
        let w = 1.0 - hz;
        let cos = w + (((1.0 - w) - hz) + z * rc);
        (sin, cos)
    }

    // Cephes `tanh.c` rational approximation on |x| ≤ 0.625.
    const TP0: f64 = -9.64399179425052238628e-1;
    const TP1: f64 = -9.92877231001918586564e1;
    const TP2: f64 = -1.61468768441708447952e3;
    const TQ0: f64 = 1.12811678491632931402e2;
    const TQ1: f64 = 2.23548839060100448583e3;
    const TQ2: f64 = 4.84406305325125486048e3;

    /// `tanh x`: for `|x| ≤ 0.625` Cephes' rational form
    /// `x + x³·P(x²)/Q(x²)`; above, `1 − 2/(e^{2|x|} + 1)` with [`exp`]
    /// (no cancellation there, as `tanh ≥ 0.55`); `±1` from `|x| ≥ 22`.
    #[inline(always)]
    pub fn tanh(x: f64) -> f64 {
        let a = x.abs();
        if a <= 0.625 {
            if x == 0.0 {
                return x; // keeps the sign of zero
            }
            let z = x * x;
            let p = (TP0 * z + TP1) * z + TP2;
            let q = ((z + TQ0) * z + TQ1) * z + TQ2;
            return x + x * z * (p / q);
        }
        if a.is_nan() {
            return x;
        }
        let t = if a >= 22.0 {
            1.0
        } else {
            1.0 - 2.0 / (exp(2.0 * a) + 1.0)
        };
        if x < 0.0 { -t } else { t }
    }
}

#[cfg(feature = "std-math")]
mod fast {
    #[inline(always)]
    pub fn exp(x: f64) -> f64 {
        x.exp()
    }
    #[inline(always)]
    pub fn sin_cos(x: f64) -> (f64, f64) {
        x.sin_cos()
    }
    #[inline(always)]
    pub fn tanh(x: f64) -> f64 {
        x.tanh()
    }
}

pub use fast::{exp, sin_cos, tanh};

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    /// Distance in units in the last place between two finite doubles of
    /// the same sign.
    fn ulps(a: f64, b: f64) -> u64 {
        if a == b {
            return 0;
        }
        assert_eq!(a.is_sign_negative(), b.is_sign_negative(), "{a} vs {b}");
        a.to_bits().abs_diff(b.to_bits())
    }

    /// Largest ulp distance of `f` from `reference` over `n` samples.
    fn max_ulps(
        n: usize,
        sample: impl Fn(&mut rand::rngs::ChaCha8Rng) -> f64,
        f: impl Fn(f64) -> f64,
        reference: impl Fn(f64) -> f64,
    ) -> u64 {
        let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(7);
        let mut worst = 0;
        for _ in 0..n {
            let x = sample(&mut rng);
            let (a, b) = (f(x), reference(x));
            worst = worst.max(ulps(a, b));
        }
        worst
    }

    const N: usize = 400_000;

    #[test]
    fn exp_within_one_ulp_of_std() {
        let w = max_ulps(N, |r| r.random_range(-707.9..707.9), exp, f64::exp);
        assert!(w <= 1, "{w}");
        let w = max_ulps(N, |r| r.random_range(-2.0..2.0), exp, f64::exp);
        assert!(w <= 1, "{w}");
        let w = max_ulps(N, |r| r.random_range(-1e-6..1e-6), exp, f64::exp);
        assert!(w <= 1, "{w}");
    }

    #[test]
    fn exp_special_cases() {
        assert_eq!(exp(0.0), 1.0);
        assert_eq!(exp(1.0), std::f64::consts::E);
        assert_eq!(exp(-0.0), 1.0);
        assert_eq!(exp(f64::INFINITY), f64::INFINITY);
        assert_eq!(exp(f64::NEG_INFINITY), 0.0);
        assert!(exp(f64::NAN).is_nan());
        assert_eq!(exp(710.0), f64::INFINITY);
        assert_eq!(exp(-746.0), 0.0);
        // The edges of the fast path meet `f64::exp` there.
        for x in [707.99, -707.99, 708.0, -708.0, 709.7, -745.0] {
            assert!(ulps(exp(x), x.exp()) <= 1, "{x}");
        }
    }

    #[cfg(not(feature = "std-math"))]
    #[test]
    fn exp_table_is_correctly_rounded() {
        // 2^(j/32) from f64::exp2 (correctly rounded for these arguments on
        // common libms); the table must agree, and hi + lo must be closer.
        for j in 0..32 {
            let (hi, lo) = (
                f64::from_bits(fast::EXP_HI[j]),
                f64::from_bits(fast::EXP_LO[j]),
            );
            let v = (j as f64 / 32.0).exp2();
            assert!(ulps(hi, v) <= 1, "{j}");
            assert!(lo.abs() <= 0.5 * f64::EPSILON * hi, "{j}");
        }
    }

    #[test]
    fn sin_cos_within_one_ulp_of_std_and_equal_to_libm() {
        for range in [0.8, 4.0, 1e4] {
            let s = max_ulps(
                N,
                |r| r.random_range(-range..range),
                |x| sin_cos(x).0,
                f64::sin,
            );
            let c = max_ulps(
                N,
                |r| r.random_range(-range..range),
                |x| sin_cos(x).1,
                f64::cos,
            );
            assert!(s <= 1 && c <= 1, "range {range}: sin {s}, cos {c}");
        }
        #[cfg(not(feature = "std-math"))]
        {
            let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(3);
            for _ in 0..N {
                let x: f64 = rng.random_range(-1.0..1.0);
                let (a, b) = (sin_cos(x), libm::sincos(x));
                assert_eq!(
                    (a.0.to_bits(), a.1.to_bits()),
                    (b.0.to_bits(), b.1.to_bits())
                );
            }
        }
        assert_eq!(sin_cos(0.0), (0.0, 1.0));
        assert_eq!(sin_cos(-0.0).0.to_bits(), (-0.0f64).to_bits());
        assert!(sin_cos(f64::NAN).0.is_nan() && sin_cos(f64::INFINITY).1.is_nan());
    }

    #[test]
    fn tanh_within_two_ulps_of_std() {
        for range in [0.7, 3.0, 25.0] {
            let w = max_ulps(N, |r| r.random_range(-range..range), tanh, f64::tanh);
            assert!(w <= 2, "range {range}: {w}");
        }
        let w = max_ulps(N, |r| r.random_range(-1e-9..1e-9), tanh, f64::tanh);
        assert!(w <= 1, "{w}");
        assert_eq!(tanh(0.0), 0.0);
        assert_eq!(tanh(-0.0).to_bits(), (-0.0f64).to_bits());
        assert_eq!(tanh(30.0), 1.0);
        assert_eq!(tanh(-1e300), -1.0);
        assert_eq!(tanh(f64::INFINITY), 1.0);
        assert!(tanh(f64::NAN).is_nan());
        assert_eq!(tanh(1e-310), 1e-310);
    }
}
