//! Otsu's threshold (paper 1 §3.1: "the Otsu-based binarisation … gives the
//! foreground/background threshold g").
//!
//! The histogram is exact for 8-bit data (256 bins of width 1). For 16-bit data
//! (12-, 14-, 16-bit cameras) it spans only the **data range** of the region,
//! `min ..= max`, in at most [`OtsuParams::max_bins`] bins of equal integer width
//! `ceil((max − min + 1) / max_bins)`: a 12-bit camera in a `u16` container keeps
//! bins of width 1, a full 16-bit range gets bins of width 16. The threshold `g`
//! is reported as a grey value: class 0 ("background") is every value `≤ g`.
//!
//! When the between-class variance is maximal over a run of thresholds (an
//! empty gap between two well separated modes, the usual case for saturated
//! spots on a dark background), the **middle** of the run is taken, not its first
//! bin as in OpenCV: `g` then sits half-way between the modes, which is what the
//! later stages (which scale by `g − background`) expect.
//!
//! ```
//! use spot_core::adaptive::threshold::{otsu, Histogram, OtsuParams};
//! use spot_core::image::ImageView;
//! // 60 background pixels at 10, 40 at 250.
//! let px: Vec<u8> = (0..100).map(|i| if i < 60 { 10 } else { 250 }).collect();
//! let view = ImageView::new(&px, 10, 10).unwrap();
//! let mut h = Histogram::new();
//! h.build(&view, &OtsuParams::default());
//! let r = otsu(&h).unwrap();
//! assert_eq!(r.threshold, 129.0); // middle of the tied run 10 ..= 249
//! assert_eq!((r.background, r.foreground), (10.0, 250.0));
//! ```

use crate::error::{Error, check};
use crate::image::{ImageView, Pixel};

/// Parameters of the Otsu stage.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct OtsuParams {
    /// Largest number of histogram bins (≥ 256). 8-bit data always uses 256 bins
    /// of width 1; 16-bit data uses the region's data range in at most this many
    /// bins. The paper works on 8-bit data (§4) and does not discuss it.
    pub max_bins: usize,
}

impl Default for OtsuParams {
    fn default() -> Self {
        OtsuParams { max_bins: 4096 }
    }
}

impl OtsuParams {
    /// The paper's behaviour (identical to the default on 8-bit data).
    pub fn paper_exact() -> Self {
        OtsuParams::default()
    }

    /// Checks the parameters.
    pub fn validate(&self) -> Result<(), Error> {
        check::int_in_range("otsu.max_bins", self.max_bins, 256, 65536)
    }
}

/// A grey-level histogram over a region, with bins of equal integer width.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Histogram {
    counts: Vec<u64>,
    lo: u32,
    bin_width: u32,
    total: u64,
}

impl Histogram {
    /// An empty histogram.
    pub fn new() -> Self {
        Histogram::default()
    }

    /// Rebuilds the histogram from every pixel of `view` (keeps the allocation).
    pub fn build<P: Pixel>(&mut self, view: &ImageView<'_, P>, params: &OtsuParams) {
        let (lo, hi) = if P::MAX_VALUE <= 255 {
            (0, 255)
        } else {
            let mut lo = u32::MAX;
            let mut hi = 0;
            for row in view.rows() {
                for &p in row {
                    let v = p.to_u32();
                    lo = lo.min(v);
                    hi = hi.max(v);
                }
            }
            (lo, hi)
        };
        let span = (hi - lo + 1) as usize;
        let max_bins = params.max_bins.max(256);
        let bw = span.div_ceil(max_bins).max(1);
        let nbins = span.div_ceil(bw);
        self.lo = lo;
        self.bin_width = bw as u32;
        self.counts.clear();
        self.counts.resize(nbins, 0);
        self.total = 0;
        if bw == 1 {
            for row in view.rows() {
                for &p in row {
                    self.counts[(p.to_u32() - lo) as usize] += 1;
                }
            }
        } else {
            for row in view.rows() {
                for &p in row {
                    self.counts[((p.to_u32() - lo) / bw as u32) as usize] += 1;
                }
            }
        }
        self.total = (view.width() * view.height()) as u64;
    }

    /// The counts per bin.
    pub fn counts(&self) -> &[u64] {
        &self.counts
    }

    /// Grey value of the lower edge of the first bin.
    pub fn lo(&self) -> u32 {
        self.lo
    }

    /// Width of every bin in grey values.
    pub fn bin_width(&self) -> u32 {
        self.bin_width
    }

    /// Number of pixels counted.
    pub fn total(&self) -> u64 {
        self.total
    }

    /// The representative grey value of bin `i` (its centre).
    pub fn bin_value(&self, i: usize) -> f64 {
        self.lo as f64 + i as f64 * self.bin_width as f64 + (self.bin_width as f64 - 1.0) * 0.5
    }

    /// The largest grey value that falls into bin `i`.
    pub fn bin_upper(&self, i: usize) -> u32 {
        self.lo + (i as u32 + 1) * self.bin_width - 1
    }
}

/// The result of Otsu's method on one region.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct OtsuResult {
    /// The threshold `g` in grey values: class 0 is every value `≤ g`, the
    /// foreground every value `> g`.
    pub threshold: f64,
    /// Mean of class 0 (the background level), grey values.
    pub background: f64,
    /// Mean of class 1 (the foreground level), grey values.
    pub foreground: f64,
    /// Fraction of the pixels in class 1.
    pub foreground_fraction: f64,
    /// The maximal between-class variance, grey values².
    pub between_variance: f64,
    /// The total variance of the region, grey values².
    pub total_variance: f64,
}

impl OtsuResult {
    /// `g − background`: the contrast scale the corrected thresholds use.
    pub fn contrast(&self) -> f64 {
        self.threshold - self.background
    }
}

/// Otsu's threshold of a histogram. `None` when fewer than two bins are occupied
/// (a uniform region has no threshold).
pub fn otsu(hist: &Histogram) -> Option<OtsuResult> {
    let counts = hist.counts();
    let total = hist.total() as f64;
    if counts.iter().filter(|&&c| c > 0).count() < 2 || total <= 0.0 {
        return None;
    }
    let mut sum_all = 0.0;
    let mut sum_sq = 0.0;
    for (i, &c) in counts.iter().enumerate() {
        let v = hist.bin_value(i);
        sum_all += c as f64 * v;
        sum_sq += c as f64 * v * v;
    }
    let mean_all = sum_all / total;
    let total_variance = (sum_sq / total - mean_all * mean_all).max(0.0);

    // Between-class variance for "class 0 = bins 0..=t".
    let mut best = -1.0f64;
    let (mut first, mut last) = (0usize, 0usize);
    let mut w0 = 0.0;
    let mut s0 = 0.0;
    for t in 0..counts.len() - 1 {
        let c = counts[t] as f64;
        w0 += c;
        s0 += c * hist.bin_value(t);
        let w1 = total - w0;
        if w0 <= 0.0 || w1 <= 0.0 {
            continue;
        }
        let m0 = s0 / w0;
        let m1 = (sum_all - s0) / w1;
        let sb = w0 * w1 * (m0 - m1) * (m0 - m1) / (total * total);
        // A tie (an empty gap between modes) repeats the same value bit for bit;
        // the tolerance only guards against rounding in the running sums.
        if sb > best * (1.0 + 1e-12) {
            best = sb;
            first = t;
            last = t;
        } else if sb >= best * (1.0 - 1e-12) {
            last = t;
        }
    }
    if best < 0.0 {
        return None;
    }
    let t = (first + last) / 2;
    let (mut w0, mut s0) = (0.0, 0.0);
    for (i, &c) in counts.iter().enumerate().take(t + 1) {
        w0 += c as f64;
        s0 += c as f64 * hist.bin_value(i);
    }
    let w1 = total - w0;
    Some(OtsuResult {
        threshold: hist.bin_upper(t) as f64,
        background: s0 / w0,
        foreground: (sum_all - s0) / w1,
        foreground_fraction: w1 / total,
        between_variance: best,
        total_variance,
    })
}

/// Convenience: builds a histogram of `view` and returns its Otsu threshold.
/// (Allocates; pipelines keep a [`Histogram`] and call [`otsu`].)
pub fn otsu_threshold<P: Pixel>(
    view: &ImageView<'_, P>,
    params: &OtsuParams,
) -> Option<OtsuResult> {
    let mut h = Histogram::new();
    h.build(view, params);
    otsu(&h)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Otsu by brute force over every integer threshold (reference).
    fn brute(values: &[u32]) -> f64 {
        let n = values.len() as f64;
        let mut best = (-1.0, 0u32);
        let lo = *values.iter().min().unwrap();
        let hi = *values.iter().max().unwrap();
        for g in lo..hi {
            let (a, b): (Vec<f64>, Vec<f64>) = (
                values
                    .iter()
                    .filter(|&&v| v <= g)
                    .map(|&v| v as f64)
                    .collect(),
                values
                    .iter()
                    .filter(|&&v| v > g)
                    .map(|&v| v as f64)
                    .collect(),
            );
            let ma = a.iter().sum::<f64>() / a.len() as f64;
            let mb = b.iter().sum::<f64>() / b.len() as f64;
            let sb = a.len() as f64 * b.len() as f64 * (ma - mb).powi(2) / (n * n);
            if sb > best.0 + 1e-9 {
                best = (sb, g);
            }
        }
        best.1 as f64
    }

    #[test]
    fn bimodal_with_noise_matches_brute_force() {
        // Two overlapping modes (no tie): the first-maximum brute force is exact.
        let mut values = Vec::new();
        let mut s = 12345u64;
        for i in 0..4000 {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let jitter = ((s >> 33) % 121) as i64 - 60;
            let base = if i % 5 == 0 { 170 } else { 70 };
            values.push((base + jitter) as u32);
        }
        let px: Vec<u8> = values.iter().map(|&v| v as u8).collect();
        let view = ImageView::new(&px, 80, 50).unwrap();
        let r = otsu_threshold(&view, &OtsuParams::default()).unwrap();
        assert_eq!(r.threshold, brute(&values));
        assert!(r.threshold > 90.0 && r.threshold < 150.0, "{r:?}");
    }

    #[test]
    fn u16_binned_range() {
        // 16-bit data spanning 1000..=60999: 60000 values in 4096 bins of width 15.
        let px: Vec<u16> = (0..10000u32)
            .map(|i| if i % 4 == 0 { 60999 } else { 1000 + (i % 7) } as u16)
            .collect();
        let view = ImageView::new(&px, 100, 100).unwrap();
        let mut h = Histogram::new();
        h.build(&view, &OtsuParams::default());
        assert_eq!(h.lo(), 1000);
        assert_eq!(h.bin_width(), 15);
        assert_eq!(h.counts().len(), 4000);
        let r = otsu(&h).unwrap();
        assert!(r.threshold > 20000.0 && r.threshold < 42000.0, "{r:?}");
        assert!((r.foreground_fraction - 0.25).abs() < 1e-12);
        // 12-bit data in a u16 container keeps bins of width 1.
        let px: Vec<u16> = (0..400u32)
            .map(|i| if i < 300 { 100 } else { 4095 })
            .collect();
        let view = ImageView::new(&px, 20, 20).unwrap();
        h.build(&view, &OtsuParams::default());
        assert_eq!(h.bin_width(), 1);
        assert_eq!(otsu(&h).unwrap().threshold, 2097.0);
    }

    #[test]
    fn uniform_region_has_no_threshold() {
        let px = [7u8; 25];
        let view = ImageView::new(&px, 5, 5).unwrap();
        assert!(otsu_threshold(&view, &OtsuParams::default()).is_none());
        let px = [65535u16; 1];
        let view = ImageView::new(&px, 1, 1).unwrap();
        assert!(otsu_threshold(&view, &OtsuParams::default()).is_none());
    }

    #[test]
    fn validate_rejects_few_bins() {
        assert!(OtsuParams { max_bins: 10 }.validate().is_err());
        assert!(OtsuParams::default().validate().is_ok());
    }
}
