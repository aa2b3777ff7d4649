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
    let n = w.rect.width;
    let np = n * n;
    let lut = CoordLut::for_window(&w);
    let sat = input.saturation;
    let overflow_mark = audit.total_overflows();
    let mut flags = Flags::NONE;
    flags.set_if(Flags::BORDER, w.clamped);
    flags.set_if(Flags::SATURATED, input.pixels.iter().any(|&p| p >= sat));
    let mut u2 = [0i32; 7];
    let mut v2 = [0i32; 7];
    for i in 0..n {
        u2[i] = 2 * i as i32 - w.ref2_x as i32;
        v2[i] = 2 * i as i32 - w.ref2_y as i32;
    }

    // Step 1: samples, flux, eq. (19) sums.
    let mut y = [0i128; 49];
    let mut usable = [false; 49];
    let mut dpos = [0i128; 49];
    let mut count = 0usize;
    let mut sat_count = 0usize;
    let (mut m0, mut s1, mut s2, mut peak) = (0i128, 0i128, 0i128, 0i128);
    for (k, &p) in input.pixels.iter().enumerate().take(np) {
        let p = Fx::<Pix>::exact(i128::from(p), audit).wide();
        let b = i128::from(input.background.get(k).copied().unwrap_or(0));
        let d = Fx::<Diff>::exact(p - b, audit).wide();
        dpos[k] = d.max(0);
        m0 = Fx::<M0>::exact(m0 + dpos[k], audit).wide();
        s1 = Fx::<GreyS1>::exact(s1 + p, audit).wide();
        s2 = Fx::<GreyS2>::exact(s2 + p * p, audit).wide();
        peak = peak.max(dpos[k]);
        sat_count += usize::from(p as u32 >= sat);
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
        usable[k] = ok;
        y[k] = v;
        count += usize::from(ok);
    }
    if let Some(r) = record.as_deref_mut() {
        r.samples = (0..np).map(|k| (usable[k], y[k] as i64)).collect();
        r.passes.clear();
    }
    let clamp_k = |k: i128| k.clamp(cfg.kappa_lo, cfg.kappa_hi);
    let npix = np as i128;
    let var_n2 = Fx::<GreyVarN2>::exact((npix * s2 - s1 * s1).max(0), audit).wide();
    // κ = 1/σ² = n² / (n·ΣI² − (ΣI)²): one divider (truncating).
    let kappa_next = if var_n2 == 0 {
        cfg.kappa_hi
    } else {
        clamp_k(((npix * npix) << KAPPA_FRAC) / var_n2)
    };
    let kappa_next = Fx::<Kappa>::exact(kappa_next, audit).raw();

    // The weight centre: seed − origin, Q.12.
    let origin2 = (
        2 * w.rect.x as i128 + i128::from(w.ref2_x),
        2 * w.rect.y as i128 + i128::from(w.ref2_y),
    );
    let to_c = |s: i64, o2: i128| {
        (i128::from(s) << (CENTRE_FRAC - SEED_FRAC_BITS)) - (o2 << (CENTRE_FRAC - 1))
    };
    let mut c = (
        Fx::<Wc>::exact(to_c(input.seed_q.0, origin2.0), audit),
        Fx::<Wc>::exact(to_c(input.seed_q.1, origin2.1), audit),
    );
    let c0 = (c.0.wide(), c.1.wide());
    let k0 = match params.sigma_source {
        SigmaSource::Fixed => cfg.kappa_init,
        SigmaSource::GreyStd => input.prev_kappa.map(i128::from).unwrap_or(cfg.kappa_init),
        SigmaSource::SecondMoment => {
            let mut du2 = [0i128; 7];
            let mut dv2 = [0i128; 7];
            for i in 0..n {
                let du =
                    Fx::<Du>::exact((i128::from(u2[i]) << (CENTRE_FRAC - 1)) - c.0.wide(), audit);
                du2[i] = Fx::<Du2>::narrow(du.wide() * du.wide(), 2 * CENTRE_FRAC, audit).wide();
                let dv =
                    Fx::<Du>::exact((i128::from(v2[i]) << (CENTRE_FRAC - 1)) - c.1.wide(), audit);
                dv2[i] = Fx::<Du2>::narrow(dv.wide() * dv.wide(), 2 * CENTRE_FRAC, audit).wide();
            }
            let mut m2 = 0i128;
            for k in 0..np {
                m2 = Fx::<M2>::exact(m2 + dpos[k] * (du2[k % n] + dv2[k / n]), audit).wide();
            }
            if m2 > 0 {
                // κ = 2Σd / Σd·r² (m2 carries 14 fraction bits): one divider.
                ((2 * m0) << (KAPPA_FRAC + 14)) / m2
            } else {
                cfg.kappa_init
            }
        }
    };
    let k0 = Fx::<Kappa>::exact(clamp_k(k0), audit).wide();
    let mut kappa = (k0, k0);
    let mut coeffs = [0i128; 6];

    let fallback = |reason: FallbackReason,
                    coeffs: [i128; 6],
                    kappa: (i128, i128),
                    flags: Flags,
                    audit: &mut Audit| {
        // Centroid of (I − b)₊, rounded half up to Q.10; the seed when empty or
        // when every pixel is saturated (a flat top carries no position).
        let (x_q, y_q) = if m0 == 0 || sat_count == np {
            let s = POS_FRAC - SEED_FRAC_BITS;
            (
                Fx::<Pos>::exact(i128::from(input.seed_q.0) << s, audit).raw(),
                Fx::<Pos>::exact(i128::from(input.seed_q.1) << s, audit).raw(),
            )
        } else {
            let (mut sx, mut sy) = (0i128, 0i128);
            for k in 0..np {
                sx = Fx::<CenSx>::exact(sx + dpos[k] * (k % n) as i128, audit).wide();
                sy = Fx::<CenSx>::exact(sy + dpos[k] * (k / n) as i128, audit).wide();
            }
            let q = |base: usize, s: i128| {
                let num = (base as i128 * m0 + s) << (POS_FRAC + 1);
                (num + m0) / (2 * m0)
            };
            (
                Fx::<Pos>::exact(q(w.rect.x, sx), audit).raw(),
                Fx::<Pos>::exact(q(w.rect.y, sy), audit).raw(),
            )
        };
        FixedFitOutput {
            x_q,
            y_q,
            flags: flags | Flags::FALLBACK,
            coeffs: coeffs.map(|v| v as i64),
            kappa: [kappa.0 as i64, kappa.1 as i64],
            kappa_next,
            flux: m0 as u64,
            peak: peak as u64,
            fallback_reason: Some(reason),
            std: None,
        }
    };
    if count < 6 {
        return fallback(FallbackReason::FewPixels, coeffs, kappa, flags, audit);
    }

    let mut result = (Fx::<CentreUv>::ZERO, Fx::<CentreUv>::ZERO);
    // The last pass's weights and normal matrix (host readback for the uncertainty).
    let mut w2s = [0i128; 49];
    let mut macc = [0i128; 15];
    for pass in 0..params.passes {
        let mut rec = PassRecord {
            kappa: [kappa.0 as i64, kappa.1 as i64],
            centre: [c.0.raw(), c.1.raw()],
            ..PassRecord::default()
        };
        // Step 2: weights.
        let mut wx = [0i128; 7];
        let mut wy = [0i128; 7];
        weight_row(&u2, n, c.0, kappa.0, tables, audit, &mut wx);
        weight_row(&v2, n, c.1, kappa.1, tables, audit, &mut wy);
        // Step 3: accumulate (exact).
        macc = [0i128; 15];
        let mut racc = [0i128; 6];
        for k in 0..np {
            if !usable[k] {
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
                *acc = Fx::<RAcc>::exact(*acc + wphi * y[k], audit).wide();
            }
        }
        rec.moments = macc.map(|v| v as i64);
        rec.rhs = racc.map(|v| v as i64);
        debug_assert_eq!(MONOMIALS.len(), 15);
        // Step 3b: LDLᵀ (M in Q.20, r in Q.31, working format Q.22, sums in Q.44).
        let f = SOLVE_FRAC;
        let mut e = [[0i128; 6]; 6];
        let mut l = [[0i128; 6]; 6];
        let mut rd = [0i128; 6];
        let scale = (0..6)
            .map(|i| macc[normal_monomial(i, i)])
            .max()
            .unwrap_or(0)
            << (f - 20);
        let mut singular = false;
        'cols: for j in 0..6 {
            for i in j..6 {
                let mut acc = macc[normal_monomial(i, j)] << (2 * f - 20);
                for k in 0..j {
                    acc -= l[i][k] * e[j][k];
                }
                e[i][j] = Fx::<LdlE>::narrow(acc, 2 * f, audit).wide();
            }
            let d = e[j][j];
            if d <= (scale >> DEGENERATE_SHIFT).max(0) {
                singular = true;
                break 'cols;
            }
            let d = Fx::<LdlD>::exact(d, audit).wide();
            rec.pivots.push(d as i64);
            rd[j] = Fx::<LdlRecip>::exact((1i128 << (2 * f)) / d, audit).wide();
            for i in j + 1..6 {
                l[i][j] = Fx::<LdlL>::narrow(e[i][j] * rd[j], 2 * f, audit).wide();
            }
        }
        if singular {
            if let Some(r) = record.as_deref_mut() {
                r.passes.push(rec);
            }
            return fallback(FallbackReason::Singular, coeffs, kappa, flags, audit);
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
        coeffs = a;
        rec.coeffs = a.iter().map(|&v| v as i64).collect();
        // Step 4: centre by eq. (15); the divider delivers Q.12 truncated to zero.
        let det = Fx::<Det>::exact(4 * a[3] * a[5] - a[4] * a[4], audit).wide();
        let nu = Fx::<NumUv>::exact(a[4] * a[2] - 2 * a[5] * a[1], audit).wide();
        let nv = Fx::<NumUv>::exact(a[4] * a[1] - 2 * a[3] * a[2], audit).wide();
        let thr = (a[0] * a[0]).max(1i128 << (2 * f)) >> DEGENERATE_SHIFT;
        if det.abs() <= thr {
            if let Some(r) = record.as_deref_mut() {
                r.passes.push(rec);
            }
            return fallback(FallbackReason::NotAMaximum, coeffs, kappa, flags, audit);
        }
        let u = Fx::<CentreUv>::exact((nu << CENTRE_FRAC) / det, audit);
        let v = Fx::<CentreUv>::exact((nv << CENTRE_FRAC) / det, audit);
        rec.centre_uv = vec![u.raw(), v.raw()];
        if let Some(r) = record.as_deref_mut() {
            r.passes.push(rec);
        }
        // A saturated coefficient or centre is no answer: fall back, flagged.
        if audit.total_overflows() != overflow_mark {
            flags.insert(Flags::FIXED_POINT_CLIPPED);
            return fallback(FallbackReason::Clipped, coeffs, kappa, flags, audit);
        }
        // Step 5: validity.
        if params.validity_checks {
            if !(det > 0 && a[3] < 0) {
                return fallback(FallbackReason::NotAMaximum, coeffs, kappa, flags, audit);
            }
            if (u.wide() - c0.0).abs() > cfg.max_offset || (v.wide() - c0.1).abs() > cfg.max_offset
            {
                return fallback(FallbackReason::OutOfRange, coeffs, kappa, flags, audit);
            }
        }
        result = (u, v);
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
                let s = KAPPA_FRAC - f;
                kappa = (clamp_k((-2 * a[3]) << s), clamp_k((-2 * a[5]) << s));
            }
        }
    }
    if audit.total_overflows() != overflow_mark {
        flags.insert(Flags::FIXED_POINT_CLIPPED);
    }
    // Step 7: origin (half pixels) + u*, Q.12 → Q.10 (round half up).
    let px = (origin2.0 << (CENTRE_FRAC - 1)) + result.0.wide();
    let py = (origin2.1 << (CENTRE_FRAC - 1)) + result.1.wide();
    // Host side (f64, not datapath): the uncertainty from the readback.
    let std = {
        let af = coeffs.map(|v| v as f64 / (SOLVE_FRAC as f64).exp2());
        let mut m = [[0.0f64; 6]; 6];
        for (i, row) in m.iter_mut().enumerate() {
            for (j, e) in row.iter_mut().enumerate().take(i + 1) {
                *e = macc[normal_monomial(i, j)] as f64 / (1u64 << 20) as f64;
            }
        }
        let ys = (Fx::<Y>::frac() as f64).exp2();
        let mut chi2 = 0.0;
        for k in 0..np {
            if usable[k] {
                let phi = lut.phi[k].map(|p| f64::from(p) / 4.0);
                let fit: f64 = phi.iter().zip(&af).map(|(p, a)| p * a).sum();
                let r = y[k] as f64 / ys - fit;
                chi2 += w2s[k] as f64 / 65536.0 * r * r;
            }
        }
        let cu = result.0.to_f64();
        let cv = result.1.to_f64();
        centre_std(&m, &af, cu, cv, chi2, count.saturating_sub(6))
    };
    FixedFitOutput {
        x_q: Fx::<Pos>::narrow(px, CENTRE_FRAC, audit).raw(),
        y_q: Fx::<Pos>::narrow(py, CENTRE_FRAC, audit).raw(),
        flags,
        coeffs: coeffs.map(|v| v as i64),
        kappa: [kappa.0 as i64, kappa.1 as i64],
        kappa_next,
        flux: m0 as u64,
        peak: peak as u64,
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
