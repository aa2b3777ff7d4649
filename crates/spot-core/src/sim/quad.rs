//! Gaussian quadrature rules used by the spot models: Gauss–Legendre on `[-1, 1]`
//! and Gauss–Hermite for the standard normal weight.
//!
//! Nodes start from the classical asymptotic guesses (Tricomi's for Legendre,
//! those of Numerical Recipes' `gauher` for Hermite), computed with `libm`, and
//! are polished by a fixed number of Newton steps on the orthonormal three-term
//! recurrence; each weight comes from the Christoffel function
//! `w_i = 1 / Σ_k p_k(x_i)²`, accurate to a few ulps even for the tiny tail
//! weights of Gauss–Hermite. Only IEEE arithmetic and `libm` are involved, so the
//! rules — and the models built on them — are bit-identical on every platform.
//! (The tests check the nodes against the Golub–Welsch eigenvalues.)
//!
//! ```
//! use spot_core::sim::quad::Rule;
//! // ∫_{-1}^{1} x⁴ dx = 2/5, exact for n ≥ 3.
//! let gl = Rule::legendre(3);
//! let v: f64 = gl.nodes.iter().zip(&gl.weights).map(|(x, w)| w * x.powi(4)).sum();
//! assert!((v - 0.4).abs() < 1e-15);
//! // E[Z⁴] = 3 for a standard normal Z.
//! let gh = Rule::hermite(6);
//! let m4: f64 = gh.nodes.iter().zip(&gh.weights).map(|(x, w)| w * x.powi(4)).sum();
//! assert!((m4 - 3.0).abs() < 1e-13);
//! ```

use std::f64::consts::PI;

/// A fixed number of Newton steps on `p_n` (not "until converged", which keeps
/// the result a deterministic function of the start); from the guesses below
/// 3–4 steps already reach full precision.
fn newton(family: Family, n: usize, mut x: f64) -> f64 {
    for _ in 0..8 {
        let (p, d, _) = family.eval(n, x);
        if d != 0.0 && d.is_finite() {
            x -= p / d;
        }
    }
    x
}

/// The `n` roots of `p_n`, in any order.
fn roots(family: Family, n: usize) -> Vec<f64> {
    match family {
        // Tricomi: x_i ≈ cos(π (i + ¾) / (n + ½)).
        Family::Legendre => (0..n)
            .map(|i| {
                newton(
                    family,
                    n,
                    libm::cos(PI * (i as f64 + 0.75) / (n as f64 + 0.5)),
                )
            })
            .collect(),
        // Numerical Recipes' `gauher` guesses for the physicists' H_n, largest root
        // first, each extrapolated from the already polished previous roots; the
        // probabilists' roots of our weight φ are √2 times those.
        Family::Hermite => {
            let nf = n as f64;
            let m = n.div_ceil(2);
            let mut z: Vec<f64> = Vec::with_capacity(m);
            for i in 0..m {
                let guess = match i {
                    0 => {
                        libm::sqrt(2.0 * nf + 1.0) - 1.85575 * libm::pow(2.0 * nf + 1.0, -1.0 / 6.0)
                    }
                    1 => z[0] - 1.14 * libm::pow(nf, 0.426) / z[0],
                    2 => 1.86 * z[1] - 0.86 * z[0],
                    3 => 1.91 * z[2] - 0.91 * z[1],
                    _ => 2.0 * z[i - 1] - z[i - 2],
                };
                let x = newton(family, n, std::f64::consts::SQRT_2 * guess);
                z.push(x * std::f64::consts::FRAC_1_SQRT_2);
            }
            let mut out: Vec<f64> = z.iter().map(|zi| std::f64::consts::SQRT_2 * zi).collect();
            // The mirror images (the middle root of an odd n only once).
            out.extend(
                z.iter()
                    .take(n / 2)
                    .map(|zi| -std::f64::consts::SQRT_2 * zi),
            );
            out
        }
    }
}

/// Nodes and weights of an `n`-point quadrature rule.
#[derive(Clone, Debug, PartialEq)]
pub struct Rule {
    /// Abscissae, ascending.
    pub nodes: Vec<f64>,
    /// Weights, same order.
    pub weights: Vec<f64>,
}

/// Which orthonormal family: recurrence `x p_k = b_{k+1} p_{k+1} + b_k p_{k-1}`
/// with zero diagonal for both (symmetric weights).
#[derive(Clone, Copy)]
enum Family {
    /// Legendre, weight ½ on `[-1, 1]` (a probability measure).
    Legendre,
    /// Hermite, weight φ(x) on ℝ (the standard normal density).
    Hermite,
}

impl Family {
    /// Off-diagonal recurrence coefficient `b_k`, `k >= 1`.
    fn b(self, k: usize) -> f64 {
        let k = k as f64;
        match self {
            Family::Legendre => k / (4.0 * k * k - 1.0).sqrt(),
            Family::Hermite => k.sqrt(),
        }
    }

    /// `(p_n(x), p_n'(x), Σ_{k<n} p_k(x)²)` for the orthonormal polynomials.
    fn eval(self, n: usize, x: f64) -> (f64, f64, f64) {
        let (mut p_prev, mut p) = (0.0, 1.0);
        let (mut d_prev, mut d) = (0.0, 0.0);
        let mut sum_sq = 0.0;
        for k in 0..n {
            sum_sq += p * p;
            let b_next = self.b(k + 1);
            let b_k = if k == 0 { 0.0 } else { self.b(k) };
            let p_next = (x * p - b_k * p_prev) / b_next;
            let d_next = (p + x * d - b_k * d_prev) / b_next;
            p_prev = p;
            p = p_next;
            d_prev = d;
            d = d_next;
        }
        (p, d, sum_sq)
    }
}

impl Rule {
    /// The `n`-point Gauss–Legendre rule on `[-1, 1]` (weights sum to 2); exact for
    /// polynomials of degree `2n − 1`. `n` is clamped to `1 ..= 200`.
    pub fn legendre(n: usize) -> Rule {
        let mut r = Rule::build(Family::Legendre, n.clamp(1, 200));
        for w in &mut r.weights {
            *w *= 2.0;
        }
        r
    }

    /// The `n`-point Gauss–Hermite rule for `∫ f(x) φ(x) dx` with φ the standard
    /// normal density (weights sum to 1); exact for polynomials of degree `2n − 1`.
    /// `n` is clamped to `1 ..= 100`.
    pub fn hermite(n: usize) -> Rule {
        Rule::build(Family::Hermite, n.clamp(1, 100))
    }

    fn build(family: Family, n: usize) -> Rule {
        let nodes = roots(family, n);
        let weights: Vec<f64> = nodes.iter().map(|&x| 1.0 / family.eval(n, x).2).collect();
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&i, &j| nodes[i].total_cmp(&nodes[j]));
        let mut nodes: Vec<f64> = order.iter().map(|&i| nodes[i]).collect();
        let mut weights: Vec<f64> = order.iter().map(|&i| weights[i]).collect();
        // Enforce the exact symmetry of the rule (nodes ±x, equal weights), so that
        // symmetric integrands integrate symmetrically to the last bit.
        for i in 0..n / 2 {
            let j = n - 1 - i;
            let x = 0.5 * (nodes[j] - nodes[i]);
            let w = 0.5 * (weights[i] + weights[j]);
            nodes[i] = -x;
            nodes[j] = x;
            weights[i] = w;
            weights[j] = w;
        }
        if n % 2 == 1 {
            nodes[n / 2] = 0.0;
        }
        Rule { nodes, weights }
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Whether the rule has no point (never, for the constructors above).
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// The rule mapped to `[a, b]` (for a Legendre rule): nodes and weights such
    /// that `Σ w_i f(x_i) ≈ ∫_a^b f`.
    pub fn mapped(&self, a: f64, b: f64) -> (Vec<f64>, Vec<f64>) {
        let half = 0.5 * (b - a);
        let mid = 0.5 * (a + b);
        (
            self.nodes.iter().map(|x| mid + half * x).collect(),
            self.weights.iter().map(|w| half * w).collect(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn legendre_integrates_polynomials_and_smooth_functions() {
        for n in [1usize, 2, 5, 8, 16, 33] {
            let r = Rule::legendre(n);
            assert_eq!(r.len(), n);
            let total: f64 = r.weights.iter().sum();
            assert!((total - 2.0).abs() < 1e-14, "n={n}: Σw = {total}");
            // x^(2n-2) is integrated exactly: 2/(2n-1).
            let d = 2 * n - 2;
            let v: f64 = r
                .nodes
                .iter()
                .zip(&r.weights)
                .map(|(x, w)| w * x.powi(d as i32))
                .sum();
            assert!((v - 2.0 / (d as f64 + 1.0)).abs() < 1e-14, "n={n}");
        }
        // ∫_0^1 e^x dx = e − 1 with 10 points to full precision.
        let (x, w) = Rule::legendre(10).mapped(0.0, 1.0);
        let v: f64 = x.iter().zip(&w).map(|(x, w)| w * x.exp()).sum();
        assert!((v - (std::f64::consts::E - 1.0)).abs() < 1e-15);
    }

    #[test]
    fn hermite_reproduces_normal_moments() {
        for n in [1usize, 4, 10, 20, 40] {
            let r = Rule::hermite(n);
            let total: f64 = r.weights.iter().sum();
            assert!((total - 1.0).abs() < 1e-14, "n={n}");
            // E[Z^2k] = (2k−1)!! exact up to degree 2n−1.
            let mut double_fact = 1.0;
            for k in 1..n.min(8) {
                double_fact *= (2 * k - 1) as f64;
                let m: f64 = r
                    .nodes
                    .iter()
                    .zip(&r.weights)
                    .map(|(x, w)| w * x.powi(2 * k as i32))
                    .sum();
                assert!((m / double_fact - 1.0).abs() < 1e-12, "n={n} k={k}: {m}");
            }
        }
        // E[cos Z] = e^{-1/2}.
        let r = Rule::hermite(24);
        let v: f64 = r
            .nodes
            .iter()
            .zip(&r.weights)
            .map(|(x, w)| w * x.cos())
            .sum();
        assert!((v - (-0.5f64).exp()).abs() < 1e-15);
    }

    #[test]
    fn rules_are_exactly_symmetric() {
        let r = Rule::legendre(9);
        for i in 0..9 {
            assert_eq!(r.nodes[i], -r.nodes[8 - i]);
            assert_eq!(r.weights[i], r.weights[8 - i]);
        }
        assert_eq!(Rule::legendre(0).len(), 1);
    }

    #[test]
    fn nodes_agree_with_golub_welsch_eigenvalues() {
        use nalgebra::DMatrix;
        for (family, n) in [
            (Family::Legendre, 7usize),
            (Family::Legendre, 40),
            (Family::Hermite, 5),
            (Family::Hermite, 28),
            (Family::Hermite, 60),
        ] {
            let mut jacobi = DMatrix::<f64>::zeros(n, n);
            for k in 1..n {
                let b = family.b(k);
                jacobi[(k, k - 1)] = b;
                jacobi[(k - 1, k)] = b;
            }
            let mut eig: Vec<f64> = jacobi
                .symmetric_eigen()
                .eigenvalues
                .iter()
                .copied()
                .collect();
            eig.sort_by(f64::total_cmp);
            let rule = Rule::build(family, n);
            for (a, b) in rule.nodes.iter().zip(&eig) {
                assert!((a - b).abs() < 1e-12 * (1.0 + b.abs()), "n={n}: {a} vs {b}");
            }
        }
    }
}
