//! Small numerical helpers shared by the models, the estimators and the bounds,
//! and the one damped least-squares solver of every iterative fit ([`lsq`]).

pub mod lsq;

use std::f64::consts::{FRAC_1_SQRT_2, PI};

/// The error function, accurate to about 1 ulp (musl's implementation via `libm`).
#[inline]
pub fn erf(x: f64) -> f64 {
    libm::erf(x)
}

/// The complementary error function `1 − erf(x)`, accurate in the far tail.
#[inline]
pub fn erfc(x: f64) -> f64 {
    libm::erfc(x)
}

/// Standard normal cumulative distribution Φ(x).
#[inline]
pub fn norm_cdf(x: f64) -> f64 {
    0.5 * erfc(-x * FRAC_1_SQRT_2)
}

/// Standard normal density φ(x).
#[inline]
pub fn norm_pdf(x: f64) -> f64 {
    (-0.5 * x * x).exp() / (2.0 * PI).sqrt()
}

/// `Φ(b) − Φ(a)` for `a <= b`, without the cancellation of subtracting two
/// numbers close to 1 when both lie in the upper tail.
#[inline]
pub fn norm_interval(a: f64, b: f64) -> f64 {
    if a > 0.0 {
        // Both in the upper tail: Φ(b) − Φ(a) = Q(a) − Q(b), Q = 1 − Φ.
        0.5 * (erfc(a * FRAC_1_SQRT_2) - erfc(b * FRAC_1_SQRT_2))
    } else if b < 0.0 {
        0.5 * (erfc(-b * FRAC_1_SQRT_2) - erfc(-a * FRAC_1_SQRT_2))
    } else {
        0.5 * (erf(b * FRAC_1_SQRT_2) - erf(a * FRAC_1_SQRT_2))
    }
}

/// The fraction of a unit-area 1-D Gaussian of width `sigma` centred at `c` that
/// falls into pixel `p`, i.e. into `[p − ½, p + ½]` (pixel centres at integers).
#[inline]
pub fn gauss_pixel_fraction(p: f64, c: f64, sigma: f64) -> f64 {
    let inv = 1.0 / sigma;
    norm_interval((p - 0.5 - c) * inv, (p + 0.5 - c) * inv)
}

/// Median of a slice (reorders it). `None` for an empty slice.
pub fn median_in_place(values: &mut [f64]) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    let n = values.len();
    let mid = n / 2;
    let (_, m, _) = values.select_nth_unstable_by(mid, f64::total_cmp);
    let m = *m;
    if n % 2 == 1 {
        Some(m)
    } else {
        let lower = values[..mid]
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max);
        Some(0.5 * (lower + m))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn erf_known_values() {
        assert!((erf(0.5) - 0.520_499_877_813_046_5).abs() < 1e-15);
        assert!((erfc(5.0) - 1.537_459_794_428_034_8e-12).abs() < 1e-25);
        assert!((norm_cdf(1.0) - 0.841_344_746_068_542_9).abs() < 1e-15);
    }

    #[test]
    fn interval_is_accurate_in_both_tails() {
        let far = norm_interval(8.0, 9.0);
        let reference = 0.5 * (erfc(8.0 * FRAC_1_SQRT_2) - erfc(9.0 * FRAC_1_SQRT_2));
        assert!((far - reference).abs() <= 1e-30 && far > 0.0);
        assert_eq!(norm_interval(-9.0, -8.0), far);
        // The pixel fractions of a Gaussian sum to one.
        let total: f64 = (-20..=20)
            .map(|p| gauss_pixel_fraction(p as f64, 0.3, 1.7))
            .sum();
        assert!((total - 1.0).abs() < 1e-14);
    }

    #[test]
    fn median_odd_even_empty() {
        assert_eq!(median_in_place(&mut [3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median_in_place(&mut [4.0, 1.0, 3.0, 2.0]), Some(2.5));
        assert_eq!(median_in_place(&mut []), None);
    }
}
