//! The simulator's own random number generator: xoshiro256** seeded by SplitMix64.
//!
//! Written here rather than taken from `rand` so that a seed gives **bit-identical**
//! scenes on every platform (x86-64, aarch64, wasm32) and for every future version
//! of this crate's dependencies: the integer generator is fully specified, and the
//! transcendental functions the samplers need (`ln`, `exp`, `lgamma`) come from the
//! pure-Rust `libm` port rather than from the platform's C library, whose last bits
//! differ between systems.
//!
//! * [`Rng::new`] — one stream from a 64-bit seed.
//! * [`Rng::stream`] — independent sub-stream `stream` of `seed`; the scenarios use
//!   `Rng::stream(seed, i)` for frame `i`, so any frame can be regenerated on its
//!   own, in any order, in parallel.
//! * [`Rng::uniform`], [`Rng::uniform_in`], [`Rng::normal`], [`Rng::poisson`].
//!
//! ```
//! use spot_core::sim::rng::Rng;
//! let mut a = Rng::stream(42, 7);
//! let mut b = Rng::stream(42, 7);
//! assert_eq!(a.next_u64(), b.next_u64());
//! let u = a.uniform();
//! assert!((0.0..1.0).contains(&u));
//! let k = a.poisson(3.5);
//! assert!(k < 100);
//! ```

/// One step of SplitMix64 (Steele, Lea & Flood 2014): advances `state` and returns
/// a well-mixed 64-bit value. Used to expand seeds into xoshiro state.
#[inline]
fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// xoshiro256** (Blackman & Vigna 2018) with a cached second normal deviate.
///
/// Not cryptographic. Period 2²⁵⁶ − 1; passes BigCrush. Cloning copies the state,
/// so a clone replays the same sequence.
#[derive(Clone, Debug, PartialEq)]
pub struct Rng {
    s: [u64; 4],
    /// The polar method yields normals in pairs; the second is kept here.
    spare_normal: Option<f64>,
}

impl Rng {
    /// A generator whose whole state is derived from `seed` by SplitMix64.
    pub fn new(seed: u64) -> Self {
        let mut sm = seed;
        let mut s = [0u64; 4];
        for w in &mut s {
            *w = splitmix64(&mut sm);
        }
        // SplitMix64 outputs are a bijection of distinct counter values, so the
        // four words cannot all be zero (the one forbidden xoshiro state).
        Rng {
            s,
            spare_normal: None,
        }
    }

    /// Sub-stream `stream` of `seed`: statistically independent of every other
    /// `(seed, stream)` pair for practical purposes.
    ///
    /// The pair is hashed into a fresh 64-bit seed through two SplitMix64 rounds
    /// (not XOR-ed, which would make `(s, t)` and `(s ^ d, t ^ d)` collide), so
    /// `stream(seed, i)` costs the same for every `i` — unlike xoshiro's jump
    /// function, which would cost `i` jumps.
    pub fn stream(seed: u64, stream: u64) -> Self {
        let mut a = seed;
        let h = splitmix64(&mut a);
        let mut b = stream ^ 0xD1B5_4A32_D192_ED03;
        let k = splitmix64(&mut b);
        let mut c = h ^ k.rotate_left(17);
        Rng::new(splitmix64(&mut c))
    }

    /// The next 64 random bits.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// A uniform deviate in `[0, 1)` with 53 random bits.
    #[inline]
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// A uniform deviate in `[lo, hi)` (`lo` when `hi <= lo`).
    #[inline]
    pub fn uniform_in(&mut self, lo: f64, hi: f64) -> f64 {
        if hi > lo {
            lo + (hi - lo) * self.uniform()
        } else {
            lo
        }
    }

    /// A uniform integer in `0 .. n` (`0` when `n == 0`), by Lemire's
    /// multiply-shift with rejection, so without modulo bias.
    pub fn below(&mut self, n: u64) -> u64 {
        if n == 0 {
            return 0;
        }
        let threshold = n.wrapping_neg() % n;
        loop {
            let m = (self.next_u64() as u128) * (n as u128);
            if (m as u64) >= threshold {
                return (m >> 64) as u64;
            }
        }
    }

    /// A standard normal deviate (mean 0, variance 1), by Marsaglia's polar method.
    pub fn normal(&mut self) -> f64 {
        if let Some(z) = self.spare_normal.take() {
            return z;
        }
        loop {
            let u = 2.0 * self.uniform() - 1.0;
            let v = 2.0 * self.uniform() - 1.0;
            let s = u * u + v * v;
            if s > 0.0 && s < 1.0 {
                let f = (-2.0 * libm::log(s) / s).sqrt();
                self.spare_normal = Some(v * f);
                return u * f;
            }
        }
    }

    /// A Poisson deviate of mean `lambda`.
    ///
    /// * `lambda < 10`: exact inversion by sequential search of the cumulative
    ///   distribution (cost ∝ λ).
    /// * `lambda >= 10`: Hörmann's PTRS transformed rejection with squeeze
    ///   ("The transformed rejection method for generating Poisson random
    ///   variables", Insurance: Math. & Econ. 12, 1993), exact, about 1.1 uniform
    ///   pairs per deviate at any λ.
    /// * `lambda > 1e15`: the normal approximation (relative error of the
    ///   distribution ≪ f64 resolution there).
    ///
    /// `0` for `lambda <= 0` or NaN, `u64::MAX` for `+∞`.
    pub fn poisson(&mut self, lambda: f64) -> u64 {
        if lambda.is_nan() || lambda <= 0.0 {
            return 0;
        }
        if lambda == f64::INFINITY {
            return u64::MAX;
        }
        if lambda < 10.0 {
            self.poisson_inversion(lambda)
        } else if lambda <= 1e15 {
            self.poisson_ptrs(lambda)
        } else {
            let x = lambda + lambda.sqrt() * self.normal();
            if x.is_finite() && x > 0.0 {
                // Saturating cast: above u64::MAX only for λ ≳ 1.8e19.
                (x + 0.5) as u64
            } else {
                0
            }
        }
    }

    fn poisson_inversion(&mut self, lambda: f64) -> u64 {
        let u = self.uniform();
        let mut k = 0u64;
        let mut p = libm::exp(-lambda);
        let mut cdf = p;
        // The loop ends once the CDF passes u; the cap guards against u falling in
        // the last ulp below 1 where the summed CDF might never reach it.
        while u >= cdf && k < 200 {
            k += 1;
            p *= lambda / k as f64;
            cdf += p;
        }
        k
    }

    fn poisson_ptrs(&mut self, lambda: f64) -> u64 {
        let slam = lambda.sqrt();
        let loglam = libm::log(lambda);
        let b = 0.931 + 2.53 * slam;
        let a = -0.059 + 0.02483 * b;
        let inv_alpha = 1.1239 + 1.1328 / (b - 3.4);
        let vr = 0.9277 - 3.6224 / (b - 2.0);
        loop {
            let u = self.uniform() - 0.5;
            let v = self.uniform();
            let us = 0.5 - u.abs();
            let k = ((2.0 * a / us + b) * u + lambda + 0.43).floor();
            // Squeeze: the box where the hat is known to lie under the density.
            if us >= 0.07 && v <= vr {
                return k as u64;
            }
            if k < 0.0 || (us < 0.013 && v > us) {
                continue;
            }
            let lhs = libm::log(v) + libm::log(inv_alpha) - libm::log(a / (us * us) + b);
            let rhs = -lambda + k * loglam - libm::lgamma(k + 1.0);
            if lhs <= rhs {
                return k as u64;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Mean and variance of `n` draws.
    fn moments(n: usize, mut draw: impl FnMut() -> f64) -> (f64, f64) {
        let mut sum = 0.0;
        let mut sum2 = 0.0;
        for _ in 0..n {
            let x = draw();
            sum += x;
            sum2 += x * x;
        }
        let mean = sum / n as f64;
        (mean, sum2 / n as f64 - mean * mean)
    }

    #[test]
    fn same_seed_same_stream_different_seed_different_stream() {
        let a: Vec<u64> = {
            let mut r = Rng::new(1);
            (0..64).map(|_| r.next_u64()).collect()
        };
        let b: Vec<u64> = {
            let mut r = Rng::new(1);
            (0..64).map(|_| r.next_u64()).collect()
        };
        assert_eq!(a, b);
        let mut c = Rng::new(2);
        assert_ne!(a[0], c.next_u64());
        // Streams of one seed differ from each other and from the plain seed.
        let mut s0 = Rng::stream(1, 0);
        let mut s1 = Rng::stream(1, 1);
        let (x0, x1) = (s0.next_u64(), s1.next_u64());
        assert_ne!(x0, x1);
        assert_ne!(x0, a[0]);
        // And are reproducible, including the normal/poisson samplers.
        let mut p = Rng::stream(9, 1234);
        let mut q = Rng::stream(9, 1234);
        for _ in 0..100 {
            assert_eq!(p.normal().to_bits(), q.normal().to_bits());
            assert_eq!(p.poisson(37.5), q.poisson(37.5));
        }
    }

    #[test]
    fn known_first_outputs_pin_the_algorithm() {
        // SplitMix64 from 0 produces this well-known first value (Vigna's
        // reference implementation); pinning it guards the seeding against edits.
        let mut s = 0u64;
        assert_eq!(splitmix64(&mut s), 0xE220_A839_7B1D_CDAF);
        // xoshiro256** with state {1, 2, 3, 4}: the reference implementation's
        // first output is rotl(2 * 5, 7) * 9 = 11520.
        let mut r = Rng {
            s: [1, 2, 3, 4],
            spare_normal: None,
        };
        assert_eq!(r.next_u64(), 11520);
        assert_eq!(r.next_u64(), 0);
    }

    #[test]
    fn uniform_moments_and_range() {
        let mut r = Rng::new(3);
        let n = 200_000;
        let (m, v) = moments(n, || {
            let u = r.uniform();
            assert!((0.0..1.0).contains(&u));
            u
        });
        // Standard errors: sqrt(1/12/n) = 6.5e-4 for the mean.
        assert!(
            (m - 0.5).abs() < 4.0 * (1.0 / 12.0 / n as f64).sqrt(),
            "mean {m}"
        );
        assert!((v - 1.0 / 12.0).abs() < 2e-3, "var {v}");
        assert_eq!(r.uniform_in(2.0, 2.0), 2.0);
        let x = r.uniform_in(-3.0, -1.0);
        assert!((-3.0..-1.0).contains(&x));
        let mut hits = [0u32; 7];
        for _ in 0..70_000 {
            hits[r.below(7) as usize] += 1;
        }
        for h in hits {
            assert!((h as f64 - 10_000.0).abs() < 5.0 * 100.0, "{hits:?}");
        }
        assert_eq!(r.below(0), 0);
    }

    #[test]
    fn normal_moments() {
        let mut r = Rng::new(4);
        let n = 400_000;
        let mut m3 = 0.0;
        let mut m4 = 0.0;
        let (m, v) = moments(n, || {
            let z = r.normal();
            m3 += z * z * z;
            m4 += z * z * z * z;
            z
        });
        let (m3, m4) = (m3 / n as f64, m4 / n as f64);
        let se = (1.0 / n as f64).sqrt();
        assert!(m.abs() < 4.0 * se, "mean {m}");
        // var of the sample variance is 2/n.
        assert!((v - 1.0).abs() < 4.0 * (2.0 / n as f64).sqrt(), "var {v}");
        // Skewness 0 (se sqrt(15/n)), kurtosis 3 (se sqrt(96/n)).
        assert!(m3.abs() < 4.0 * (15.0 / n as f64).sqrt(), "m3 {m3}");
        assert!((m4 - 3.0).abs() < 4.0 * (96.0 / n as f64).sqrt(), "m4 {m4}");
    }

    #[test]
    fn poisson_mean_and_variance() {
        // For a Poisson variable var = mean = λ. The standard error of the sample
        // mean is sqrt(λ/n); of the sample variance about sqrt((2λ² + λ)/n).
        for (i, &lambda) in [0.3, 5.0, 9.99, 10.0, 40.0, 1e4].iter().enumerate() {
            let mut r = Rng::stream(11, i as u64);
            let n = 200_000;
            let (m, v) = moments(n, || r.poisson(lambda) as f64);
            let se_m = (lambda / n as f64).sqrt();
            let se_v = ((2.0 * lambda * lambda + lambda) / n as f64).sqrt();
            assert!((m - lambda).abs() < 4.5 * se_m, "λ={lambda}: mean {m}");
            assert!((v - lambda).abs() < 4.5 * se_v, "λ={lambda}: var {v}");
        }
    }

    #[test]
    fn poisson_pmf_small_lambda() {
        // Exact probabilities at λ = 5 and λ = 40 (PTRS branch) against counts.
        for &lambda in &[5.0f64, 40.0] {
            let mut r = Rng::new(lambda as u64);
            let n = 300_000;
            let mut counts = vec![0u32; 200];
            for _ in 0..n {
                let k = r.poisson(lambda) as usize;
                if k < counts.len() {
                    counts[k] += 1;
                }
            }
            let mode = lambda.floor() as usize;
            for k in [mode.saturating_sub(3), mode, mode + 3] {
                let p = libm::exp(
                    -lambda + k as f64 * libm::log(lambda) - libm::lgamma(k as f64 + 1.0),
                );
                let expected = p * n as f64;
                let got = counts[k] as f64;
                assert!(
                    (got - expected).abs() < 5.0 * expected.sqrt(),
                    "λ={lambda} k={k}: {got} vs {expected}"
                );
            }
        }
    }

    #[test]
    fn poisson_degenerate_inputs() {
        let mut r = Rng::new(0);
        assert_eq!(r.poisson(0.0), 0);
        assert_eq!(r.poisson(-1.0), 0);
        assert_eq!(r.poisson(f64::NAN), 0);
        let big = r.poisson(1e18) as f64;
        assert!((big - 1e18).abs() < 1e10);
        assert_eq!(r.poisson(f64::INFINITY), u64::MAX);
    }
}
