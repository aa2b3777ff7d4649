//! Every signal of the fixed-point datapath, declared once.
//!
//! This list is the table of `docs/fpga-datapath.md`, row for row (a test holds
//! the two equal). Each signal is a marker type; values are [`Fx<Signal>`](super::q::Fx).

use crate::fpga::datapath::formats::{QFormat, Round, Signal, SignalSpec};

macro_rules! signals {
    ($( $ty:ident = $name:literal : $sgn:ident ($w:literal, $f:literal), $round:ident, $stage:literal, $doc:literal; )*) => {
        #[allow(non_camel_case_types)]
        #[derive(Clone, Copy, Debug, PartialEq, Eq)]
        enum Id { $($ty),* }
        $(
            #[doc = concat!("Signal `", $name, "`: ", $doc)]
            #[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
            pub struct $ty;
            impl Signal for $ty {
                const SPEC: SignalSpec = SignalSpec {
                    name: $name,
                    format: QFormat { signed: signals!(@signed $sgn), width: $w, frac: $f },
                    round: Round::$round,
                    stage: $stage,
                    doc: $doc,
                };
                const INDEX: usize = Id::$ty as usize;
            }
        )*
        /// Every declared signal, in table order.
        pub const SIGNALS: &[SignalSpec] = &[ $( <$ty as Signal>::SPEC ),* ];
    };
    (@signed s) => { true };
    (@signed u) => { false };
}

signals! {
    Pix = "pix": u(16, 0), Exact, "stream", "stream pixel (input clamped and shifted to the stream width B ≤ 16)";
    BgLevel = "bg_level": u(16, 0), Exact, "stream", "frame background: median of the lane-0 histogram";
    BgMad = "bg_mad": u(16, 0), Exact, "stream", "median absolute deviation of the histogram";
    Threshold = "threshold": u(17, 0), Exact, "stream", "T of eq. (1): global, frame-adaptive (b + max(⌈k·1.4826·MAD⌉, min contrast)) or per pixel from the mesh (clamped to [1, 2^17 − 1])";
    MeshLevel = "mesh_level": u(16, 0), Exact, "stream.mesh", "tile background: the median of the tile's sub-grid samples";
    MeshNoise = "mesh_noise": u(20, 4), Exact, "stream.mesh", "tile noise σ: √(π/2)·mean(mesh_level − x) below the median (clipped black: 84.13 % quantile − mesh_level)";
    MeshThr = "mesh_thr": u(17, 0), Exact, "stream.mesh", "tile-centre threshold mesh_level + max(⌈k_q8·mesh_noise/4096⌉, floor), saturating";
    ThrAcc = "thr_acc": s(36, 16), Exact, "stream.mesh", "bilinear sum Σ f_x·f_y·mesh_thr of a pixel's threshold (weights Q.8, |·| < 2^19)";
    NmsWsum = "nms_wsum": u(40, 0), Exact, "nms", "Σω of a cluster (eq. 5 denominator)";
    NmsWxsum = "nms_wxsum": u(56, 0), Exact, "nms", "Σω·x (or Σω·y) of a cluster";
    Seed = "seed": s(26, 8), HalfUp, "nms", "seed / predicted position, x or y (NMS output, ROI placement input)";
    RingS0 = "ring_s0": u(24, 0), Exact, "roi.background", "Σpix over the ring around the ROI";
    RingSu = "ring_su": s(30, 0), Exact, "roi.background", "Σpix·u₂ (or Σpix·v₂) over the ring, u₂ in half pixels from the ring centre";
    BgPlane = "bg_plane": s(46, 24), Exact, "roi.background", "ring_s0·R₀ + (ring_su·u₂ + ring_sv·v₂)·R₁: the ring plane at a ROI pixel";
    BgPix = "bg_pix": s(18, 0), HalfUp, "roi.background", "per-pixel background of the fit (the plane rounded, or bg_level)";
    Diff = "diff": s(18, 0), Exact, "fit.sample", "pix − bg_pix";
    LnQ16 = "ln_q16": u(21, 16), Exact, "fit.sample", "e·ln2 + LUT(mantissa) before rounding";
    Y = "y": u(17, 13), HalfUp, "fit.sample", "fit sample: ln(I − b), or I·2^(13−B) for the intensity model";
    M0 = "m0": u(23, 0), Exact, "fit.sigma", "Σ(I − b)₊ over the ROI (second moment, centroid, flux)";
    M2 = "m2": u(44, 14), Exact, "fit.sigma", "Σ(I − b)₊·d² about the seed";
    GreyS1 = "grey_s1": u(23, 0), Exact, "fit.sigma", "ΣI over the ROI (eq. 19)";
    GreyS2 = "grey_s2": u(39, 0), Exact, "fit.sigma", "ΣI² over the ROI (eq. 19)";
    GreyVarN2 = "grey_var_n2": u(46, 0), Exact, "fit.sigma", "n·ΣI² − (ΣI)² = n²·σ² of eq. (19)";
    Kappa = "kappa": u(26, 24), TowardZero, "fit.sigma", "κ = 1/σ² of the weights (divider output or −2a₃), clamped";
    KappaL2e = "kappa_l2e": u(27, 24), HalfUp, "fit.weight", "κ·log₂e";
    Wc = "wc": s(16, 12), HalfUp, "fit.weight", "weight centre relative to the LUT origin (seed, then the last centre), ±8 px";
    Du = "du": s(17, 12), Exact, "fit.weight", "u_i − c";
    Du2 = "du2": u(23, 14), HalfUp, "fit.weight", "(u_i − c)²";
    ZExp = "z_exp": u(22, 16), HalfUp, "fit.weight", "exponent (u_i − c)²·κ·log₂e of 2^−z (saturates at 64: weight 0)";
    W1 = "w1": u(17, 16), Floor, "fit.weight", "1-D weight 2^−z = LUT(frac z) >> ⌊z⌋";
    W2 = "w2": u(17, 16), HalfUp, "fit.weight", "2-D weight W = w1(u)·w1(v) (= w² of eq. 17)";
    MAcc = "m_acc": s(36, 20), Exact, "fit.accumulate", "normal-matrix entry Σ W·u^p v^q (exact)";
    WPhi = "wphi": s(24, 18), Exact, "fit.accumulate", "W·φ_a (exact)";
    RAcc = "r_acc": s(48, 31), Exact, "fit.accumulate", "right-hand side Σ W·φ_a·y (exact, one 48-bit DSP accumulator)";
    LdlE = "ldl_e": s(35, 22), HalfUp, "fit.solve", "LDLᵀ column entry E_ij = M_ij − Σ L_ik E_jk";
    LdlD = "ldl_d": u(34, 22), Exact, "fit.solve", "pivot D_j = E_jj (must be > 0)";
    LdlRecip = "ldl_recip": u(34, 22), TowardZero, "fit.solve", "1/D_j from the divider (2^44 / D_j)";
    LdlL = "ldl_l": s(35, 22), HalfUp, "fit.solve", "L_ij = E_ij·(1/D_j)";
    LdlZ = "ldl_z": s(35, 22), HalfUp, "fit.solve", "forward substitution z = L⁻¹r";
    LdlY = "ldl_y": s(35, 22), HalfUp, "fit.solve", "z_i·(1/D_i)";
    Coef = "coef": s(35, 22), HalfUp, "fit.solve", "coefficients a₀..a₅ (back substitution)";
    Det = "det": s(52, 44), Exact, "fit.centre", "Δ = 4a₃a₅ − a₄²";
    NumUv = "num_uv": s(52, 44), Exact, "fit.centre", "a₄a₂ − 2a₅a₁ (or a₄a₁ − 2a₃a₂)";
    CentreUv = "centre_uv": s(24, 12), TowardZero, "fit.centre", "u*, v* of eq. (15) from the divider, ±2048 px";
    CenSx = "cen_sx": u(26, 0), Exact, "fit.fallback", "Σ(I − b)₊·i (fallback centroid numerator)";
    Pos = "pos": s(24, 10), HalfUp, "output", "reported centre, frame coordinates, x or y";
    KalP = "kal_p": s(24, 10), HalfUp, "kalman", "α-β filter position";
    KalV = "kal_v": s(20, 10), HalfUp, "kalman", "α-β filter velocity, px/frame";
    KalE = "kal_e": s(25, 10), Exact, "kalman", "innovation e = z − p⁻";
}

/// Number of declared signals.
pub const SIGNAL_COUNT: usize = SIGNALS.len();

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_indices_match() {
        for (i, s) in SIGNALS.iter().enumerate() {
            assert!(
                SIGNALS[i + 1..].iter().all(|o| o.name != s.name),
                "duplicate {}",
                s.name
            );
            assert!(s.format.width <= 63 && s.format.width > s.format.frac.saturating_sub(1));
        }
        assert_eq!(<Pix as Signal>::INDEX, 0);
        assert_eq!(SIGNALS[<KalE as Signal>::INDEX].name, "kal_e");
    }
}
