//! Stage 6 of the detector: the candidate windows. Each kept component gets a
//! cut-out — its bounding box grown by a margin that grows with the component,
//! clipped at the frame border (flagged `BORDER`) — and the background plane
//! over it; candidates whose cut-outs reach into a neighbour's box are flagged
//! `CROWDED`.

use crate::detect::background::BackgroundMesh;
use crate::error::{Error, check};
use crate::geom::Rect;
use crate::spot::Flags;

/// Parameters of the cut-outs (key `detector.cutout`).
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct CutoutParams {
    /// The cut-out is the component's bounding box grown on every side by
    /// `max(min_margin, scale · max(width, height) / 2)` px, at most
    /// `max_margin`: the wings of a spot reach further than its foreground.
    /// 0..=100, default 1.0 (a σ = 2 spot at 15–25 dB gets a window of about ±3.5σ).
    pub scale: f64,
    /// Smallest margin around the bounding box, px. 0..=1024, default 3.
    pub min_margin: usize,
    /// Largest margin around the bounding box, px (bounds the estimators' work
    /// on large components). `min_margin`..=4096, default 32.
    pub max_margin: usize,
}

impl Default for CutoutParams {
    fn default() -> Self {
        CutoutParams {
            scale: 1.0,
            min_margin: 3,
            max_margin: 32,
        }
    }
}

impl CutoutParams {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), Error> {
        check::in_range("cutout.scale", self.scale, 0.0, 100.0)?;
        check::int_in_range("cutout.min_margin", self.min_margin, 0, 1024)?;
        check::int_in_range("cutout.max_margin", self.max_margin, self.min_margin, 4096)
    }

    /// The cut-out around `bbox` in a `w × h` frame, and whether the frame's
    /// border clipped it.
    pub fn window(&self, bbox: Rect, w: usize, h: usize) -> (Rect, bool) {
        let half = 0.5 * bbox.width.max(bbox.height) as f64;
        let margin = ((self.scale * half).round() as usize).clamp(self.min_margin, self.max_margin);
        let cutout = bbox.expand_clamped(margin, w, h);
        let clipped = bbox.x < margin
            || bbox.y < margin
            || bbox.right() + margin > w
            || bbox.bottom() + margin > h;
        (cutout, clipped)
    }
}

/// One detected component, ready for an estimator.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Candidate {
    /// Bounding box of the component's foreground pixels (smoothed image).
    pub bbox: Rect,
    /// The cut-out to hand to an estimator (bbox plus margin, clipped to the frame).
    pub cutout: Rect,
    /// Foreground pixels.
    pub area: usize,
    /// Brightest raw pixel value of the component, DN.
    pub peak: u32,
    /// Column of the brightest pixel (first in reading order).
    pub peak_x: usize,
    /// Row of the brightest pixel.
    pub peak_y: usize,
    /// Σ (raw − background) over the foreground pixels, DN.
    pub flux: f64,
    /// Interpolated background at the cut-out's centre, DN.
    pub background: f64,
    /// Slope of the interpolated background across the cut-out along x, DN/px.
    pub gradient_x: f64,
    /// Slope along y, DN/px.
    pub gradient_y: f64,
    /// Pixels at or above the saturation level.
    pub saturated: usize,
    /// Separate maxima found by the blend test (1 for an isolated spot).
    pub maxima: usize,
    /// `SATURATED`, `BORDER`, `CROWDED`.
    pub flags: Flags,
}

/// The background plane over `cutout`: the mesh's value at its centre and the
/// mean slopes between its edges along x and y, `(DN, DN/px, DN/px)`.
pub(crate) fn background_plane(mesh: &BackgroundMesh, cutout: Rect) -> (f64, f64, f64) {
    let (xc, yc) = (
        cutout.x as f64 + 0.5 * (cutout.width as f64 - 1.0),
        cutout.y as f64 + 0.5 * (cutout.height as f64 - 1.0),
    );
    let background = mesh.at(xc, yc);
    let (x0, x1) = (cutout.x as f64, (cutout.right() - 1) as f64);
    let (y0, y1) = (cutout.y as f64, (cutout.bottom() - 1) as f64);
    let gradient_x = if x1 > x0 {
        (mesh.at(x1, yc) - mesh.at(x0, yc)) / (x1 - x0)
    } else {
        0.0
    };
    let gradient_y = if y1 > y0 {
        (mesh.at(xc, y1) - mesh.at(xc, y0)) / (y1 - y0)
    } else {
        0.0
    };
    (background, gradient_x, gradient_y)
}

/// Flags `CROWDED` every candidate whose cut-out reaches into another's box:
/// a neighbour's pixels inside the cut-out disturb every estimator. The
/// candidates are sorted by box (reading order), and cut-outs reach at most
/// `max_margin` beyond their box, which bounds the sweep.
pub(crate) fn flag_overlaps(candidates: &mut [Candidate], max_margin: usize) {
    let n = candidates.len();
    for i in 0..n {
        for j in i + 1..n {
            let (a, b) = (candidates[i], candidates[j]);
            if b.bbox.y >= a.bbox.bottom() + max_margin {
                break;
            }
            if a.cutout.intersect(&b.bbox).is_some() {
                candidates[i].flags.insert(Flags::CROWDED);
            }
            if b.cutout.intersect(&a.bbox).is_some() {
                candidates[j].flags.insert(Flags::CROWDED);
            }
        }
    }
}
