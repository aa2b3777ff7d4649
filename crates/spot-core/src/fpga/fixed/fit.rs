//! The surface fit in fixed point: [`crate::fpga::surface_fit`]'s algorithm, step
//! for step, on integers of the declared formats (`docs/fpga-datapath.md`).

use crate::fpga::datapath::audit::Audit;
use crate::fpga::datapath::q::Fx;
use crate::fpga::datapath::signals::*;
use crate::fpga::lut::{CoordLut, LN_LUT_BITS, LN2_Q16, MONOMIALS, Tables, normal_monomial};
use crate::fpga::nms::SEED_FRAC_BITS;
use crate::fpga::roi_fifo::RoiWindow;
use crate::fpga::surface_fit::{
    FallbackReason, FitModel, SigmaSource, SurfaceFitParams, centre_std,
};
use crate::spot::Flags;

/// log₂e with 24 fraction bits.
pub const LOG2E_Q24: i128 = 24_204_406; // round(1.4426950408889634 · 2^24)

/// Fraction bits of the solver's working format.
pub const SOLVE_FRAC: u32 = 22;
/// Fraction bits of the centre offsets and the weight centre.
pub const CENTRE_FRAC: u32 = 12;
/// Fraction bits of the reported position.
pub const POS_FRAC: u32 = 10;
/// Fraction bits of κ.
pub const KAPPA_FRAC: u32 = 24;
/// Relative pivot / Δ threshold, as a right shift: 2^−30 ≈ 9.3·10⁻¹⁰.
pub const DEGENERATE_SHIFT: u32 = 30;

/// The fit parameters resolved to register values once per pipeline.
#[derive(Clone, Debug, PartialEq)]
pub struct FixedFitConfig {
    /// The algorithm parameters (shared with the f64 reference).
    pub params: SurfaceFitParams,
    /// Stream width B.
    pub stream_bits: u32,
    /// κ clamp, lower bound (1/σ_max²), raw Q.24.
    pub kappa_lo: i128,
    /// κ clamp, upper bound (1/σ_min²), raw Q.24.
    pub kappa_hi: i128,
    /// κ of `sigma_init`, raw Q.24.
    pub kappa_init: i128,
    /// `max_offset` in Q.12.
    pub max_offset: i128,
}

impl FixedFitConfig {
    /// Converts the parameters to register values (round to nearest).
    pub fn new(params: &SurfaceFitParams, stream_bits: u32) -> Self {
        let k = |s: f64| ((1.0 / (s * s)) * (KAPPA_FRAC as f64).exp2()).round() as i128;
        FixedFitConfig {
            params: params.clone(),
            stream_bits,
            kappa_lo: k(params.sigma_max).max(1),
            kappa_hi: k(params.sigma_min),
            kappa_init: k(params.sigma_init),
            max_offset: (params.max_offset * (CENTRE_FRAC as f64).exp2()).round() as i128,
        }
    }

    /// κ clamped to `[kappa_lo, kappa_hi]`.
    pub fn clamp_kappa(&self, kappa: i128) -> i128 {
        kappa.clamp(self.kappa_lo, self.kappa_hi)
    }

    /// κ limits as f64 (the reference uses the same quantised bounds).
    pub fn kappa_bounds(&self) -> (f64, f64) {
        let s = (KAPPA_FRAC as f64).exp2();
        (self.kappa_lo as f64 / s, self.kappa_hi as f64 / s)
    }
}

/// Inputs of one fixed-point fit.
#[derive(Clone, Copy, Debug)]
pub struct FixedFitInput<'a> {
    /// ROI stream values, row-major.
    pub pixels: &'a [u32],
    /// The placed ROI.
    pub window: RoiWindow,
    /// Seed, raw seed format (8 fraction bits).
    pub seed_q: (i64, i64),
    /// Background of each ROI pixel (`bg_pix`), stream units, row-major.
    pub background: &'a [i32],
    /// Saturation level, stream units.
    pub saturation: u32,
    /// κ from the previous frame's ROI (eq. 19 path), raw Q.24.
    pub prev_kappa: Option<i64>,
}

/// Accumulators and solver outputs of one pass (golden vectors).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct PassRecord {
    /// κ_x, κ_y (raw Q.24) and the weight centre (raw Q.12) used.
    pub kappa: [i64; 2],
    /// Weight centre, raw Q.12.
    pub centre: [i64; 2],
    /// The 15 moment accumulators (raw, `m_acc`).
    pub moments: [i64; 15],
    /// The right-hand side (raw, `r_acc`).
    pub rhs: [i64; 6],
    /// Pivots D (raw, `ldl_d`); empty when the solve stopped early.
    pub pivots: Vec<i64>,
    /// Coefficients (raw, `coef`); empty when singular.
    pub coeffs: Vec<i64>,
    /// u*, v* (raw, `centre_uv`); empty when not computed.
    pub centre_uv: Vec<i64>,
}

/// Everything one fit recorded (golden vectors).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct FitRecord {
    /// The fit samples y (raw, `y`; 0 for unused pixels) and the use mask.
    pub samples: Vec<(bool, i64)>,
    /// One record per pass run.
    pub passes: Vec<PassRecord>,
}

/// The outcome of a fixed-point fit.
#[derive(Clone, Debug, PartialEq)]
pub struct FixedFitOutput {
    /// Centre column, raw `pos` (10 fraction bits).
    pub x_q: i64,
    /// Centre row, raw `pos`.
    pub y_q: i64,
    /// Flags (SATURATED, BORDER, FALLBACK, FIXED_POINT_CLIPPED).
    pub flags: Flags,
    /// Coefficients of the last pass, raw `coef` (22 fraction bits).
    pub coeffs: [i64; 6],
    /// κ used in the last pass (raw Q.24).
    pub kappa: [i64; 2],
    /// κ for the next frame's eq. (19) path, from this ROI's grey-level variance.
    pub kappa_next: i64,
    /// Σ(I − b)₊.
    pub flux: u64,
    /// max(I − b).
    pub peak: u64,
    /// Why it fell back.
    pub fallback_reason: Option<FallbackReason>,
    /// Host side, not a datapath signal: the 1σ uncertainty of the centre in
    /// pixels, computed in f64 from the readback of the last pass (normal matrix
    /// `m_acc`, coefficients, weights `w2` and samples `y`) by
    /// [`crate::fpga::surface_fit::centre_std`]; `None` for a fallback.
    pub std: Option<(f64, f64)>,
}

impl FixedFitOutput {
    /// The centre in pixels.
    pub fn position(&self) -> (f64, f64) {
        let s = (POS_FRAC as f64).exp2();
        (self.x_q as f64 / s, self.y_q as f64 / s)
    }
}

#[inline]
fn ln_q16(x: u32, ln: &[u32]) -> i128 {
    // x ≥ 1: x = 2^e·(1 + m); the mantissa's top 10 bits address the table and
    // the next 6 interpolate (x < 2^17, so 16 mantissa bits cover every input).
    let e = 31 - x.leading_zeros();
    let t = (u64::from(x) << 16) >> e;
    let f16 = (t - (1 << 16)) as u32;
    let k = (f16 >> (16 - LN_LUT_BITS)) as usize;
    let rem = i128::from(f16 & ((1 << (16 - LN_LUT_BITS)) - 1));
    let lo = i128::from(ln[k]);
    let hi = i128::from(ln[k + 1]);
    let interp = lo + (((hi - lo) * rem) >> (16 - LN_LUT_BITS));
    i128::from(e) * i128::from(LN2_Q16) + interp
}

/// One separable weight row `w1(i) = 2^−((u_i − c)²·κ·log₂e)`.
fn weight_row(
    lut_u2: &[i32],
    n: usize,
    c: Fx<Wc>,
    kappa: i128,
    tables: &Tables,
    audit: &mut Audit,
    out: &mut [i128; 7],
) {
    let kl = Fx::<KappaL2e>::narrow(kappa * LOG2E_Q24, 2 * 24, audit);
    for i in 0..n {
        // u_i in half pixels → Q.12.
        let u = i128::from(lut_u2[i]) << (CENTRE_FRAC - 1);
        let du = Fx::<Du>::exact(u - c.wide(), audit);
        let du2 = Fx::<Du2>::narrow(du.wide() * du.wide(), 2 * CENTRE_FRAC, audit);
        let z = Fx::<ZExp>::narrow(du2.wide() * kl.wide(), 14 + 24, audit);
        let zi = z.wide() >> 16;
        let w = if zi >= 17 {
            0
        } else {
            let idx = ((z.wide() & 0xffff) >> 8) as usize;
            i128::from(tables.exp2[idx]) >> zi
        };
        out[i] = Fx::<W1>::exact(w, audit).wide();
    }
}

/// The ROI's coordinates: its side, the LUT offsets of every column and row (half
/// pixels) and the LUT origin in frame half pixels.
struct RoiGeometry {
    n: usize,
    np: usize,
    u2: [i32; 7],
    v2: [i32; 7],
    origin2: (i128, i128),
}

impl RoiGeometry {
    fn new(w: &RoiWindow) -> Self {
        let n = w.rect.width;
        let mut u2 = [0i32; 7];
        let mut v2 = [0i32; 7];
        for i in 0..n {
            u2[i] = 2 * i as i32 - w.ref2_x as i32;
            v2[i] = 2 * i as i32 - w.ref2_y as i32;
        }
        RoiGeometry {
            n,
            np: n * n,
            u2,
            v2,
            origin2: (
                2 * w.rect.x as i128 + i128::from(w.ref2_x),
                2 * w.rect.y as i128 + i128::from(w.ref2_y),
            ),
        }
    }
}

/// Step 1's products: the fit samples and the sums over the ROI.
struct FixedSamples {
    /// Fit samples, raw `y`.
    y: [i128; 49],
    /// Which pixels the fit uses.
    usable: [bool; 49],
    /// `(I − b)₊` per pixel.
    dpos: [i128; 49],
    /// Usable pixels.
    count: usize,
    /// Saturated pixels.
    sat_count: usize,
    /// `Σ(I − b)₊` (`m0`).
    m0: i128,
    /// `ΣI`, `ΣI²` (eq. 19).
    s1: i128,
    s2: i128,
    /// `max(I − b)`.
    peak: i128,
}

/// Step 1: samples, flux, eq. (19) sums.
fn sample(
    input: &FixedFitInput<'_>,
    np: usize,
    cfg: &FixedFitConfig,
    tables: &Tables,
    audit: &mut Audit,
) -> FixedSamples {
    let params = &cfg.params;
    let sat = input.saturation;
    let mut s = FixedSamples {
        y: [0; 49],
        usable: [false; 49],
        dpos: [0; 49],
        count: 0,
        sat_count: 0,
        m0: 0,
        s1: 0,
        s2: 0,
        peak: 0,
    };
    for (k, &p) in input.pixels.iter().enumerate().take(np) {
        let p = Fx::<Pix>::exact(i128::from(p), audit).wide();
        let b = i128::from(input.background.get(k).copied().unwrap_or(0));
        let d = Fx::<Diff>::exact(p - b, audit).wide();
        s.dpos[k] = d.max(0);
        s.m0 = Fx::<M0>::exact(s.m0 + s.dpos[k], audit).wide();
        s.s1 = Fx::<GreyS1>::exact(s.s1 + p, audit).wide();
        s.s2 = Fx::<GreyS2>::exact(s.s2 + p * p, audit).wide();
        s.peak = s.peak.max(s.dpos[k]);
        s.sat_count += usize::from(p as u32 >= sat);
        let sat_ok = !params.exclude_saturated || (p as u32) < sat;
        let (ok, v) = match params.model {
            FitModel::Intensity => (sat_ok, Fx::<Y>::narrow(p, cfg.stream_bits, audit).wide()),
            FitModel::LogIntensity => {
                if sat_ok && d >= i128::from(params.log_floor) {
                    let l = Fx::<LnQ16>::exact(ln_q16(d as u32, &tables.ln), audit);
                    (true, Fx::<Y>::narrow(l.wide(), 16, audit).wide())
                } else {
                    (false, 0)
                }
            }
        };
        s.usable[k] = ok;
        s.y[k] = v;
        s.count += usize::from(ok);
    }
    s
}

/// κ for the next frame's eq. (19) path: `n² / (n·ΣI² − (ΣI)²)`, one divider
/// (truncating), clamped.
fn grey_kappa(s: &FixedSamples, np: usize, cfg: &FixedFitConfig, audit: &mut Audit) -> i64 {
    let npix = np as i128;
    let var_n2 = Fx::<GreyVarN2>::exact((npix * s.s2 - s.s1 * s.s1).max(0), audit).wide();
    let kappa_next = if var_n2 == 0 {
        cfg.kappa_hi
    } else {
        cfg.clamp_kappa(((npix * npix) << KAPPA_FRAC) / var_n2)
    };
    Fx::<Kappa>::exact(kappa_next, audit).raw()
}

/// The weight centre of the first pass: seed − origin, Q.12.
fn seed_centre(seed_q: (i64, i64), geom: &RoiGeometry, audit: &mut Audit) -> (Fx<Wc>, Fx<Wc>) {
    let to_c = |s: i64, o2: i128| {
        (i128::from(s) << (CENTRE_FRAC - SEED_FRAC_BITS)) - (o2 << (CENTRE_FRAC - 1))
    };
    (
        Fx::<Wc>::exact(to_c(seed_q.0, geom.origin2.0), audit),
        Fx::<Wc>::exact(to_c(seed_q.1, geom.origin2.1), audit),
    )
}

/// κ of the first pass (before the clamp), from the configured σ source.
fn initial_kappa(
    input: &FixedFitInput<'_>,
    cfg: &FixedFitConfig,
    geom: &RoiGeometry,
    s: &FixedSamples,
    c: (Fx<Wc>, Fx<Wc>),
    audit: &mut Audit,
) -> i128 {
    match cfg.params.sigma_source {
        SigmaSource::Fixed => cfg.kappa_init,
        SigmaSource::GreyStd => input.prev_kappa.map(i128::from).unwrap_or(cfg.kappa_init),
        SigmaSource::SecondMoment => {
            let n = geom.n;
            let mut du2 = [0i128; 7];
            let mut dv2 = [0i128; 7];
            for i in 0..n {
                let du = Fx::<Du>::exact(
                    (i128::from(geom.u2[i]) << (CENTRE_FRAC - 1)) - c.0.wide(),
                    audit,
                );
                du2[i] = Fx::<Du2>::narrow(du.wide() * du.wide(), 2 * CENTRE_FRAC, audit).wide();
                let dv = Fx::<Du>::exact(
                    (i128::from(geom.v2[i]) << (CENTRE_FRAC - 1)) - c.1.wide(),
                    audit,
                );
                dv2[i] = Fx::<Du2>::narrow(dv.wide() * dv.wide(), 2 * CENTRE_FRAC, audit).wide();
            }
            let mut m2 = 0i128;
            for k in 0..geom.np {
                m2 = Fx::<M2>::exact(m2 + s.dpos[k] * (du2[k % n] + dv2[k / n]), audit).wide();
            }
            if m2 > 0 {
                // κ = 2Σd / Σd·r² (m2 carries 14 fraction bits): one divider.
                ((2 * s.m0) << (KAPPA_FRAC + 14)) / m2
            } else {
                cfg.kappa_init
            }
        }
    }
}

/// What a fit knows once its samples are taken: enough to fall back.
struct Prepared<'a> {
    input: FixedFitInput<'a>,
    geom: RoiGeometry,
    s: FixedSamples,
    kappa_next: i64,
}

impl Prepared<'_> {
    /// The fallback: the centroid of `(I − b)₊`, rounded half up to Q.10; the
    /// seed when empty or when every pixel is saturated (a flat top carries no
    /// position).
    fn fallback(
        &self,
        reason: FallbackReason,
        coeffs: [i128; 6],
        kappa: (i128, i128),
        flags: Flags,
        audit: &mut Audit,
    ) -> FixedFitOutput {
        let (n, np) = (self.geom.n, self.geom.np);
        let (m0, seed_q, rect) = (self.s.m0, self.input.seed_q, self.input.window.rect);
        let (x_q, y_q) = if m0 == 0 || self.s.sat_count == np {
            let s = POS_FRAC - SEED_FRAC_BITS;
            (
                Fx::<Pos>::exact(i128::from(seed_q.0) << s, audit).raw(),
                Fx::<Pos>::exact(i128::from(seed_q.1) << s, audit).raw(),
            )
        } else {
            let (mut sx, mut sy) = (0i128, 0i128);
            for k in 0..np {
                sx = Fx::<CenSx>::exact(sx + self.s.dpos[k] * (k % n) as i128, audit).wide();
                sy = Fx::<CenSx>::exact(sy + self.s.dpos[k] * (k / n) as i128, audit).wide();
            }
            let q = |base: usize, s: i128| {
                let num = (base as i128 * m0 + s) << (POS_FRAC + 1);
                (num + m0) / (2 * m0)
            };
            (
                Fx::<Pos>::exact(q(rect.x, sx), audit).raw(),
                Fx::<Pos>::exact(q(rect.y, sy), audit).raw(),
            )
        };
        FixedFitOutput {
            x_q,
            y_q,
            flags: flags | Flags::FALLBACK,
            coeffs: coeffs.map(|v| v as i64),
            kappa: [kappa.0 as i64, kappa.1 as i64],
            kappa_next: self.kappa_next,
            flux: m0 as u64,
            peak: self.s.peak as u64,
            fallback_reason: Some(reason),
            std: None,
        }
    }
}

/// Steps 2–3 of one pass: the separable weights and the exact accumulation of
/// the normal matrix (`m_acc`, Q.20) and right-hand side (`r_acc`, Q.31).
/// Returns the weights `w2` of every used pixel (0 elsewhere), the 15 moments
/// and the right-hand side.
fn accumulate(
    prep: &Prepared<'_>,
    lut: &CoordLut,
    c: (Fx<Wc>, Fx<Wc>),
    kappa: (i128, i128),
    tables: &Tables,
    audit: &mut Audit,
) -> ([i128; 49], [i128; 15], [i128; 6]) {
    let (geom, s) = (&prep.geom, &prep.s);
    let n = geom.n;
    let mut wx = [0i128; 7];
    let mut wy = [0i128; 7];
    weight_row(&geom.u2, n, c.0, kappa.0, tables, audit, &mut wx);
    weight_row(&geom.v2, n, c.1, kappa.1, tables, audit, &mut wy);
    let mut w2s = [0i128; 49];
    let mut macc = [0i128; 15];
    let mut racc = [0i128; 6];
    for k in 0..geom.np {
        if !s.usable[k] {
            continue;
        }
        let wk = Fx::<W2>::narrow(wx[k % n] * wy[k / n], 32, audit).wide();
        w2s[k] = wk;
        let mono = &lut.mono[k];
        for (m, acc) in macc.iter_mut().enumerate() {
            *acc = Fx::<MAcc>::exact(*acc + wk * i128::from(mono[m]), audit).wide();
        }
        let phi = &lut.phi[k];
        for (a, acc) in racc.iter_mut().enumerate() {
            let wphi = Fx::<WPhi>::exact(wk * i128::from(phi[a]), audit).wide();
            *acc = Fx::<RAcc>::exact(*acc + wphi * s.y[k], audit).wide();
        }
    }
    debug_assert_eq!(MONOMIALS.len(), 15);
    (w2s, macc, racc)
}

/// Step 3b: the LDLᵀ solve of the normal equations (M in Q.20, r in Q.31,
/// working format Q.22, sums in Q.44). `None` at a pivot below the degenerate
/// threshold; the pivots met are recorded in `rec`.
fn ldlt_fixed(
    macc: &[i128; 15],
    racc: &[i128; 6],
    audit: &mut Audit,
    rec: &mut PassRecord,
) -> Option<[i128; 6]> {
    let f = SOLVE_FRAC;
    let mut e = [[0i128; 6]; 6];
    let mut l = [[0i128; 6]; 6];
    let mut rd = [0i128; 6];
    let scale = (0..6)
        .map(|i| macc[normal_monomial(i, i)])
        .max()
        .unwrap_or(0)
        << (f - 20);
    for j in 0..6 {
        for i in j..6 {
            let mut acc = macc[normal_monomial(i, j)] << (2 * f - 20);
            for k in 0..j {
                acc -= l[i][k] * e[j][k];
            }
            e[i][j] = Fx::<LdlE>::narrow(acc, 2 * f, audit).wide();
        }
        let d = e[j][j];
        if d <= (scale >> DEGENERATE_SHIFT).max(0) {
            return None;
        }
        let d = Fx::<LdlD>::exact(d, audit).wide();
        rec.pivots.push(d as i64);
        rd[j] = Fx::<LdlRecip>::exact((1i128 << (2 * f)) / d, audit).wide();
        for i in j + 1..6 {
            l[i][j] = Fx::<LdlL>::narrow(e[i][j] * rd[j], 2 * f, audit).wide();
        }
    }
    let mut z = [0i128; 6];
    for i in 0..6 {
        let mut acc = racc[i] << (2 * f - 31);
        for k in 0..i {
            acc -= l[i][k] * z[k];
        }
        z[i] = Fx::<LdlZ>::narrow(acc, 2 * f, audit).wide();
    }
    let mut a = [0i128; 6];
    for i in (0..6).rev() {
        let yi = Fx::<LdlY>::narrow(z[i] * rd[i], 2 * f, audit).wide();
        let mut acc = yi << f;
        for k in i + 1..6 {
            acc -= l[k][i] * a[k];
        }
        a[i] = Fx::<Coef>::narrow(acc, 2 * f, audit).wide();
    }
    rec.coeffs = a.iter().map(|&v| v as i64).collect();
    Some(a)
}

/// Step 4: the centre by eq. (15), `(u*, v*, Δ)`; the divider delivers Q.12
/// truncated to zero. `None` when Δ ≈ 0 (no isolated extremum).
fn centre_fixed(
    a: &[i128; 6],
    audit: &mut Audit,
    rec: &mut PassRecord,
) -> Option<(Fx<CentreUv>, Fx<CentreUv>, i128)> {
    let f = SOLVE_FRAC;
    let det = Fx::<Det>::exact(4 * a[3] * a[5] - a[4] * a[4], audit).wide();
    let nu = Fx::<NumUv>::exact(a[4] * a[2] - 2 * a[5] * a[1], audit).wide();
    let nv = Fx::<NumUv>::exact(a[4] * a[1] - 2 * a[3] * a[2], audit).wide();
    let thr = (a[0] * a[0]).max(1i128 << (2 * f)) >> DEGENERATE_SHIFT;
    if det.abs() <= thr {
        return None;
    }
    let u = Fx::<CentreUv>::exact((nu << CENTRE_FRAC) / det, audit);
    let v = Fx::<CentreUv>::exact((nv << CENTRE_FRAC) / det, audit);
    rec.centre_uv = vec![u.raw(), v.raw()];
    Some((u, v, det))
}

/// What the last pass left for the host-side uncertainty: its coefficients,
/// normal matrix and weights.
struct LastPass {
    coeffs: [i128; 6],
    macc: [i128; 15],
    w2s: [i128; 49],
}

/// Host side (f64, not datapath): the 1σ uncertainty of the centre from the
/// readback of the last pass ([`centre_std`]).
fn host_std(
    prep: &Prepared<'_>,
    lut: &CoordLut,
    last: &LastPass,
    result: (Fx<CentreUv>, Fx<CentreUv>),
) -> Option<(f64, f64)> {
    let s = &prep.s;
    let af = last.coeffs.map(|v| v as f64 / (SOLVE_FRAC as f64).exp2());
    let mut m = [[0.0f64; 6]; 6];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, e) in row.iter_mut().enumerate().take(i + 1) {
            *e = last.macc[normal_monomial(i, j)] as f64 / (1u64 << 20) as f64;
        }
    }
    let ys = (Fx::<Y>::frac() as f64).exp2();
    let mut chi2 = 0.0;
    for k in 0..prep.geom.np {
        if s.usable[k] {
            let phi = lut.phi[k].map(|p| f64::from(p) / 4.0);
            let fit: f64 = phi.iter().zip(&af).map(|(p, a)| p * a).sum();
            let r = s.y[k] as f64 / ys - fit;
            chi2 += last.w2s[k] as f64 / 65536.0 * r * r;
        }
    }
    let cu = result.0.to_f64();
    let cv = result.1.to_f64();
    centre_std(&m, &af, cu, cv, chi2, s.count.saturating_sub(6))
}

/// Runs the fit in fixed point. `record`, when given, receives the samples and
/// every pass's accumulators and solver outputs.
pub fn fit_fixed(
    input: &FixedFitInput<'_>,
    cfg: &FixedFitConfig,
    tables: &Tables,
    audit: &mut Audit,
    mut record: Option<&mut FitRecord>,
) -> FixedFitOutput {
    let params = &cfg.params;
    let w = input.window;
    let lut = CoordLut::for_window(&w);
    let overflow_mark = audit.total_overflows();
    let mut flags = Flags::NONE;
    flags.set_if(Flags::BORDER, w.clamped);
    flags.set_if(
        Flags::SATURATED,
        input.pixels.iter().any(|&p| p >= input.saturation),
    );
    let geom = RoiGeometry::new(&w);
    let s = sample(input, geom.np, cfg, tables, audit);
    if let Some(r) = record.as_deref_mut() {
        r.samples = (0..geom.np).map(|k| (s.usable[k], s.y[k] as i64)).collect();
        r.passes.clear();
    }
    let kappa_next = grey_kappa(&s, geom.np, cfg, audit);
    let mut c = seed_centre(input.seed_q, &geom, audit);
    let c0 = (c.0.wide(), c.1.wide());
    let k0 = initial_kappa(input, cfg, &geom, &s, c, audit);
    let k0 = Fx::<Kappa>::exact(cfg.clamp_kappa(k0), audit).wide();
    let prep = Prepared {
        input: *input,
        geom,
        s,
        kappa_next,
    };
    let mut kappa = (k0, k0);
    let mut coeffs = [0i128; 6];
    if prep.s.count < 6 {
        return prep.fallback(FallbackReason::FewPixels, coeffs, kappa, flags, audit);
    }

    let mut result = (Fx::<CentreUv>::ZERO, Fx::<CentreUv>::ZERO);
    let mut last = LastPass {
        coeffs,
        macc: [0; 15],
        w2s: [0; 49],
    };
    for pass in 0..params.passes {
        let mut rec = PassRecord {
            kappa: [kappa.0 as i64, kappa.1 as i64],
            centre: [c.0.raw(), c.1.raw()],
            ..PassRecord::default()
        };
        let (w2s, macc, racc) = accumulate(&prep, &lut, c, kappa, tables, audit);
        rec.moments = macc.map(|v| v as i64);
        rec.rhs = racc.map(|v| v as i64);
        let solved = ldlt_fixed(&macc, &racc, audit, &mut rec);
        if let Some(a) = solved {
            coeffs = a;
        }
        let centre = solved.and_then(|a| centre_fixed(&a, audit, &mut rec));
        if let Some(r) = record.as_deref_mut() {
            r.passes.push(rec);
        }
        let Some(a) = solved else {
            return prep.fallback(FallbackReason::Singular, coeffs, kappa, flags, audit);
        };
        let Some((u, v, det)) = centre else {
            return prep.fallback(FallbackReason::NotAMaximum, coeffs, kappa, flags, audit);
        };
        // A saturated coefficient or centre is no answer: fall back, flagged.
        if audit.total_overflows() != overflow_mark {
            flags.insert(Flags::FIXED_POINT_CLIPPED);
            return prep.fallback(FallbackReason::Clipped, coeffs, kappa, flags, audit);
        }
        // Step 5: validity.
        if params.validity_checks {
            if !(det > 0 && a[3] < 0) {
                return prep.fallback(FallbackReason::NotAMaximum, coeffs, kappa, flags, audit);
            }
            if (u.wide() - c0.0).abs() > cfg.max_offset || (v.wide() - c0.1).abs() > cfg.max_offset
            {
                return prep.fallback(FallbackReason::OutOfRange, coeffs, kappa, flags, audit);
            }
        }
        result = (u, v);
        last = LastPass { coeffs, macc, w2s };
        // Step 6: next pass.
        if pass + 1 < params.passes {
            if params.recenter {
                c = (
                    Fx::<Wc>::exact(u.wide(), audit),
                    Fx::<Wc>::exact(v.wide(), audit),
                );
            }
            if params.model == FitModel::LogIntensity
                && params.sigma_from_fit
                && a[3] < 0
                && a[5] < 0
            {
                // κ = −2a (Q.22 → Q.24).
                let s = KAPPA_FRAC - SOLVE_FRAC;
                kappa = (
                    cfg.clamp_kappa((-2 * a[3]) << s),
                    cfg.clamp_kappa((-2 * a[5]) << s),
                );
            }
        }
    }
    if audit.total_overflows() != overflow_mark {
        flags.insert(Flags::FIXED_POINT_CLIPPED);
    }
    // Step 7: origin (half pixels) + u*, Q.12 → Q.10 (round half up).
    let origin2 = prep.geom.origin2;
    let px = (origin2.0 << (CENTRE_FRAC - 1)) + result.0.wide();
    let py = (origin2.1 << (CENTRE_FRAC - 1)) + result.1.wide();
    let std = host_std(&prep, &lut, &last, result);
    FixedFitOutput {
        x_q: Fx::<Pos>::narrow(px, CENTRE_FRAC, audit).raw(),
        y_q: Fx::<Pos>::narrow(py, CENTRE_FRAC, audit).raw(),
        flags,
        coeffs: coeffs.map(|v| v as i64),
        kappa: [kappa.0 as i64, kappa.1 as i64],
        kappa_next: prep.kappa_next,
        flux: prep.s.m0 as u64,
        peak: prep.s.peak as u64,
        fallback_reason: None,
        std,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fpga::lut::ln_mantissa_table;

    #[test]
    fn ln_is_accurate() {
        let t = ln_mantissa_table();
        let mut worst: f64 = 0.0;
        for x in 1u32..70000 {
            let got = ln_q16(x, &t) as f64 / 65536.0;
            worst = worst.max((got - (x as f64).ln()).abs());
        }
        assert!(worst < 4.0 / 65536.0, "worst ln error {worst}");
        assert_eq!(ln_q16(1, &t), 0);
        assert_eq!(ln_q16(2, &t), i128::from(LN2_Q16));
    }
}
