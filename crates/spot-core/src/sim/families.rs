//! The "as a stranger would" scene families: layouts of the frames that real
//! cameras give and today's methods find hard (close pairs, outlier pixels,
//! gradients and vignetting, structured backgrounds, 12-bit data in 16-bit
//! words, saturated small spots, spots at the borders, a crowded star field).
//!
//! [`crate::sim::scenarios`] names them, documents their defaults and draws
//! frame `i` from its seed; this module only lays out one frame's spots and
//! clutter from a layout generator and, after rendering, writes the outlier
//! pixels and the bit shift into the frame.

use crate::image::Frame;
use crate::sim::model::SpotSpec;
use crate::sim::rng::Rng;
use crate::sim::scene::Clutter;
use crate::sim::sensor::vignetting_factor;

/// FWHM of a Gaussian over its σ, `2√(2 ln 2)`.
pub const FWHM_PER_SIGMA: f64 = 2.354_820_045_030_949;

/// One family's fixed settings (the per-frame draws come from the layout rng).
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Family {
    /// Pairs of equal-σ Gaussians, one pair per cell.
    Pairs {
        sigma: f64,
        separation: f64,
        bright: f64,
        ratio: f64,
        cell: usize,
        cols: usize,
        count: usize,
    },
    /// Discs and small Gaussians on a jittered grid, with outlier pixels.
    HotPixels {
        full_scale: f64,
        cell: usize,
        hot: usize,
        dead: usize,
        cosmic: usize,
    },
    /// Small Gaussians and discs under a gradient and/or vignetting.
    Gradient {
        full_scale: f64,
        cell: usize,
        vignetting: f64,
    },
    /// Spots between rings, a streak and the wings of a beam.
    Structured { full_scale: f64, cell: usize },
    /// Gaussians at 12 bits, optionally shifted left.
    Depth {
        full_scale: f64,
        cell: usize,
        shift: u32,
    },
    /// Small Gaussians with clipped cores.
    SaturatedSmall { full_scale: f64, cell: usize },
    /// Spots 0–3 px from the edges and in the corners.
    Borders { full_scale: f64 },
    /// Groups of 2–5 stars, neighbours 4–16 px apart.
    StarField {
        sigma: f64,
        stars: usize,
        peak: (f64, f64),
    },
}

/// Centre of cell `k` of a grid with `cols` columns of side `cell` (on a pixel
/// boundary for an even side, like the papers' layouts).
fn cell_centre(k: usize, cols: usize, cell: usize) -> (f64, f64) {
    let c = |j: usize| (j * cell) as f64 + 0.5 * (cell as f64 - 1.0);
    (c(k % cols), c(k / cols))
}

impl Family {
    /// The spots and clutter of one frame of a `width × height` frame.
    pub(crate) fn layout(
        &self,
        rng: &mut Rng,
        width: usize,
        height: usize,
    ) -> (Vec<SpotSpec>, Vec<Clutter>) {
        let mut spots = Vec::new();
        let mut clutter = Vec::new();
        match *self {
            Family::Pairs {
                sigma,
                separation,
                bright,
                ratio,
                cell,
                cols,
                count,
            } => {
                for k in 0..count {
                    let (cx, cy) = cell_centre(k, cols, cell);
                    let (mx, my) = (
                        cx + rng.uniform_in(-0.5, 0.5),
                        cy + rng.uniform_in(-0.5, 0.5),
                    );
                    let t = rng.uniform_in(0.0, std::f64::consts::TAU);
                    let (dx, dy) = (0.5 * separation * t.cos(), 0.5 * separation * t.sin());
                    spots.push(SpotSpec::gaussian(mx - dx, my - dy, bright, sigma));
                    spots.push(SpotSpec::gaussian(mx + dx, my + dy, bright / ratio, sigma));
                }
            }
            Family::HotPixels {
                full_scale, cell, ..
            } => {
                let cols = width / cell;
                for k in 0..cols * (height / cell) {
                    let (cx, cy) = cell_centre(k, cols, cell);
                    let (x, y) = (
                        cx + rng.uniform_in(-4.0, 4.0),
                        cy + rng.uniform_in(-4.0, 4.0),
                    );
                    spots.push(if k % 2 == 0 {
                        SpotSpec::disc(x, y, 2.0 * full_scale, rng.uniform_in(10.0, 14.0), 0.6)
                    } else {
                        SpotSpec::gaussian(x, y, 0.6 * full_scale, rng.uniform_in(1.0, 1.5))
                    });
                }
            }
            Family::Gradient {
                full_scale,
                cell,
                vignetting,
            } => {
                let cols = width / cell;
                for k in 0..cols * (height / cell) {
                    let (cx, cy) = cell_centre(k, cols, cell);
                    let (x, y) = (
                        cx + rng.uniform_in(-4.0, 4.0),
                        cy + rng.uniform_in(-4.0, 4.0),
                    );
                    // The optics dim the spot as they dim the background.
                    let v = vignetting_factor(vignetting, x, y, width, height);
                    spots.push(if k % 2 == 0 {
                        SpotSpec::gaussian(x, y, 0.5 * full_scale * v, rng.uniform_in(1.0, 2.0))
                    } else {
                        SpotSpec::disc(x, y, 2.0 * full_scale * v, rng.uniform_in(8.0, 12.0), 0.6)
                    });
                }
            }
            Family::Structured { full_scale, cell } => Self::structured(
                rng,
                full_scale,
                cell,
                width,
                height,
                &mut spots,
                &mut clutter,
            ),
            Family::Depth {
                full_scale, cell, ..
            } => {
                let cols = width / cell;
                for k in 0..cols * (height / cell) {
                    let (cx, cy) = cell_centre(k, cols, cell);
                    let (x, y) = (
                        cx + rng.uniform_in(-0.5, 0.5),
                        cy + rng.uniform_in(-0.5, 0.5),
                    );
                    let a = rng.uniform_in(0.3, 0.8) * full_scale;
                    spots.push(SpotSpec::gaussian(x, y, a, rng.uniform_in(1.0, 2.0)));
                }
            }
            Family::SaturatedSmall { full_scale, cell } => {
                let cols = width / cell;
                for k in 0..cols * (height / cell) {
                    let (cx, cy) = cell_centre(k, cols, cell);
                    let (x, y) = (
                        cx + rng.uniform_in(-0.5, 0.5),
                        cy + rng.uniform_in(-0.5, 0.5),
                    );
                    let sigma = rng.uniform_in(4.0, 7.0) / 6.0;
                    let a = rng.uniform_in(1.5, 4.0) * full_scale;
                    spots.push(SpotSpec::gaussian(x, y, a, sigma));
                }
            }
            Family::Borders { full_scale } => {
                Self::borders(rng, full_scale, width, height, &mut spots)
            }
            Family::StarField { sigma, stars, peak } => {
                Self::star_field(rng, sigma, stars, peak, width, height, &mut spots)
            }
        }
        (spots, clutter)
    }

    /// 3×3 spots (Gaussians, a disc in the middle), two faint rings about the
    /// disc reaching between the spots, a streak along a gap and the wings of a
    /// beam centred just outside a random corner.
    fn structured(
        rng: &mut Rng,
        fs: f64,
        cell: usize,
        width: usize,
        height: usize,
        spots: &mut Vec<SpotSpec>,
        clutter: &mut Vec<Clutter>,
    ) {
        for k in 0..9 {
            let (cx, cy) = cell_centre(k, 3, cell);
            let (x, y) = (
                cx + rng.uniform_in(-4.0, 4.0),
                cy + rng.uniform_in(-4.0, 4.0),
            );
            spots.push(if k == 4 {
                SpotSpec::disc(x, y, 2.0 * fs, 12.0, 0.6)
            } else {
                SpotSpec::gaussian(x, y, 0.5 * fs, rng.uniform_in(1.2, 2.0))
            });
        }
        let centre = spots[4];
        // ~8 DN at 8 bits: ten times the background noise, a tenth of a spot.
        let faint = 8.0 * fs / 255.0;
        for radius in [0.25 * cell as f64, 0.42 * cell as f64] {
            clutter.push(Clutter::Ring {
                x: centre.x,
                y: centre.y,
                radius: radius + rng.uniform_in(-2.0, 2.0),
                width: 1.0,
                amplitude: faint,
            });
        }
        let gap = cell as f64 - 0.5;
        clutter.push(Clutter::Light {
            spec: SpotSpec {
                x: 1.5 * cell as f64 + rng.uniform_in(-10.0, 10.0),
                y: gap + rng.uniform_in(-3.0, 3.0),
                amplitude: 2.0 * faint,
                profile: crate::sim::model::Profile::EllipticalGaussian {
                    sigma_x: 0.18 * cell as f64,
                    sigma_y: 0.8,
                    theta: rng.uniform_in(-0.1, 0.1),
                },
            },
        });
        let corner = rng.below(4);
        let (bx, by) = (
            if corner & 1 == 0 {
                -30.0
            } else {
                width as f64 + 29.0
            },
            if corner & 2 == 0 {
                -30.0
            } else {
                height as f64 + 29.0
            },
        );
        clutter.push(Clutter::Light {
            spec: SpotSpec::gaussian(bx, by, 1.5 * fs, 0.3 * cell as f64),
        });
    }

    /// Four corner spots and three per edge, each centred 0–3 px inside the
    /// frame's outer edge (pixel 0 spans −½ … ½); Gaussians and discs alternate.
    fn borders(rng: &mut Rng, fs: f64, width: usize, height: usize, spots: &mut Vec<SpotSpec>) {
        let (w, h) = (width as f64, height as f64);
        let inset = |rng: &mut Rng, far: bool, size: f64| {
            let d = rng.uniform_in(0.0, 3.0);
            if far { size - 0.5 - d } else { -0.5 + d }
        };
        let mut places: Vec<(f64, f64)> = Vec::new();
        for c in 0..4 {
            let x = inset(rng, c & 1 == 1, w);
            let y = inset(rng, c & 2 == 2, h);
            places.push((x, y));
        }
        for j in 1..=3 {
            let along_x = j as f64 * w / 4.0 + rng.uniform_in(-4.0, 4.0);
            let along_y = j as f64 * h / 4.0 + rng.uniform_in(-4.0, 4.0);
            places.push((along_x, inset(rng, false, h)));
            places.push((along_x, inset(rng, true, h)));
            places.push((inset(rng, false, w), along_y));
            places.push((inset(rng, true, w), along_y));
        }
        for (k, (x, y)) in places.into_iter().enumerate() {
            spots.push(if k % 2 == 0 {
                SpotSpec::gaussian(x, y, 0.5 * fs, rng.uniform_in(1.2, 2.0))
            } else {
                SpotSpec::disc(x, y, 2.0 * fs, rng.uniform_in(6.0, 10.0), 0.6)
            });
        }
    }

    /// `stars` stars in groups of 2–5, one group per cell of a 10 × 10 grid:
    /// each new member 4–16 px from a random earlier one and ≥ 4 px from all,
    /// within 35 px of its cell centre (so groups are ≥ 30 px apart); peaks
    /// log-uniform in `peak`.
    fn star_field(
        rng: &mut Rng,
        sigma: f64,
        stars: usize,
        peak: (f64, f64),
        width: usize,
        height: usize,
        spots: &mut Vec<SpotSpec>,
    ) {
        let (cw, ch) = (width as f64 / 10.0, height as f64 / 10.0);
        let reach = (0.5 * cw.min(ch) - 16.0).max(4.0);
        let (lo, hi) = (peak.0.ln(), peak.1.ln());
        let mut k = 0;
        while spots.len() < stars && k < 100 {
            let (cx, cy) = (
                (k % 10) as f64 * cw + 0.5 * cw,
                (k / 10) as f64 * ch + 0.5 * ch,
            );
            k += 1;
            let remaining = stars - spots.len();
            let mut size = (2 + rng.below(4) as usize).min(remaining);
            // Never leave a lone star for the last group.
            if remaining - size == 1 {
                size = if size > 2 { size - 1 } else { size + 1 };
            }
            let start = spots.len();
            let first = (
                cx + rng.uniform_in(-15.0, 15.0),
                cy + rng.uniform_in(-15.0, 15.0),
            );
            let mut members = vec![first];
            let mut tries = 0;
            while members.len() < size && tries < 200 {
                tries += 1;
                let (px, py) = members[rng.below(members.len() as u64) as usize];
                let (d, t) = (
                    rng.uniform_in(4.0, 16.0),
                    rng.uniform_in(0.0, std::f64::consts::TAU),
                );
                let (x, y) = (px + d * t.cos(), py + d * t.sin());
                let inside = (x - cx).abs() <= reach && (y - cy).abs() <= reach;
                if inside && members.iter().all(|m| (m.0 - x).hypot(m.1 - y) >= 4.0) {
                    members.push((x, y));
                }
            }
            for (x, y) in members {
                let a = rng.uniform_in(lo, hi).exp();
                spots.push(SpotSpec::gaussian(x, y, a, sigma));
            }
            debug_assert!(spots.len() > start);
        }
    }

    /// Writes the family's outlier pixels (hot, dead, cosmic-ray tracks) and its
    /// bit shift into a rendered frame; `spots` are the frame's true spots (a
    /// quarter of the hot pixels land 3–10 px from one).
    pub(crate) fn post_process(&self, frame: &mut Frame, spots: &[SpotSpec], rng: &mut Rng) {
        match *self {
            Family::HotPixels {
                full_scale,
                hot,
                dead,
                cosmic,
                ..
            } => {
                let (w, h) = (frame.width(), frame.height());
                let fs = full_scale;
                let set = |frame: &mut Frame, x: i64, y: i64, v: f64| {
                    if x >= 0 && y >= 0 && (x as usize) < w && (y as usize) < h {
                        let v = v.clamp(0.0, fs);
                        match frame {
                            Frame::U8(i) => i.set(x as usize, y as usize, v as u8),
                            Frame::U16(i) => i.set(x as usize, y as usize, v as u16),
                        }
                    }
                };
                for k in 0..hot {
                    let (x, y) = if k % 4 == 0 && !spots.is_empty() {
                        let s = spots[rng.below(spots.len() as u64) as usize];
                        let (d, t) = (
                            rng.uniform_in(3.0, 10.0),
                            rng.uniform_in(0.0, std::f64::consts::TAU),
                        );
                        ((s.x + d * t.cos()).round(), (s.y + d * t.sin()).round())
                    } else {
                        (rng.below(w as u64) as f64, rng.below(h as u64) as f64)
                    };
                    set(frame, x as i64, y as i64, fs);
                }
                for _ in 0..dead {
                    let (x, y) = (rng.below(w as u64), rng.below(h as u64));
                    set(frame, x as i64, y as i64, 0.0);
                }
                for _ in 0..cosmic {
                    let (x0, y0) = (rng.uniform_in(0.0, w as f64), rng.uniform_in(0.0, h as f64));
                    let (len, t) = (
                        rng.uniform_in(2.0, 6.0),
                        rng.uniform_in(0.0, std::f64::consts::PI),
                    );
                    let thick = 1 + rng.below(3) as i64;
                    let deposit = rng.uniform_in(0.5, 1.0) * fs;
                    let (ux, uy) = (t.cos(), t.sin());
                    let steps = (2.0 * len).ceil() as usize;
                    for s in 0..=steps {
                        let along = len * s as f64 / steps as f64;
                        for q in 0..thick {
                            let off = q as f64 - 0.5 * (thick - 1) as f64;
                            let x = (x0 + along * ux - off * uy).round() as i64;
                            let y = (y0 + along * uy + off * ux).round() as i64;
                            let old = frame.view().get_checked(x, y).unwrap_or(0) as f64;
                            set(frame, x, y, (old + deposit).max(old));
                        }
                    }
                }
            }
            Family::Depth { shift, .. } if shift > 0 => {
                if let Frame::U16(i) = frame {
                    for v in i.as_mut_slice() {
                        *v <<= shift;
                    }
                }
            }
            _ => {}
        }
    }
}
