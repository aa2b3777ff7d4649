//! A frame's worth of spots, rendered through a [`Sensor`].
//!
//! [`Scene::expected_image`] is the noise-free mean (background, gradient and
//! spots, before clipping); [`Scene::render`] draws one noisy frame from it —
//! Poisson shot noise, Gaussian read noise, rounding, clipping at full scale, hot
//! pixels, per-frame flicker — into a [`Frame::U8`] or [`Frame::U16`] per
//! [`Sensor::storage`], together with the [`TruthRow`]s (including each spot's
//! Cramér–Rao bound).
//!
//! Only the spots' supports get model evaluations; the rest of the frame is the
//! background plus noise, generated row by row without an f64 frame buffer. A
//! 2432 × 2048 frame with 12 over-exposed discs renders in about 0.1 s (see the
//! `full_frame_render_time` test).
//!
//! The random draws happen in a fixed order — flicker, then every pixel in raster
//! order, then hot-pixel positions — so a seed reproduces a frame exactly.
//!
//! ```
//! use spot_core::sim::{model::SpotSpec, rng::Rng, scene::Scene, sensor::Sensor};
//! use spot_core::Frame;
//! let scene = Scene::new(64, 48).with_spots(vec![SpotSpec::gaussian(20.3, 30.8, 150.0, 1.5)]);
//! let (frame, truth) = scene.render(&Sensor::default(), &mut Rng::new(1)).unwrap();
//! let Frame::U8(img) = frame else { unreachable!() };
//! assert_eq!((img.width(), img.height()), (64, 48));
//! assert!(img.get(20, 31) > 100);
//! assert_eq!(truth.len(), 1);
//! assert!(truth[0].crlb_x > 0.0 && truth[0].crlb_x < 0.05);
//! ```

use crate::error::{Error, check};
use crate::image::{Frame, Image};
use crate::sim::crlb::{Crlb, CrlbParams, crlb_for_group, crlb_for_model};
use crate::sim::diffraction::{Diffraction, check_fft_size};
use crate::sim::model::{SpotModel, SpotSpec};
use crate::sim::rng::Rng;
use crate::sim::sensor::{RecordedDistribution, Sensor, Storage};
use crate::sim::truth::TruthRow;

/// Largest frame the simulator renders, pixels (8192 × 8192).
pub const MAX_PIXELS: usize = 1 << 26;

/// The spots of one frame and the optics around them.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Scene {
    /// Frame width, px.
    pub width: usize,
    /// Frame height, px.
    pub height: usize,
    /// The spots; their index is the truth `id`.
    pub spots: Vec<SpotSpec>,
    /// Defocus ringing applied to each spot's noise-free image (paper 1 eq. 31).
    pub diffraction: Option<Diffraction>,
    /// Relative per-frame amplitude std: every spot's amplitude is multiplied by
    /// `max(0, 1 + flicker · N(0, 1))`, one draw per frame (the LEDs of a target
    /// share a driver).
    pub flicker: Option<f64>,
    /// Light that is not a spot (rings, streaks, the wings of a beam): rendered
    /// into the frame, absent from the truth, treated as known background by the
    /// bounds.
    #[cfg_attr(feature = "serde", serde(default))]
    pub clutter: Vec<Clutter>,
    /// Bound spots whose supports overlap jointly ([`crlb_for_group`]: every
    /// position, amplitude and width of the group and one background free)
    /// instead of each alone. Off by default (the bound of an isolated spot).
    #[cfg_attr(feature = "serde", serde(default))]
    pub joint_bounds: bool,
}

/// Light in a frame that is not a spot: rendered, never in the truth, so a
/// detection on it is a false positive.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case", tag = "kind"))]
pub enum Clutter {
    /// Any spot model used as clutter: a streak (an elongated elliptical
    /// Gaussian), the wings of a large beam centred outside the frame.
    Light {
        /// The light's model.
        spec: SpotSpec,
    },
    /// A faint diffraction ring `amplitude · exp(−(r − radius)² / 2·width²)`,
    /// sampled 4 × 4 per pixel.
    Ring {
        /// Centre column, px.
        x: f64,
        /// Centre row, px.
        y: f64,
        /// Ring radius, px.
        radius: f64,
        /// Gaussian half-width of the ring, px (> 0).
        width: f64,
        /// Peak, DN above background.
        amplitude: f64,
    },
}

impl Clutter {
    /// The clutter's noise-free signal over the frame pixels it touches.
    fn patch(&self, fw: usize, fh: usize) -> Result<Option<Patch>, Error> {
        match self {
            Clutter::Light { spec } => {
                let model = SpotModel::new(spec)?;
                let Some(r) = spec.bounding_rect(fw, fh) else {
                    return Ok(None);
                };
                let mut data = vec![0.0; r.area()];
                model.render_window(r.x as i64, r.y as i64, r.width, r.height, &mut data)?;
                Ok(Some(Patch {
                    x0: r.x as i64,
                    y0: r.y as i64,
                    w: r.width,
                    h: r.height,
                    data,
                }))
            }
            &Clutter::Ring {
                x,
                y,
                radius,
                width,
                amplitude,
            } => {
                check::in_range("ring radius", radius, 0.0, 4096.0)?;
                check::in_range("ring width", width, 0.05, 100.0)?;
                check::in_range("ring amplitude", amplitude, 0.0, 1e12)?;
                check::in_range("ring x", x, -1e6, 1e6)?;
                check::in_range("ring y", y, -1e6, 1e6)?;
                let reach = radius + 6.0 * width + 1.0;
                let Some(r) = crate::geom::Rect::from_corners_clamped(
                    (x - reach).floor() as i64,
                    (y - reach).floor() as i64,
                    (x + reach).ceil() as i64,
                    (y + reach).ceil() as i64,
                    fw,
                    fh,
                ) else {
                    return Ok(None);
                };
                let mut data = vec![0.0; r.area()];
                for j in 0..r.height {
                    for i in 0..r.width {
                        let (px, py) = ((r.x + i) as f64, (r.y + j) as f64);
                        let mut acc = 0.0;
                        for sy in 0..4 {
                            for sx in 0..4 {
                                let dx = px - 0.375 + 0.25 * sx as f64 - x;
                                let dy = py - 0.375 + 0.25 * sy as f64 - y;
                                let d = (dx.hypot(dy) - radius) / width;
                                acc += libm::exp(-0.5 * d * d);
                            }
                        }
                        data[j * r.width + i] = amplitude * acc / 16.0;
                    }
                }
                Ok(Some(Patch {
                    x0: r.x as i64,
                    y0: r.y as i64,
                    w: r.width,
                    h: r.height,
                    data,
                }))
            }
        }
    }
}

/// One spot's noise-free signal on a patch of the frame (frame coordinates; may
/// extend past the borders).
struct Patch {
    x0: i64,
    y0: i64,
    w: usize,
    h: usize,
    data: Vec<f64>,
}

impl Scene {
    /// An empty scene (no spots, no diffraction, no flicker).
    pub fn new(width: usize, height: usize) -> Self {
        Scene {
            width,
            height,
            spots: Vec::new(),
            diffraction: None,
            flicker: None,
            clutter: Vec::new(),
            joint_bounds: false,
        }
    }

    /// The scene with `spots`.
    pub fn with_spots(mut self, spots: Vec<SpotSpec>) -> Self {
        self.spots = spots;
        self
    }

    /// Checks the frame size, every spot, the diffraction model and the flicker.
    pub fn validate(&self) -> Result<(), Error> {
        if self.width == 0 || self.height == 0 {
            return Err(Error::EmptyImage {
                width: self.width,
                height: self.height,
            });
        }
        if self
            .width
            .checked_mul(self.height)
            .is_none_or(|n| n > MAX_PIXELS)
        {
            return Err(Error::invalid(
                "width × height",
                format!("{}×{}", self.width, self.height),
                &format!("at most {MAX_PIXELS} pixels"),
            ));
        }
        for s in &self.spots {
            s.validate()?;
        }
        if let Some(d) = &self.diffraction {
            d.validate()?;
        }
        if let Some(f) = self.flicker {
            check::in_range("flicker", f, 0.0, 10.0)?;
        }
        Ok(())
    }

    /// The noise-free mean image (row-major, DN): background, gradient and every
    /// spot (diffracted if set), before clipping and without flicker.
    pub fn expected_image(&self, sensor: &Sensor) -> Result<Vec<f64>, Error> {
        self.validate()?;
        sensor.validate()?;
        let (w, h) = (self.width, self.height);
        let mut img = vec![0.0; w * h];
        for y in 0..h {
            for x in 0..w {
                img[y * w + x] = sensor.background_at(x as f64, y as f64, w, h);
            }
        }
        for p in self
            .patches(&self.spots)?
            .iter()
            .filter_map(|(_, p)| p.as_ref())
        {
            add_patch(p, w, h, |x, y, v| img[y * w + x] += v);
        }
        for p in self.clutter_patches()? {
            add_patch(&p, w, h, |x, y, v| img[y * w + x] += v);
        }
        Ok(img)
    }

    /// One noisy frame and its truth. See the [module docs](self).
    pub fn render(&self, sensor: &Sensor, rng: &mut Rng) -> Result<(Frame, Vec<TruthRow>), Error> {
        let (w, h) = (self.width, self.height);
        match sensor.storage {
            Storage::U8 => {
                let mut data = vec![0u8; 0];
                let truth = self.render_rows(sensor, rng, true, |row| {
                    // Rounded and clipped to full_scale ≤ 255 by render_rows.
                    data.extend(row.iter().map(|&v| v as u8));
                })?;
                let mut img = Image::from_vec(w, h, data)?;
                self.hot_pixels(sensor, rng, |x, y| img.set(x, y, sensor.full_scale as u8));
                Ok((Frame::U8(img), truth))
            }
            Storage::U16 => {
                let mut data = vec![0u16; 0];
                let truth = self.render_rows(sensor, rng, true, |row| {
                    data.extend(row.iter().map(|&v| v as u16));
                })?;
                let mut img = Image::from_vec(w, h, data)?;
                self.hot_pixels(sensor, rng, |x, y| img.set(x, y, sensor.full_scale as u16));
                Ok((Frame::U16(img), truth))
            }
        }
    }

    /// Like [`Scene::render`] but returns the recorded values as f64 (rounded only
    /// if [`Sensor::quantize`]), for studies of an unquantised sensor.
    pub fn render_f64(
        &self,
        sensor: &Sensor,
        rng: &mut Rng,
    ) -> Result<(Vec<f64>, Vec<TruthRow>), Error> {
        let mut data = Vec::new();
        let truth = self.render_rows(sensor, rng, sensor.quantize, |row| {
            data.extend_from_slice(row)
        })?;
        let w = self.width;
        let fs = sensor.full_scale as f64;
        self.hot_pixels(sensor, rng, |x, y| data[y * w + x] = fs);
        Ok((data, truth))
    }

    /// The truth rows (frame 0) of the scene's spots with their amplitudes scaled
    /// by `amplitude_scale` (flicker), without rendering.
    pub fn truth(&self, sensor: &Sensor, amplitude_scale: f64) -> Result<Vec<TruthRow>, Error> {
        self.validate()?;
        sensor.validate()?;
        let specs = self.scaled_specs(amplitude_scale);
        let patches = self.patches(&specs)?;
        Ok(self.truth_rows(sensor, &patches))
    }

    fn scaled_specs(&self, k: f64) -> Vec<SpotSpec> {
        self.spots
            .iter()
            .map(|s| SpotSpec {
                amplitude: s.amplitude * k,
                ..*s
            })
            .collect()
    }

    /// Renders rows of recorded values into `sink`, returning the truth. `round`:
    /// round to integers (always for integer frames, whatever `quantize` says).
    fn render_rows(
        &self,
        sensor: &Sensor,
        rng: &mut Rng,
        round: bool,
        mut sink: impl FnMut(&[f64]),
    ) -> Result<Vec<TruthRow>, Error> {
        self.validate()?;
        sensor.validate()?;
        let (w, h) = (self.width, self.height);
        if sensor.hot_pixels > w * h {
            return Err(Error::invalid(
                "hot_pixels",
                sensor.hot_pixels,
                &format!("at most the {} pixels of the frame", w * h),
            ));
        }
        let k = match self.flicker {
            Some(f) if f > 0.0 => (1.0 + f * rng.normal()).max(0.0),
            _ => 1.0,
        };
        let specs = self.scaled_specs(k);
        let patches = self.patches(&specs)?;
        let clutter = self.clutter_patches()?;
        let mut row = vec![0.0; w];
        let cx = 0.5 * (w as f64 - 1.0);
        let quantized = Sensor {
            quantize: round,
            ..sensor.clone()
        };
        let digitize = |v: f64| quantized.digitize(v);
        // Without a gradient every background pixel has the same mean.
        let flat = if sensor.gradient == (0.0, 0.0) && sensor.vignetting == 0.0 && round {
            RecordedDistribution::new(&quantized, sensor.background)
        } else {
            None
        };
        let gx = sensor.gradient.0;
        for y in 0..h {
            let base = sensor.background_at(cx, y as f64, w, h);
            if sensor.vignetting != 0.0 {
                for (x, v) in row.iter_mut().enumerate() {
                    *v = sensor.background_at(x as f64, y as f64, w, h);
                }
            } else if gx == 0.0 {
                row.fill(base);
            } else {
                for (x, v) in row.iter_mut().enumerate() {
                    *v = base + gx * (x as f64 - cx);
                }
            }
            for p in patches
                .iter()
                .filter_map(|(_, p)| p.as_ref())
                .chain(clutter.iter())
            {
                let py = y as i64 - p.y0;
                if py < 0 || py >= p.h as i64 {
                    continue;
                }
                let src = &p.data[py as usize * p.w..(py as usize + 1) * p.w];
                let x_start = p.x0.max(0);
                let x_end = (p.x0 + p.w as i64).min(w as i64);
                for x in x_start..x_end {
                    row[x as usize] += src[(x - p.x0) as usize];
                }
            }
            match &flat {
                // The flat background (most of the frame) from the tabulated law;
                // spot pixels by direct sampling.
                Some(table) => {
                    let m = table.mean();
                    for v in row.iter_mut() {
                        *v = if *v == m {
                            table.sample(rng)
                        } else {
                            digitize(sensor.sample(*v, rng))
                        };
                    }
                }
                None => {
                    for v in row.iter_mut() {
                        *v = digitize(sensor.sample(*v, rng));
                    }
                }
            }
            sink(&row);
        }
        Ok(self.truth_rows(sensor, &patches))
    }

    fn hot_pixels(&self, sensor: &Sensor, rng: &mut Rng, mut set: impl FnMut(usize, usize)) {
        let n = (self.width * self.height) as u64;
        for _ in 0..sensor.hot_pixels {
            let k = rng.below(n) as usize;
            set(k % self.width, k / self.width);
        }
    }

    /// The noise-free signal patch of each spot: the support's bounding box
    /// clipped to the frame, or — with diffraction — the support padded by the
    /// ringing's reach, diffracted, not clipped.
    /// Each spot's prepared model and its patch (`None` when it misses the frame).
    fn clutter_patches(&self) -> Result<Vec<Patch>, Error> {
        let mut out = Vec::with_capacity(self.clutter.len());
        for c in &self.clutter {
            out.extend(c.patch(self.width, self.height)?);
        }
        Ok(out)
    }

    fn patches(&self, specs: &[SpotSpec]) -> Result<Vec<(SpotModel, Option<Patch>)>, Error> {
        let mut out = Vec::with_capacity(specs.len());
        for spec in specs {
            let model = SpotModel::new(spec)?;
            let Some((x0, y0, x1, y1)) = spec.support_bounds() else {
                out.push((model, None));
                continue;
            };
            let patch = match &self.diffraction {
                None => {
                    let Some(r) = spec.bounding_rect(self.width, self.height) else {
                        out.push((model, None));
                        continue;
                    };
                    let mut data = vec![0.0; r.area()];
                    model.render_window(r.x as i64, r.y as i64, r.width, r.height, &mut data)?;
                    Patch {
                        x0: r.x as i64,
                        y0: r.y as i64,
                        w: r.width,
                        h: r.height,
                        data,
                    }
                }
                Some(d) => {
                    let pad = d.padding_px() as i64;
                    let (px0, py0) = (x0 - pad, y0 - pad);
                    let (pw, ph) = (
                        (x1 - x0 + 1 + 2 * pad) as usize,
                        (y1 - y0 + 1 + 2 * pad) as usize,
                    );
                    check_fft_size(pw, ph)?;
                    let overlaps = px0 < self.width as i64
                        && py0 < self.height as i64
                        && px0 + pw as i64 > 0
                        && py0 + ph as i64 > 0;
                    if !overlaps {
                        out.push((model, None));
                        continue;
                    }
                    let mut data = vec![0.0; pw * ph];
                    model.render_window(px0, py0, pw, ph, &mut data)?;
                    d.apply(&mut data, pw, ph)?;
                    Patch {
                        x0: px0,
                        y0: py0,
                        w: pw,
                        h: ph,
                        data,
                    }
                }
            };
            out.push((model, Some(patch)));
        }
        Ok(out)
    }

    fn truth_rows(&self, sensor: &Sensor, patches: &[(SpotModel, Option<Patch>)]) -> Vec<TruthRow> {
        let (w, h) = (self.width, self.height);
        let (_, hi) = sensor.clip_levels();
        let params = CrlbParams {
            frame: Some((w, h)),
            diffraction: self.diffraction.clone(),
            ..CrlbParams::default()
        };
        let mut rows = Vec::with_capacity(patches.len());
        for (id, (model, patch)) in patches.iter().enumerate() {
            let mut saturated = false;
            if let Some(p) = patch {
                add_patch(p, w, h, |x, y, v| {
                    saturated |= sensor.background_at(x as f64, y as f64, w, h) + v >= hi;
                });
            }
            let crlb = crlb_for_model(model, sensor, &params).unwrap_or_else(|_| Crlb::undefined());
            rows.push(TruthRow::from_spec(
                0,
                id as u32,
                model.spec(),
                saturated,
                &crlb,
            ));
        }
        if self.joint_bounds && self.diffraction.is_none() {
            self.joint_group_bounds(sensor, patches, &mut rows);
        }
        rows
    }

    /// Replaces the bounds of spots whose supports overlap (transitively) by
    /// their joint bound ([`crlb_for_group`]).
    fn joint_group_bounds(
        &self,
        sensor: &Sensor,
        patches: &[(SpotModel, Option<Patch>)],
        rows: &mut [TruthRow],
    ) {
        let specs: Vec<&SpotSpec> = patches.iter().map(|(m, _)| m.spec()).collect();
        for group in overlapping_groups(&specs) {
            if group.len() < 2 {
                continue;
            }
            let members: Vec<SpotSpec> = group.iter().map(|&i| *specs[i]).collect();
            let bounds = crlb_for_group(&members, sensor, (self.width, self.height), true)
                .unwrap_or_else(|_| vec![(f64::NAN, f64::NAN); members.len()]);
            for (&i, (bx, by)) in group.iter().zip(bounds) {
                rows[i].crlb_x = bx;
                rows[i].crlb_y = by;
            }
        }
    }
}

/// Calls `f(x, y, value)` for every pixel of `p` inside the `w × h` frame.
/// Groups of spot indices whose support boxes overlap, transitively
/// (union–find over the pairs), each sorted, in order of their first member.
pub fn overlapping_groups(specs: &[&SpotSpec]) -> Vec<Vec<usize>> {
    let n = specs.len();
    let boxes: Vec<Option<(i64, i64, i64, i64)>> =
        specs.iter().map(|s| s.support_bounds()).collect();
    let mut parent: Vec<usize> = (0..n).collect();
    fn root(p: &mut [usize], mut i: usize) -> usize {
        while p[i] != i {
            p[i] = p[p[i]];
            i = p[i];
        }
        i
    }
    for i in 0..n {
        for j in i + 1..n {
            if let (Some(a), Some(b)) = (boxes[i], boxes[j])
                && a.0 <= b.2
                && b.0 <= a.2
                && a.1 <= b.3
                && b.1 <= a.3
            {
                let (ri, rj) = (root(&mut parent, i), root(&mut parent, j));
                parent[ri.max(rj)] = ri.min(rj);
            }
        }
    }
    let mut groups: std::collections::BTreeMap<usize, Vec<usize>> = Default::default();
    for i in 0..n {
        let r = root(&mut parent, i);
        groups.entry(r).or_default().push(i);
    }
    groups.into_values().collect()
}

fn add_patch(p: &Patch, w: usize, h: usize, mut f: impl FnMut(usize, usize, f64)) {
    for j in 0..p.h {
        let y = p.y0 + j as i64;
        if y < 0 || y >= h as i64 {
            continue;
        }
        for i in 0..p.w {
            let x = p.x0 + i as i64;
            if x < 0 || x >= w as i64 {
                continue;
            }
            f(x as usize, y as usize, p.data[j * p.w + i]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::FrameView;

    fn mean_std(values: impl Iterator<Item = f64>) -> (f64, f64) {
        let v: Vec<f64> = values.collect();
        let m = v.iter().sum::<f64>() / v.len() as f64;
        let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (v.len() - 1) as f64;
        (m, var.sqrt())
    }

    #[test]
    fn same_seed_same_frame() {
        let scene = Scene::new(50, 40).with_spots(vec![
            SpotSpec::gaussian(10.2, 11.7, 120.0, 1.4),
            SpotSpec::disc(33.3, 20.1, 400.0, 9.0, 0.6),
        ]);
        let sensor = Sensor {
            hot_pixels: 3,
            ..Sensor::default()
        };
        let (a, ta) = scene.render(&sensor, &mut Rng::stream(5, 2)).unwrap();
        let (b, tb) = scene.render(&sensor, &mut Rng::stream(5, 2)).unwrap();
        assert_eq!(a, b);
        assert_eq!(ta.len(), tb.len());
        let (c, _) = scene.render(&sensor, &mut Rng::stream(5, 3)).unwrap();
        assert_ne!(a, c);
    }

    #[test]
    fn noise_statistics_follow_the_sensor() {
        // A flat background: mean and std of the frame match the sensor model.
        let sensor = Sensor {
            background: 40.0,
            gain: 0.5,
            read_noise: 2.0,
            ..Sensor::default()
        };
        let (frame, truth) = Scene::new(200, 150)
            .render(&sensor, &mut Rng::new(9))
            .unwrap();
        assert!(truth.is_empty());
        let FrameView::U8(v) = frame.view() else {
            unreachable!()
        };
        let (m, s) = mean_std(v.rows().flat_map(|r| r.iter().map(|&p| p as f64)));
        let expected = sensor.variance(40.0).sqrt();
        assert!((m - 40.0).abs() < 0.05, "mean {m}");
        assert!((s / expected - 1.0).abs() < 0.02, "std {s} vs {expected}");
    }

    #[test]
    fn spots_clip_at_full_scale_and_truth_flags_it() {
        let sensor = Sensor::bits(12);
        let scene = Scene::new(64, 64).with_spots(vec![
            SpotSpec::disc(20.4, 20.6, 6000.0, 12.0, 0.6),
            SpotSpec::gaussian(45.0, 45.0, 1000.0, 2.0),
        ]);
        let (frame, truth) = scene.render(&sensor, &mut Rng::new(1)).unwrap();
        let Frame::U16(img) = frame else {
            panic!("12-bit frames are u16")
        };
        assert_eq!(img.get(20, 21), 4095);
        assert!(img.as_slice().iter().all(|&v| v <= 4095));
        assert!(truth[0].saturated && !truth[1].saturated);
        assert_eq!(truth[0].profile, "disc");
        assert!(truth[0].crlb_x.is_finite() && truth[0].crlb_x > 0.0);
    }

    #[test]
    fn expected_image_is_the_mean_of_renders() {
        let sensor = Sensor {
            gradient: (0.1, -0.05),
            ..Sensor::default()
        };
        let scene = Scene::new(24, 20).with_spots(vec![SpotSpec::gaussian(11.3, 9.6, 80.0, 1.8)]);
        let mu = scene.expected_image(&sensor).unwrap();
        let n = 400;
        let mut acc = vec![0.0; mu.len()];
        for i in 0..n {
            let (v, _) = scene.render_f64(&sensor, &mut Rng::stream(3, i)).unwrap();
            for (a, x) in acc.iter_mut().zip(&v) {
                *a += x / n as f64;
            }
        }
        for (k, (a, m)) in acc.iter().zip(&mu).enumerate() {
            let se = (sensor.variance(*m) / n as f64).sqrt();
            assert!((a - m).abs() < 5.0 * se + 0.02, "pixel {k}: {a} vs {m}");
        }
        // Flux of the spot recovered from the mean image.
        let bg: f64 = (0..mu.len())
            .map(|k| sensor.background_at((k % 24) as f64, (k / 24) as f64, 24, 20))
            .sum();
        let flux = mu.iter().sum::<f64>() - bg;
        let expected = scene.spots[0].flux();
        assert!((flux / expected - 1.0).abs() < 1e-5, "{flux} vs {expected}");
    }

    #[test]
    fn flicker_scales_amplitudes_per_frame() {
        let mut scene = Scene::new(40, 40).with_spots(vec![
            SpotSpec::gaussian(10.0, 10.0, 100.0, 1.5),
            SpotSpec::gaussian(30.0, 30.0, 50.0, 1.5),
        ]);
        scene.flicker = Some(0.1);
        let amps: Vec<(f64, f64)> = (0..300)
            .map(|i| {
                let (_, t) = scene
                    .render(&Sensor::default(), &mut Rng::stream(1, i))
                    .unwrap();
                (t[0].amplitude, t[1].amplitude)
            })
            .collect();
        // One common factor per frame, std 10 %.
        for (a, b) in &amps {
            assert!((a / 100.0 - b / 50.0).abs() < 1e-12);
        }
        let (m, s) = mean_std(amps.iter().map(|a| a.0));
        assert!((m - 100.0).abs() < 2.0 && (s - 10.0).abs() < 1.5, "{m} {s}");
    }

    #[test]
    fn hot_pixels_and_border_spots() {
        let sensor = Sensor {
            hot_pixels: 5,
            read_noise: 0.0,
            gain: 0.0,
            ..Sensor::default()
        };
        let scene = Scene::new(30, 20).with_spots(vec![
            SpotSpec::gaussian(-1.0, 10.0, 100.0, 1.0),
            SpotSpec::gaussian(-40.0, 10.0, 100.0, 1.0),
        ]);
        let (frame, truth) = scene.render(&sensor, &mut Rng::new(2)).unwrap();
        let Frame::U8(img) = frame else {
            unreachable!()
        };
        let hot = img.as_slice().iter().filter(|&&v| v == 255).count();
        assert!((1..=5).contains(&hot));
        assert_eq!(truth.len(), 2);
        // The spot centred outside still leaves its tail in column 0.
        assert!(img.get(0, 10) > 10 + 10);
        assert!(truth[0].crlb_x.is_finite());
        // The one 40 px outside is in the truth, with no pixels and no bound.
        assert_eq!(truth[1].crlb_x, f64::INFINITY);
    }

    #[test]
    fn invalid_scenes_are_errors() {
        let s = Sensor::default();
        assert!(Scene::new(0, 10).render(&s, &mut Rng::new(0)).is_err());
        assert!(
            Scene::new(1 << 14, 1 << 14)
                .render(&s, &mut Rng::new(0))
                .is_err()
        );
        let bad = Scene::new(10, 10).with_spots(vec![SpotSpec::gaussian(1.0, 1.0, 1.0, -1.0)]);
        assert!(bad.render(&s, &mut Rng::new(0)).is_err());
        let mut f = Scene::new(10, 10);
        f.flicker = Some(f64::NAN);
        assert!(f.render(&s, &mut Rng::new(0)).is_err());
        let mut bad_sensor = s.clone();
        bad_sensor.full_scale = 1000;
        assert!(
            Scene::new(4, 4)
                .render(&bad_sensor, &mut Rng::new(0))
                .is_err()
        );
        // A 1×1 frame is fine.
        assert!(Scene::new(1, 1).render(&s, &mut Rng::new(0)).is_ok());
    }

    #[test]
    fn diffraction_preserves_flux_and_reaches_the_bound() {
        let mut scene =
            Scene::new(48, 48).with_spots(vec![SpotSpec::disc(23.7, 24.2, 200.0, 12.0, 0.6)]);
        let sensor = Sensor::additive(65535, 100.0, 2.0);
        let plain = scene.expected_image(&sensor).unwrap();
        scene.diffraction = Some(Diffraction::default());
        let rung = scene.expected_image(&sensor).unwrap();
        let (s0, s1): (f64, f64) = (plain.iter().sum(), rung.iter().sum());
        assert!((s1 / s0 - 1.0).abs() < 1e-9);
        let max_diff = plain
            .iter()
            .zip(&rung)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(max_diff > 2.0, "ringing {max_diff}");
        // The bound exists and is of the same order as without ringing.
        let t = scene.truth(&sensor, 1.0).unwrap();
        scene.diffraction = None;
        let t0 = scene.truth(&sensor, 1.0).unwrap();
        println!(
            "CRLB x with ringing {:.5}, without {:.5}",
            t[0].crlb_x, t0[0].crlb_x
        );
        assert!(t[0].crlb_x > 0.3 * t0[0].crlb_x && t[0].crlb_x < 3.0 * t0[0].crlb_x);
    }

    mod no_panic {
        use super::*;
        use crate::sim::model::Profile;
        use proptest::prelude::*;

        fn profile() -> impl Strategy<Value = Profile> {
            prop_oneof![
                (-1.0f64..8.0).prop_map(|sigma| Profile::Gaussian { sigma }),
                (-0.5f64..6.0, 0.0f64..6.0, -4.0f64..4.0).prop_map(|(sigma_x, sigma_y, theta)| {
                    Profile::EllipticalGaussian {
                        sigma_x,
                        sigma_y,
                        theta,
                    }
                }),
                (-1.0f64..30.0, 0.0f64..3.0).prop_map(|(diameter, edge_sigma)| Profile::Disc {
                    diameter,
                    edge_sigma
                }),
            ]
        }

        fn spot() -> impl Strategy<Value = SpotSpec> {
            (-12.0f64..28.0, -12.0f64..28.0, -10.0f64..1e5, profile()).prop_map(
                |(x, y, amplitude, profile)| SpotSpec {
                    x,
                    y,
                    amplitude,
                    profile,
                },
            )
        }

        proptest! {
            #![proptest_config(ProptestConfig {
                cases: 100,
                rng_seed: proptest::test_runner::RngSeed::Fixed(20),
                ..ProptestConfig::default()
            })]
            #[test]
            fn arbitrary_small_scenes_never_panic(
                width in 0usize..20,
                height in 0usize..20,
                spots in proptest::collection::vec(spot(), 0..4),
                bits in 0u32..20,
                gain in -0.5f64..3.0,
                read_noise in -1.0f64..6.0,
                background in -50.0f64..70_000.0,
                gradient in (-3.0f64..3.0, -3.0f64..3.0),
                hot_pixels in 0usize..600,
                flicker in proptest::option::of(-0.5f64..2.0),
                diffraction in proptest::option::of(3.0f64..50.0),
                seed in 0u64..1000,
            ) {
                let mut sensor = Sensor::bits(bits);
                sensor.gain = gain;
                sensor.read_noise = read_noise;
                sensor.background = background;
                sensor.gradient = gradient;
                sensor.hot_pixels = hot_pixels;
                let mut scene = Scene::new(width, height).with_spots(spots);
                scene.flicker = flicker;
                scene.diffraction = diffraction.map(|z| Diffraction::default().at_distance(z));
                let mut rng = crate::sim::rng::Rng::new(seed);
                if let Ok((frame, truth)) = scene.render(&sensor, &mut rng) {
                    prop_assert_eq!((frame.width(), frame.height()), (width, height));
                    prop_assert_eq!(truth.len(), scene.spots.len());
                    for t in &truth {
                        prop_assert!(t.crlb_x.is_nan() || t.crlb_x >= 0.0);
                    }
                }
                let _ = scene.expected_image(&sensor);
                let _ = scene.render_f64(&sensor, &mut rng);
                for s in &scene.spots {
                    let _ = crate::sim::crlb::crlb_for_spot(s, &sensor, None);
                    let _ = s.pixel_mean(3, 4);
                    let _ = s.bounding_rect(width, height);
                }
            }
        }
    }
}
