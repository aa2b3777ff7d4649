//! Stage 5 of the detector: connected components of the foreground, and the
//! rejections that look at a component alone.
//!
//! Components are 8-connected, over the run-length encoded foreground rows of
//! [`super::threshold`] with a union–find on the runs; per component the area,
//! bounding box, peak, flux above background and saturated count are
//! accumulated from the raw pixels. A component is dropped for its area
//! (smaller than [`ComponentParams::min_area`] or larger than
//! [`ComponentParams::max_area`]) or as a **hot pixel**: its brightest pixel
//! stands more than [`ComponentParams::hot_pixel_ratio`] × above its brightest
//! 8-neighbour (a real spot never has a PSF narrower than ~1 px, for which the
//! ratio is ≤ 4.4).

use crate::detect::background::BackgroundMesh;
use crate::detect::threshold::Run;
use crate::error::{Error, check};
use crate::image::{ImageView, Pixel};

/// Parameters of the component rejections (key `detector.components`).
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct ComponentParams {
    /// Smallest component kept, in foreground pixels of the smoothed image
    /// (fewer are noise excursions that just crossed the threshold).
    /// ≥ 1, default 3.
    pub min_area: usize,
    /// Largest component kept, foreground pixels (larger ones are extended
    /// structures, not spots; they are reported in the trace notes).
    /// ≥ `min_area`, default 65536.
    pub max_area: usize,
    /// Hot-pixel rejection: a component whose brightest pixel stands more than
    /// this many times higher above the background than its brightest
    /// 8-neighbour is an isolated hot pixel and is dropped. 0 disables the test.
    /// ≥ 0, default 5 (a Gaussian PSF of σ = 0.5 px centred on a pixel gives 4.4).
    pub hot_pixel_ratio: f64,
}

impl Default for ComponentParams {
    fn default() -> Self {
        ComponentParams {
            min_area: 3,
            max_area: 65536,
            hot_pixel_ratio: 5.0,
        }
    }
}

impl ComponentParams {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), Error> {
        check::int_in_range("components.min_area", self.min_area, 1, usize::MAX)?;
        check::int_in_range(
            "components.max_area",
            self.max_area,
            self.min_area,
            usize::MAX,
        )?;
        check::non_negative("components.hot_pixel_ratio", self.hot_pixel_ratio)
    }

    /// Whether a component of `area` foreground pixels is kept.
    pub fn area_kept(&self, area: usize) -> bool {
        !(area < self.min_area || area > self.max_area)
    }
}

/// What one component accumulated over its runs.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Component {
    pub(crate) area: usize,
    pub(crate) x0: usize,
    pub(crate) y0: usize,
    pub(crate) x1: usize,
    pub(crate) y1: usize,
    pub(crate) peak: u32,
    pub(crate) peak_x: usize,
    pub(crate) peak_y: usize,
    pub(crate) flux: f64,
    pub(crate) saturated: usize,
}

/// The components of the last frame and the union–find that labels them.
#[derive(Clone, Debug, Default)]
pub(crate) struct ComponentLabels {
    /// Union–find parent of each run.
    parent: Vec<u32>,
    /// Component index of each root run (`u32::MAX` until seen).
    comp_of_root: Vec<u32>,
    comps: Vec<Component>,
    /// Component index of each run.
    run_comp: Vec<u32>,
}

impl ComponentLabels {
    /// The components, in order of their first run.
    pub(crate) fn components(&self) -> &[Component] {
        &self.comps
    }

    /// The component index of each run of the last [`ComponentLabels::label`].
    pub(crate) fn run_components(&self) -> &[u32] {
        &self.run_comp
    }

    /// Labels the `runs` (reading order) and accumulates each component's
    /// statistics from the raw pixels of `view`; `saturation` in DN.
    pub(crate) fn label<P: Pixel>(
        &mut self,
        runs: &[Run],
        view: ImageView<'_, P>,
        mesh: &BackgroundMesh,
        saturation: u32,
    ) {
        self.union(runs);
        self.accumulate(runs, view, mesh, saturation);
    }

    fn find(parent: &mut [u32], mut i: u32) -> u32 {
        while parent[i as usize] != i {
            let p = parent[i as usize];
            parent[i as usize] = parent[p as usize];
            i = p;
        }
        i
    }

    /// Union–find over the runs: runs in consecutive rows that overlap or touch
    /// diagonally are one component (8-connectivity).
    fn union(&mut self, runs: &[Run]) {
        let n = runs.len();
        self.parent.clear();
        self.parent.extend(0..n as u32);
        let mut prev_start = 0usize;
        let mut cur_start = 0usize;
        while cur_start < n {
            let y = runs[cur_start].y;
            let mut cur_end = cur_start;
            while cur_end < n && runs[cur_end].y == y {
                cur_end += 1;
            }
            let prev_valid = cur_start > 0 && runs[cur_start - 1].y + 1 == y;
            if prev_valid {
                let mut p = prev_start;
                for c in cur_start..cur_end {
                    let rc = runs[c];
                    while p < cur_start && runs[p].x1 + 1 < rc.x0 {
                        p += 1;
                    }
                    let mut q = p;
                    while q < cur_start && runs[q].x0 <= rc.x1 + 1 {
                        let a = Self::find(&mut self.parent, c as u32);
                        let b = Self::find(&mut self.parent, q as u32);
                        if a != b {
                            // Keep the smaller index as root: deterministic.
                            let (lo, hi) = (a.min(b), a.max(b));
                            self.parent[hi as usize] = lo;
                        }
                        q += 1;
                    }
                }
            }
            prev_start = cur_start;
            cur_start = cur_end;
        }
    }

    /// Accumulates per-component statistics from the runs and the raw pixels.
    fn accumulate<P: Pixel>(
        &mut self,
        runs: &[Run],
        view: ImageView<'_, P>,
        mesh: &BackgroundMesh,
        saturation: u32,
    ) {
        let n = runs.len();
        self.comp_of_root.clear();
        self.comp_of_root.resize(n, u32::MAX);
        self.comps.clear();
        self.run_comp.clear();
        for k in 0..n {
            let root = Self::find(&mut self.parent, k as u32) as usize;
            let id = if self.comp_of_root[root] == u32::MAX {
                self.comp_of_root[root] = self.comps.len() as u32;
                let r = runs[k];
                self.comps.push(Component {
                    area: 0,
                    x0: r.x0 as usize,
                    y0: r.y as usize,
                    x1: r.x1 as usize,
                    y1: r.y as usize,
                    peak: 0,
                    peak_x: r.x0 as usize,
                    peak_y: r.y as usize,
                    flux: 0.0,
                    saturated: 0,
                });
                self.comps.len() - 1
            } else {
                self.comp_of_root[root] as usize
            };
            self.run_comp.push(id as u32);
            let r = runs[k];
            let bg = mesh.at(0.5 * (r.x0 + r.x1) as f64, r.y as f64);
            let row = &view.row(r.y as usize)[r.x0 as usize..=r.x1 as usize];
            let c = &mut self.comps[id];
            let len = row.len();
            c.area += len;
            c.x0 = c.x0.min(r.x0 as usize);
            c.x1 = c.x1.max(r.x1 as usize);
            c.y1 = c.y1.max(r.y as usize);
            let mut sum = 0u64;
            for (i, p) in row.iter().enumerate() {
                let v = p.to_u32();
                sum += v as u64;
                c.saturated += (v >= saturation) as usize;
                if v > c.peak {
                    c.peak = v;
                    c.peak_x = r.x0 as usize + i;
                    c.peak_y = r.y as usize;
                }
            }
            c.flux += sum as f64 - bg * len as f64;
        }
    }
}

/// The hot-pixel test of [`ComponentParams::hot_pixel_ratio`]: whether the
/// component's peak stands more than `ratio` × higher above the background
/// `bg` than its brightest 8-neighbour, whose excess is floored at the raw
/// frame's `noise` σ (DN).
pub(crate) fn is_hot<P: Pixel>(
    view: ImageView<'_, P>,
    c: &Component,
    bg: f64,
    ratio: f64,
    noise: f64,
) -> bool {
    pixel_is_hot(view, c.peak_x, c.peak_y, bg, ratio, noise)
}

/// A spot in a component whose peak is a hot pixel (a hot pixel on a spot's
/// wing or next to it): the brightest pixel of the component's box that is
/// not itself hot, stands more than 4 noise σ above `bg` and has at least two
/// 4-neighbours above 2σ (a spot is wider than a pixel: the neighbours of a
/// 4σ peak of width σ ≥ 1 px hold ≥ 2.4σ; lone noise is not, and on the
/// one-sided noise of a clipped black level, where 4σ excursions are a hundred
/// times as common as for Gaussian noise, neighbours above 1σ are a coin toss).
/// Returns its `(value, x, y)`; `None` when the component is the hot pixel alone.
pub(crate) fn spot_beside_hot_peak<P: Pixel>(
    view: ImageView<'_, P>,
    c: &Component,
    bg: impl Fn(usize, usize) -> f64,
    ratio: f64,
    noise: f64,
) -> Option<(u32, usize, usize)> {
    let mut best: Option<(u32, usize, usize)> = None;
    for y in c.y0..=c.y1 {
        for x in c.x0..=c.x1 {
            let v = view.get(x, y).to_u32();
            let b = bg(x, y);
            if (v as f64 - b) <= 4.0 * noise || best.is_some_and(|(bv, _, _)| v <= bv) {
                continue;
            }
            let lit = [(-1i64, 0i64), (1, 0), (0, -1), (0, 1)]
                .iter()
                .filter_map(|&(dx, dy)| view.get_checked(x as i64 + dx, y as i64 + dy))
                .filter(|&n| n.to_f64() - b > 2.0 * noise)
                .count();
            if lit >= 2 && !pixel_is_hot(view, x, y, b, ratio, noise) {
                best = Some((v, x, y));
            }
        }
    }
    best
}

fn pixel_is_hot<P: Pixel>(
    view: ImageView<'_, P>,
    x: usize,
    y: usize,
    bg: f64,
    ratio: f64,
    noise: f64,
) -> bool {
    let (px, py) = (x as i64, y as i64);
    let mut nmax = f64::NEG_INFINITY;
    for dy in -1..=1 {
        for dx in -1..=1 {
            if dx == 0 && dy == 0 {
                continue;
            }
            if let Some(v) = view.get_checked(px + dx, py + dy) {
                nmax = nmax.max(v.to_f64());
            }
        }
    }
    if !nmax.is_finite() {
        return false; // a 1×1 frame: nothing to compare with
    }
    let peak = view.get(x, y).to_f64() - bg;
    // The neighbour's excess is floored at one noise σ so that a faint
    // spot whose neighbours sit in the noise is not called hot by chance.
    let neigh = (nmax - bg).max(noise).max(0.0);
    peak > ratio * neigh
}
