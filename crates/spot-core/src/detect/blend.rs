//! Stage 7 of the detector: the blend test. A component that holds two maxima
//! separated by a dip is two spots run together; it is flagged `CROWDED` (not
//! split) and the number of maxima is reported with the candidate.

use crate::error::{Error, check};
use crate::geom::Rect;
use crate::image::{ImageView, Pixel};

/// Parameters of the blend test (key `detector.blend`).
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct BlendParams {
    /// Two maxima of a component are separate spots when the smoothed profile
    /// between them dips below the lower one by more than this fraction of its
    /// height above the background (and by more than 5σ of the noise of a 3×3
    /// binomial mean, so noise bumps in a bright spot's wings do not split it).
    /// 0..=1, default 0.25. 1 disables the test.
    pub dip: f64,
}

impl Default for BlendParams {
    fn default() -> Self {
        BlendParams { dip: 0.25 }
    }
}

impl BlendParams {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), Error> {
        check::in_range("blend.dip", self.dip, 0.0, 1.0)
    }

    /// Whether the test runs (`dip < 1`).
    pub fn enabled(&self) -> bool {
        self.dip < 1.0
    }
}

/// The buffers of the blend test.
#[derive(Clone, Debug, Default)]
pub(crate) struct BlendTest {
    /// The 3×3-smoothed cut-out minus the background, DN.
    local: Vec<f64>,
    /// Local maxima `(value, x, y)` in cut-out coordinates.
    maxima: Vec<(f64, usize, usize)>,
    /// The maxima found separate so far.
    kept: Vec<(f64, usize, usize)>,
}

impl BlendTest {
    /// Number of separate maxima in the cut-out `cut` of `view`: local maxima
    /// inside the component's box `bbox` of the 3×3-binomial-smoothed cut-out
    /// above the detection level `threshold + offset` over the background `bg`,
    /// merged when the straight path between them does not dip by `dip` of the
    /// lower one (and by 5σ of the 3×3 mean of the raw `noise`). All in DN.
    pub(crate) fn count_maxima<P: Pixel>(
        &mut self,
        view: ImageView<'_, P>,
        cut: Rect,
        bbox: Rect,
        bg: f64,
        threshold: f64,
        offset: f64,
        noise: f64,
        dip: f64,
    ) -> usize {
        let (cw, ch) = (cut.width, cut.height);
        if cw < 3 || ch < 3 {
            return 1;
        }
        self.smooth_cutout(view, cut, bg);
        let t = threshold + offset;
        // A dip must also be significant: 5σ of the 3×3 binomial mean of white
        // noise (gain 0.375), or noise bumps in a bright spot's wings split it.
        let noise3 = 5.0 * (noise * 0.375);
        let mut maxima = std::mem::take(&mut self.maxima);
        maxima.clear();
        // Maxima inside the component's box only: a blend is one component.
        let (bx0, by0) = ((bbox.x - cut.x).max(1), (bbox.y - cut.y).max(1));
        let (bx1, by1) = (
            (bbox.right() - cut.x).min(cw - 1),
            (bbox.bottom() - cut.y).min(ch - 1),
        );
        for y in by0..by1 {
            for x in bx0..bx1 {
                let v = self.local[y * cw + x];
                if v <= t {
                    continue;
                }
                let mut is_max = true;
                'n: for dy in 0..3 {
                    for dx in 0..3 {
                        if (dx, dy) != (1, 1) && self.local[(y + dy - 1) * cw + x + dx - 1] > v {
                            is_max = false;
                            break 'n;
                        }
                    }
                }
                if is_max {
                    maxima.push((v, x, y));
                }
            }
        }
        if maxima.len() < 2 {
            self.maxima = maxima;
            return 1;
        }
        maxima.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.2.cmp(&b.2)).then(a.1.cmp(&b.1)));
        maxima.truncate(16);
        let mut kept = std::mem::take(&mut self.kept);
        kept.clear();
        for &(v, x, y) in &maxima {
            let separate = kept.iter().all(|&(_, kx, ky)| {
                // Minimum along the straight path (sampled every ½ px).
                let (dx, dy) = (kx as f64 - x as f64, ky as f64 - y as f64);
                let steps = (2.0 * dx.abs().max(dy.abs())).ceil() as usize;
                let mut low = v;
                for s in 1..steps {
                    let f = s as f64 / steps as f64;
                    let sx = (x as f64 + f * dx).round() as usize;
                    let sy = (y as f64 + f * dy).round() as usize;
                    low = low.min(self.local[sy * cw + sx]);
                }
                // Below the background is no deeper than the background.
                let dip_depth = v - low.max(0.0);
                dip_depth > dip * v && dip_depth > noise3
            });
            if separate {
                kept.push((v, x, y));
            }
        }
        let n = kept.len().max(1);
        self.maxima = maxima;
        self.kept = kept;
        n
    }

    /// 3×3 binomial smoothing of the cut-out (replicated at its edges), minus
    /// the background `bg`, in DN, into `self.local`.
    fn smooth_cutout<P: Pixel>(&mut self, view: ImageView<'_, P>, cut: Rect, bg: f64) {
        let (cw, ch) = (cut.width, cut.height);
        self.local.clear();
        self.local.resize(cw * ch, 0.0);
        let at = |x: i64, y: i64| {
            let xx = x.clamp(0, cw as i64 - 1) as usize + cut.x;
            let yy = y.clamp(0, ch as i64 - 1) as usize + cut.y;
            view.get(xx, yy).to_f64()
        };
        for y in 0..ch as i64 {
            for x in 0..cw as i64 {
                let mut s = 0.0;
                for (dy, wy) in [(-1, 1.0), (0, 2.0), (1, 1.0)] {
                    for (dx, wx) in [(-1, 1.0), (0, 2.0), (1, 1.0)] {
                        s += wx * wy * at(x + dx, y + dy);
                    }
                }
                self.local[y as usize * cw + x as usize] = s / 16.0 - bg;
            }
        }
    }
}
