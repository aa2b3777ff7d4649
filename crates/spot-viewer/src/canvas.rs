//! The image view: the frame as a texture with a contrast stretch, zoom and pan
//! from the whole frame down to single pixels, a pixel grid and grey values when
//! zoomed in, the grey value under the cursor, and the overlays on top.
//!
//! Geometry follows the core's convention: the centre of pixel (0, 0) is frame
//! point (0, 0), so the texture spans frame `[−½, W − ½] × [−½, H − ½]` and a
//! pixel `(i, j)` is the screen square around `to_screen(i, j)`.

use egui::{
    Color32, ColorImage, Pos2, Rect as ScreenRect, Sense, Shape, Stroke, TextureHandle,
    TextureOptions, Vec2,
};
use spot_core::{Frame, FrameView, Point};

use crate::overlays::OverlayKind;
use crate::overlays::paint::{ViewTransform, paint};
use crate::overlays::prim::Prim;
use crate::settings::{ContrastMode, Display};

/// Largest zoom, screen points per frame pixel.
pub const MAX_ZOOM: f32 = 256.0;

/// Zoom from which the pixel grid is drawn.
pub const GRID_ZOOM: f32 = 6.0;

/// Zoom from which overlay text labels (thresholds) are drawn.
pub const LABEL_ZOOM: f32 = 5.0;

/// Zoom from which grey values are printed inside the pixels.
pub const VALUES_ZOOM: f32 = 36.0;

/// The display mapping of grey values: `lo` shows black, `hi` white.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stretch {
    /// Grey level shown black.
    pub lo: u32,
    /// Grey level shown white.
    pub hi: u32,
    /// Gamma of the curve between.
    pub gamma: f64,
}

/// The grey-level histogram of a frame and its extent (for the contrast
/// stretch and the status bar).
#[derive(Clone, Debug, PartialEq)]
pub struct GreyHistogram {
    /// Smallest grey value.
    pub min: u32,
    /// Largest grey value.
    pub max: u32,
    /// Storage maximum (255 or 65535).
    pub storage_max: u32,
    /// Pixels of each grey level `0 ..= storage_max`.
    bins: Vec<u32>,
    /// Number of pixels.
    count: u64,
}

impl GreyHistogram {
    /// The histogram of a frame (one pass).
    pub fn of(frame: &Frame) -> GreyHistogram {
        fn hist<P: spot_core::Pixel>(v: spot_core::ImageView<'_, P>) -> Vec<u32> {
            let mut h = vec![0u32; P::MAX_VALUE as usize + 1];
            for row in v.rows() {
                for &p in row {
                    h[p.to_u32() as usize] += 1;
                }
            }
            h
        }
        let (bins, storage_max) = match frame.view() {
            FrameView::U8(v) => (hist(v), 255),
            FrameView::U16(v) => (hist(v), 65535),
        };
        let min = bins.iter().position(|&c| c > 0).unwrap_or(0) as u32;
        let max = bins.iter().rposition(|&c| c > 0).unwrap_or(0) as u32;
        let count = bins.iter().map(|&c| c as u64).sum();
        GreyHistogram {
            min,
            max,
            storage_max,
            bins,
            count,
        }
    }

    /// The grey level below which `percent` % of the pixels lie.
    pub fn percentile(&self, percent: f64) -> u32 {
        let target = (self.count as f64 * (percent / 100.0).clamp(0.0, 1.0)).ceil() as u64;
        let mut acc = 0u64;
        for (v, &c) in self.bins.iter().enumerate() {
            acc += c as u64;
            if acc >= target.max(1) {
                return v as u32;
            }
        }
        self.max
    }

    /// The stretch the display settings ask for on this frame.
    pub fn stretch(&self, d: &Display) -> Stretch {
        let (lo, hi) = match d.contrast {
            ContrastMode::Auto => (
                self.percentile(d.auto_low_percent),
                self.percentile(100.0 - d.auto_high_percent),
            ),
            ContrastMode::MinMax => (self.min, self.max),
            ContrastMode::Full => (0, self.storage_max),
            ContrastMode::Manual => (
                d.manual_lo.min(self.storage_max),
                d.manual_hi.min(self.storage_max),
            ),
        };
        let hi = if hi <= lo {
            (lo + 1).min(self.storage_max.max(1))
        } else {
            hi
        };
        let gamma = if d.gamma.is_finite() && d.gamma > 0.05 {
            d.gamma.min(20.0)
        } else {
            1.0
        };
        Stretch {
            lo: lo.min(hi.saturating_sub(1)),
            hi,
            gamma,
        }
    }
}

/// The 8-bit display value of every grey level `0 ..= storage_max`.
pub fn lut(stretch: Stretch, storage_max: u32) -> Vec<u8> {
    let span = (stretch.hi - stretch.lo).max(1) as f64;
    (0..=storage_max)
        .map(|v| {
            let t = ((v as f64 - stretch.lo as f64) / span).clamp(0.0, 1.0);
            let t = if stretch.gamma == 1.0 {
                t
            } else {
                t.powf(1.0 / stretch.gamma)
            };
            (t * 255.0).round() as u8
        })
        .collect()
}

/// The frame through a LUT, as an egui image (`step` > 1 decimates frames larger
/// than the GPU's texture limit).
fn to_color_image(frame: &Frame, lut: &[u8], step: usize) -> ColorImage {
    fn map<P: spot_core::Pixel>(
        v: spot_core::ImageView<'_, P>,
        lut: &[u8],
        step: usize,
    ) -> ColorImage {
        let w = v.width().div_ceil(step);
        let h = v.height().div_ceil(step);
        let mut pixels = Vec::with_capacity(w * h);
        for y in (0..v.height()).step_by(step) {
            let row = v.row(y);
            pixels.extend(row.iter().step_by(step).map(|p| {
                let g = lut[p.to_u32() as usize];
                Color32::from_gray(g)
            }));
        }
        ColorImage::new([w, h], pixels)
    }
    match frame.view() {
        FrameView::U8(v) => map(v, lut, step),
        FrameView::U16(v) => map(v, lut, step),
    }
}

/// What the cursor points at.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hover {
    /// Frame coordinates of the cursor.
    pub at: Point,
    /// The pixel under it (`round` of the coordinates).
    pub pixel: (i64, i64),
    /// Its grey value, `None` outside the frame.
    pub value: Option<u32>,
}

/// What happened on the canvas this frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CanvasOutput {
    /// A click (not a drag) at this frame point.
    pub clicked: Option<Point>,
    /// Number of overlay primitives drawn (after culling).
    pub prims_drawn: usize,
}

/// Pan and zoom: the frame point at the canvas centre and the scale.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ViewState {
    /// Frame point shown at the centre of the canvas.
    pub center: Point,
    /// Screen points per frame pixel.
    pub zoom: f32,
}

/// The image view's state.
#[derive(Default)]
pub struct Canvas {
    texture: Option<TextureHandle>,
    texture_key: Option<(u64, Stretch)>,
    step: usize,
    histogram: Option<(u64, GreyHistogram)>,
    lut: Vec<u8>,
    masks: Vec<TextureHandle>,
    masks_key: u64,
    view: Option<ViewState>,
    fit_requested: bool,
    focus: Option<(Point, f32)>,
    last_transform: Option<ViewTransform>,
    last_rect: Option<ScreenRect>,
    /// What the cursor points at (updated every frame).
    pub hover: Option<Hover>,
}

impl std::fmt::Debug for Canvas {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Canvas")
            .field("view", &self.view)
            .field("hover", &self.hover)
            .finish()
    }
}

impl Canvas {
    /// Fit the whole frame on the next draw.
    pub fn fit(&mut self) {
        self.fit_requested = true;
    }

    /// Centre on `at` with `zoom` on the next draw.
    pub fn focus(&mut self, at: Point, zoom: f32) {
        self.focus = Some((at, zoom.clamp(0.01, MAX_ZOOM)));
    }

    /// The current pan/zoom (after the first draw).
    pub fn view(&self) -> Option<ViewState> {
        self.view
    }

    /// The transform used by the last draw.
    pub fn transform(&self) -> Option<ViewTransform> {
        self.last_transform
    }

    /// The screen rectangle of the last draw.
    pub fn screen_rect(&self) -> Option<ScreenRect> {
        self.last_rect
    }

    /// The grey-level histogram of the frame shown (`generation` identifies it).
    pub fn histogram(&mut self, frame: &Frame, generation: u64) -> &GreyHistogram {
        if self.histogram.as_ref().map(|s| s.0) != Some(generation) {
            self.histogram = Some((generation, GreyHistogram::of(frame)));
        }
        &self.histogram.as_ref().expect("just set").1
    }

    /// Multiplies the zoom by `factor` about the canvas centre.
    pub fn zoom_by(&mut self, factor: f32) {
        if let Some(v) = &mut self.view {
            v.zoom = (v.zoom * factor).clamp(0.01, MAX_ZOOM);
        }
    }

    /// Draws the frame and `layers`; `frame_generation` changes when the frame
    /// does, `result_generation` when the trace does (its masks are cached).
    #[allow(clippy::too_many_arguments)]
    pub fn show(
        &mut self,
        ui: &mut egui::Ui,
        frame: &Frame,
        frame_generation: u64,
        display: &Display,
        layers: &[(OverlayKind, Vec<Prim>)],
        masks: &[spot_core::trace::Mask],
        result_generation: u64,
    ) -> CanvasOutput {
        let (w, h) = (frame.width(), frame.height());
        let stretch = self.histogram(frame, frame_generation).stretch(display);
        let storage_max = self
            .histogram
            .as_ref()
            .map(|s| s.1.storage_max)
            .unwrap_or(255);
        self.update_texture(ui.ctx(), frame, frame_generation, stretch, storage_max);
        self.update_masks(ui.ctx(), masks, result_generation);

        let (rect, response) = ui.allocate_exact_size(ui.available_size(), Sense::click_and_drag());
        self.last_rect = Some(rect);
        let view = self.navigate(ui, rect, &response, w, h);
        let transform = ViewTransform {
            origin: Pos2::new(
                (rect.center().x as f64 - view.center.x * view.zoom as f64) as f32,
                (rect.center().y as f64 - view.center.y * view.zoom as f64) as f32,
            ),
            zoom: view.zoom,
        };
        self.last_transform = Some(transform);

        let painter = ui.painter_at(rect);
        painter.rect_filled(rect, 0.0, ui.visuals().extreme_bg_color);
        if let Some(tex) = &self.texture {
            let img = ScreenRect::from_min_max(
                transform.to_screen(Point::new(-0.5, -0.5)),
                transform.to_screen(Point::new(w as f64 - 0.5, h as f64 - 0.5)),
            );
            let uv = ScreenRect::from_min_max(Pos2::ZERO, Pos2::new(1.0, 1.0));
            painter.image(tex.id(), img, uv, Color32::WHITE);
        }
        let on_screen = OnScreen::of(&transform, rect, w, h);
        if display.pixel_grid && view.zoom >= GRID_ZOOM && on_screen.has_pixels() {
            paint_grid(&painter, &transform, &on_screen);
        }
        if display.pixel_values && view.zoom >= VALUES_ZOOM && on_screen.has_pixels() {
            self.paint_values(&painter, frame, &transform, &on_screen);
        }
        let drawn = self.paint_layers(&painter, &transform, on_screen.visible, layers);

        self.hover = response.hover_pos().map(|s| {
            let at = transform.to_frame(s);
            let pixel = at.nearest_pixel();
            Hover {
                at,
                pixel,
                value: frame.view().get_checked(pixel.0, pixel.1),
            }
        });
        let clicked = if response.clicked() {
            response
                .interact_pointer_pos()
                .map(|s| transform.to_frame(s))
        } else {
            None
        };
        CanvasOutput {
            clicked,
            prims_drawn: drawn,
        }
    }

    /// The pan and zoom of this draw: a requested fit or focus first, then
    /// dragging (pan), the wheel or a pinch (zoom about the cursor) and a double
    /// click (fit again). Stores and returns the view.
    fn navigate(
        &mut self,
        ui: &egui::Ui,
        rect: ScreenRect,
        response: &egui::Response,
        w: usize,
        h: usize,
    ) -> ViewState {
        let fit_zoom = (rect.width() / w as f32)
            .min(rect.height() / h as f32)
            .max(0.001);
        let centre_of_frame = Point::new((w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0);
        if self.view.is_none() || self.fit_requested {
            self.view = Some(ViewState {
                center: centre_of_frame,
                zoom: fit_zoom,
            });
            self.fit_requested = false;
        }
        if let Some((at, zoom)) = self.focus.take() {
            self.view = Some(ViewState { center: at, zoom });
        }
        let mut view = self.view.expect("set above");
        let min_zoom = (fit_zoom * 0.5).min(0.5);

        // Pan by dragging with any button; zoom with the wheel or a pinch about the cursor.
        if response.dragged() {
            let d = response.drag_delta();
            view.center.x -= (d.x / view.zoom) as f64;
            view.center.y -= (d.y / view.zoom) as f64;
        }
        if let Some(cursor) = response.hover_pos() {
            let (scroll, pinch) = ui.input(|i| (i.smooth_scroll_delta, i.zoom_delta()));
            let factor = pinch * (scroll.y * 0.004).exp();
            if (factor - 1.0).abs() > 1e-4 {
                let new_zoom = (view.zoom * factor).clamp(min_zoom, MAX_ZOOM);
                let before = to_frame(rect, view, cursor);
                view.zoom = new_zoom;
                let off = cursor - rect.center();
                view.center = Point::new(
                    before.x - (off.x / new_zoom) as f64,
                    before.y - (off.y / new_zoom) as f64,
                );
            }
        }
        if response.double_clicked() {
            view = ViewState {
                center: centre_of_frame,
                zoom: fit_zoom,
            };
        }
        view.zoom = view.zoom.clamp(min_zoom, MAX_ZOOM);
        self.view = Some(view);
        view
    }

    /// Each visible pixel's grey value printed inside it, dark on bright pixels
    /// and light on dark ones.
    fn paint_values(
        &self,
        painter: &egui::Painter,
        frame: &Frame,
        transform: &ViewTransform,
        on_screen: &OnScreen,
    ) {
        let font = egui::FontId::monospace((transform.zoom / 4.5).clamp(9.0, 16.0));
        let fv = frame.view();
        for j in on_screen.py0..=on_screen.py1 as usize {
            for i in on_screen.px0..=on_screen.px1 as usize {
                let Some(v) = fv.get_checked(i as i64, j as i64) else {
                    continue;
                };
                let shown = self.lut.get(v as usize).copied().unwrap_or(0);
                let color = if shown > 140 {
                    Color32::from_gray(20)
                } else {
                    Color32::from_gray(235)
                };
                let c = transform.to_screen(Point::new(i as f64, j as f64 + 0.28));
                painter.text(
                    c,
                    egui::Align2::CENTER_CENTER,
                    v.to_string(),
                    font.clone(),
                    color,
                );
            }
        }
    }

    /// The overlay layers, culled to `visible`, and their text labels; returns
    /// how many primitives were drawn.
    fn paint_layers(
        &self,
        painter: &egui::Painter,
        transform: &ViewTransform,
        visible: (f64, f64, f64, f64),
        layers: &[(OverlayKind, Vec<Prim>)],
    ) -> usize {
        let ids: Vec<egui::TextureId> = self.masks.iter().map(|t| t.id()).collect();
        let mut shapes: Vec<Shape> = Vec::new();
        let mut labels = Vec::new();
        let mut drawn = 0;
        for (_, prims) in layers {
            drawn += paint(prims, transform, visible, &ids, &mut shapes, &mut labels);
        }
        painter.extend(shapes);
        // Labels only once a region is large on screen: at overview zoom they would hide the spots.
        if transform.zoom >= LABEL_ZOOM {
            let font = egui::FontId::proportional(12.0);
            for (pos, text, color) in labels {
                painter.text(
                    pos + Vec2::new(2.0, -2.0),
                    egui::Align2::LEFT_BOTTOM,
                    text,
                    font.clone(),
                    color,
                );
            }
        }
        drawn
    }

    fn update_texture(
        &mut self,
        ctx: &egui::Context,
        frame: &Frame,
        generation: u64,
        stretch: Stretch,
        storage_max: u32,
    ) {
        let key = (generation, stretch);
        if self.texture_key == Some(key) && self.texture.is_some() {
            return;
        }
        self.lut = lut(stretch, storage_max);
        let max_side = ctx.input(|i| i.max_texture_side).max(256);
        let side = frame.width().max(frame.height());
        self.step = side.div_ceil(max_side).max(1);
        let image = to_color_image(frame, &self.lut, self.step);
        let options = TextureOptions {
            // Single pixels stay crisp squares when zoomed in; the whole frame is
            // filtered (mip-mapped) when zoomed out, so small spots do not vanish.
            magnification: egui::TextureFilter::Nearest,
            minification: egui::TextureFilter::Linear,
            wrap_mode: egui::TextureWrapMode::ClampToEdge,
            mipmap_mode: Some(egui::TextureFilter::Linear),
        };
        match &mut self.texture {
            Some(t) => t.set(image, options),
            None => self.texture = Some(ctx.load_texture("spot-frame", image, options)),
        }
        self.texture_key = Some(key);
    }

    fn update_masks(
        &mut self,
        ctx: &egui::Context,
        masks: &[spot_core::trace::Mask],
        generation: u64,
    ) {
        if self.masks_key == generation && self.masks.len() == masks.len() {
            return;
        }
        self.masks = masks
            .iter()
            .enumerate()
            .map(|(i, m)| {
                let (w, h) = (m.rect.width.max(1), m.rect.height.max(1));
                let mut pixels = vec![Color32::TRANSPARENT; w * h];
                for (p, &b) in pixels.iter_mut().zip(&m.bits) {
                    if b {
                        *p = Color32::WHITE;
                    }
                }
                ctx.load_texture(
                    format!("spot-mask-{i}"),
                    ColorImage::new([w, h], pixels),
                    TextureOptions::NEAREST,
                )
            })
            .collect();
        self.masks_key = generation;
    }
}

/// The part of the frame inside the canvas: `visible` = `(x0, y0, x1, y1)` in
/// frame coordinates, and the pixels `px0 ..= px1` × `py0 ..= py1` of the frame
/// it shows (empty when `px1 < px0` or `py1 < py0`).
struct OnScreen {
    visible: (f64, f64, f64, f64),
    px0: usize,
    py0: usize,
    px1: i64,
    py1: i64,
}

impl OnScreen {
    fn of(transform: &ViewTransform, rect: ScreenRect, w: usize, h: usize) -> OnScreen {
        let tl = transform.to_frame(rect.min);
        let br = transform.to_frame(rect.max);
        OnScreen {
            visible: (tl.x, tl.y, br.x, br.y),
            px0: tl.x.round().max(0.0) as usize,
            py0: tl.y.round().max(0.0) as usize,
            px1: (br.x.round().max(-1.0) as i64).min(w as i64 - 1),
            py1: (br.y.round().max(-1.0) as i64).min(h as i64 - 1),
        }
    }

    /// Whether any pixel of the frame is on screen.
    fn has_pixels(&self) -> bool {
        self.px1 >= self.px0 as i64 && self.py1 >= self.py0 as i64
    }
}

/// Pixel boundaries over the visible pixels, fading in as the zoom grows past
/// [`GRID_ZOOM`].
fn paint_grid(painter: &egui::Painter, transform: &ViewTransform, on_screen: &OnScreen) {
    let OnScreen {
        px0, py0, px1, py1, ..
    } = *on_screen;
    let alpha = ((transform.zoom - GRID_ZOOM) * 8.0 + 30.0).min(90.0) as u8;
    let stroke = Stroke::new(1.0, Color32::from_rgba_unmultiplied(128, 128, 128, alpha));
    let y_range = transform.to_screen(Point::new(0.0, py0 as f64 - 0.5)).y
        ..=transform.to_screen(Point::new(0.0, py1 as f64 + 0.5)).y;
    for i in px0..=(px1 as usize + 1) {
        let x = transform.to_screen(Point::new(i as f64 - 0.5, 0.0)).x;
        painter.vline(x, y_range.clone(), stroke);
    }
    let x_range = transform.to_screen(Point::new(px0 as f64 - 0.5, 0.0)).x
        ..=transform.to_screen(Point::new(px1 as f64 + 0.5, 0.0)).x;
    for j in py0..=(py1 as usize + 1) {
        let y = transform.to_screen(Point::new(0.0, j as f64 - 0.5)).y;
        painter.hline(x_range.clone(), y, stroke);
    }
}

fn to_frame(rect: ScreenRect, view: ViewState, s: Pos2) -> Point {
    let off = s - rect.center();
    Point::new(
        view.center.x + (off.x / view.zoom) as f64,
        view.center.y + (off.y / view.zoom) as f64,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use spot_core::Image;

    #[test]
    fn stretch_modes_on_a_12_bit_frame() {
        // A 12-bit ramp stored in u16: 0 … 4095.
        let img = Image::<u16>::from_fn(64, 64, |x, y| ((y * 64 + x) as u32 * 4095 / 4095) as u16);
        let stats = GreyHistogram::of(&Frame::from(img));
        assert_eq!((stats.min, stats.max, stats.storage_max), (0, 4095, 65535));
        let mut d = Display {
            contrast: ContrastMode::MinMax,
            ..Display::default()
        };
        assert_eq!(
            stats.stretch(&d),
            Stretch {
                lo: 0,
                hi: 4095,
                gamma: 1.0
            }
        );
        d.contrast = ContrastMode::Full;
        assert_eq!(stats.stretch(&d).hi, 65535);
        d.contrast = ContrastMode::Auto;
        d.auto_low_percent = 1.0;
        d.auto_high_percent = 1.0;
        let s = stats.stretch(&d);
        // 4096 distinct levels, one pixel each: 1 % is about 41 levels at each end.
        assert!((40..=42).contains(&s.lo), "{s:?}");
        assert!((4053..=4055).contains(&s.hi), "{s:?}");
        let l = lut(
            Stretch {
                lo: 100,
                hi: 200,
                gamma: 1.0,
            },
            4095,
        );
        assert_eq!(
            (l[0], l[100], l[150], l[200], l[4095]),
            (0, 0, 128, 255, 255)
        );
    }

    #[test]
    fn flat_and_one_pixel_frames_get_a_valid_stretch() {
        for frame in [
            Frame::from(Image::<u8>::filled(1, 1, 7)),
            Frame::from(Image::<u16>::filled(3, 2, 65535)),
        ] {
            let stats = GreyHistogram::of(&frame);
            for contrast in [
                ContrastMode::Auto,
                ContrastMode::MinMax,
                ContrastMode::Full,
                ContrastMode::Manual,
            ] {
                let s = stats.stretch(&Display {
                    contrast,
                    manual_lo: 9,
                    manual_hi: 3,
                    ..Display::default()
                });
                assert!(s.hi > s.lo, "{contrast:?} {s:?}");
                assert_eq!(
                    lut(s, stats.storage_max).len(),
                    stats.storage_max as usize + 1
                );
            }
        }
    }
}
