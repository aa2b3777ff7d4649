//! Overlays: each file turns one record of the core's [`spot_core::Trace`] (or
//! the detections, or the truth) into drawing primitives in **frame
//! coordinates**; [`paint`] maps them to the screen through the canvas's
//! [`ViewTransform`].
//!
//! Keeping the primitives in frame coordinates makes them testable against the
//! core's numbers without a screen, and lets the canvas cull and scale them
//! however it is zoomed. The pixel-centre convention holds throughout: pixel
//! `(i, j)` covers `[i − ½, i + ½] × [j − ½, j + ½]`, so an ROI `Rect` is drawn
//! on pixel boundaries and a point at `(i, j)` sits in the middle of its pixel.

use egui::{Color32, Pos2, Shape, Stroke, TextureId, vec2};
use spot_core::{Point, Rect};

use crate::engine::FrameResult;

pub mod canny;
pub mod centroids;
pub mod fits;
pub mod fpga_candidates;
pub mod fpga_rois;
pub mod kalman;
pub mod nms;
pub mod rois_measured;
pub mod rois_predicted;
pub mod sobel;
pub mod spot_regions;
pub mod subpixel_kept;
pub mod subpixel_rejected;
pub mod threshold_mask;
pub mod truth;

/// Every overlay the viewer can draw, each toggled on its own.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum OverlayKind {
    /// ROIs predicted from previous frames (`Trace::rois_predicted`).
    RoisPredicted,
    /// ROIs measured in this frame (`Trace::rois_measured`).
    RoisMeasured,
    /// Per-spot sub-image rectangles (`Trace::spot_regions`).
    SpotRegions,
    /// Threshold (Otsu, detector) foreground masks (`Trace::masks`, `Trace::thresholds`).
    ThresholdMask,
    /// Canny edge pixels (`Trace::canny_edges`).
    CannyEdges,
    /// Multi-direction Sobel edge points (`Trace::sobel_edges`).
    SobelEdges,
    /// Sub-pixel edge points kept (`Trace::subpixel_kept`).
    SubpixelKept,
    /// Sub-pixel edge points rejected (`Trace::subpixel_rejected`).
    SubpixelRejected,
    /// Fitted circles and ellipses (`Trace::circles`, `Trace::ellipses`).
    Fits,
    /// Spot centres as crosshairs with magnified 1σ ellipses (the detections).
    Centroids,
    /// FPGA 3×3 candidate windows (`Trace::fpga_candidates`).
    FpgaCandidates,
    /// NMS survivors (`Trace::nms_survivors`).
    NmsSurvivors,
    /// 6×6 ROIs of the surface fit (`Trace::fpga_rois`).
    FpgaRois,
    /// Kalman / α-β predictions for the next frame (`Trace::kalman_predictions`).
    KalmanPredictions,
    /// Ground truth and magnified error vectors (simulated frames).
    Truth,
}

impl OverlayKind {
    /// Every overlay, in drawing order (areas first, points last, truth on top).
    pub const ALL: [OverlayKind; 15] = [
        OverlayKind::ThresholdMask,
        OverlayKind::SpotRegions,
        OverlayKind::RoisPredicted,
        OverlayKind::RoisMeasured,
        OverlayKind::FpgaRois,
        OverlayKind::FpgaCandidates,
        OverlayKind::CannyEdges,
        OverlayKind::SobelEdges,
        OverlayKind::SubpixelRejected,
        OverlayKind::SubpixelKept,
        OverlayKind::Fits,
        OverlayKind::NmsSurvivors,
        OverlayKind::KalmanPredictions,
        OverlayKind::Centroids,
        OverlayKind::Truth,
    ];

    /// The key in the settings.
    pub const fn key(self) -> &'static str {
        match self {
            OverlayKind::RoisPredicted => "rois_predicted",
            OverlayKind::RoisMeasured => "rois_measured",
            OverlayKind::SpotRegions => "spot_regions",
            OverlayKind::ThresholdMask => "threshold_mask",
            OverlayKind::CannyEdges => "canny_edges",
            OverlayKind::SobelEdges => "sobel_edges",
            OverlayKind::SubpixelKept => "subpixel_kept",
            OverlayKind::SubpixelRejected => "subpixel_rejected",
            OverlayKind::Fits => "fits",
            OverlayKind::Centroids => "centroids",
            OverlayKind::FpgaCandidates => "fpga_candidates",
            OverlayKind::NmsSurvivors => "nms_survivors",
            OverlayKind::FpgaRois => "fpga_rois",
            OverlayKind::KalmanPredictions => "kalman_predictions",
            OverlayKind::Truth => "truth",
        }
    }

    /// The label in the overlay panel.
    pub const fn label(self) -> &'static str {
        match self {
            OverlayKind::RoisPredicted => "ROIs predicted",
            OverlayKind::RoisMeasured => "ROIs measured",
            OverlayKind::SpotRegions => "Spot sub-images",
            OverlayKind::ThresholdMask => "Threshold mask",
            OverlayKind::CannyEdges => "Canny edge pixels",
            OverlayKind::SobelEdges => "Sobel edge points",
            OverlayKind::SubpixelKept => "Sub-pixel edges kept",
            OverlayKind::SubpixelRejected => "Sub-pixel edges rejected",
            OverlayKind::Fits => "Fitted circles / ellipses",
            OverlayKind::Centroids => "Centres + 1σ ellipses",
            OverlayKind::FpgaCandidates => "FPGA 3×3 candidates",
            OverlayKind::NmsSurvivors => "NMS survivors",
            OverlayKind::FpgaRois => "FPGA 6×6 ROIs",
            OverlayKind::KalmanPredictions => "Kalman predictions",
            OverlayKind::Truth => "Truth + error vectors",
        }
    }

    /// On before the user first toggles it.
    pub const fn default_on(self) -> bool {
        // The noisiest layers (every Sobel point, every candidate window) start off.
        !matches!(
            self,
            OverlayKind::SobelEdges | OverlayKind::FpgaCandidates | OverlayKind::SpotRegions
        )
    }

    /// The colour that identifies the overlay (legend swatch).
    pub const fn color(self) -> Color32 {
        match self {
            OverlayKind::RoisPredicted => rois_predicted::COLOR,
            OverlayKind::RoisMeasured => rois_measured::COLOR,
            OverlayKind::SpotRegions => spot_regions::COLOR,
            OverlayKind::ThresholdMask => threshold_mask::COLOR,
            OverlayKind::CannyEdges => canny::COLOR,
            OverlayKind::SobelEdges => sobel::COLOR,
            OverlayKind::SubpixelKept => subpixel_kept::COLOR,
            OverlayKind::SubpixelRejected => subpixel_rejected::COLOR,
            OverlayKind::Fits => fits::COLOR,
            OverlayKind::Centroids => centroids::COLOR,
            OverlayKind::FpgaCandidates => fpga_candidates::COLOR,
            OverlayKind::NmsSurvivors => nms::COLOR,
            OverlayKind::FpgaRois => fpga_rois::COLOR,
            OverlayKind::KalmanPredictions => kalman::COLOR,
            OverlayKind::Truth => truth::COLOR,
        }
    }

    /// How many records of this overlay the result holds (for the panel, and to
    /// grey out overlays the chosen method does not produce).
    pub fn count(self, r: &FrameResult) -> usize {
        let t = &r.trace;
        match self {
            OverlayKind::RoisPredicted => t.rois_predicted.len(),
            OverlayKind::RoisMeasured => t.rois_measured.len(),
            OverlayKind::SpotRegions => t.spot_regions.len(),
            OverlayKind::ThresholdMask => t.masks.len(),
            OverlayKind::CannyEdges => t.canny_edges.len(),
            OverlayKind::SobelEdges => t.sobel_edges.len(),
            OverlayKind::SubpixelKept => t.subpixel_kept.len(),
            OverlayKind::SubpixelRejected => t.subpixel_rejected.len(),
            OverlayKind::Fits => t.circles.len() + t.ellipses.len(),
            OverlayKind::Centroids => r.detections.spots.len(),
            OverlayKind::FpgaCandidates => t.fpga_candidates.len(),
            OverlayKind::NmsSurvivors => t.nms_survivors.len(),
            OverlayKind::FpgaRois => t.fpga_rois.len(),
            OverlayKind::KalmanPredictions => t.kalman_predictions.len(),
            OverlayKind::Truth => r.truth.len(),
        }
    }

    /// The primitives of this overlay for a result.
    pub fn build(self, input: &OverlayInput<'_>) -> Vec<Prim> {
        let mut out = Vec::new();
        match self {
            OverlayKind::RoisPredicted => rois_predicted::build(input, &mut out),
            OverlayKind::RoisMeasured => rois_measured::build(input, &mut out),
            OverlayKind::SpotRegions => spot_regions::build(input, &mut out),
            OverlayKind::ThresholdMask => threshold_mask::build(input, &mut out),
            OverlayKind::CannyEdges => canny::build(input, &mut out),
            OverlayKind::SobelEdges => sobel::build(input, &mut out),
            OverlayKind::SubpixelKept => subpixel_kept::build(input, &mut out),
            OverlayKind::SubpixelRejected => subpixel_rejected::build(input, &mut out),
            OverlayKind::Fits => fits::build(input, &mut out),
            OverlayKind::Centroids => centroids::build(input, &mut out),
            OverlayKind::FpgaCandidates => fpga_candidates::build(input, &mut out),
            OverlayKind::NmsSurvivors => nms::build(input, &mut out),
            OverlayKind::FpgaRois => fpga_rois::build(input, &mut out),
            OverlayKind::KalmanPredictions => kalman::build(input, &mut out),
            OverlayKind::Truth => truth::build(input, &mut out),
        }
        out
    }
}

/// What an overlay is built from.
#[derive(Clone, Copy, Debug)]
pub struct OverlayInput<'a> {
    /// The frame's result (detections, trace, truth).
    pub result: &'a FrameResult,
    /// Magnification of error vectors and 1σ ellipses.
    pub magnification: f64,
    /// The spot chosen in the table or on the canvas (drawn emphasised).
    pub selected: Option<usize>,
}

/// Marker shapes of fixed screen size.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MarkerShape {
    /// A filled dot.
    Dot,
    /// An upright cross `+`.
    Plus,
    /// A diagonal cross `×`.
    Saltire,
    /// A diamond outline.
    Diamond,
    /// A centre crosshair: four arms with a gap, so the pixel under it stays visible.
    Crosshair,
}

/// A drawing primitive in frame coordinates.
#[derive(Clone, Debug, PartialEq)]
pub enum Prim {
    /// The outline of a whole-pixel rectangle, on pixel boundaries.
    Rect {
        /// The pixels it covers.
        rect: Rect,
        /// Line colour.
        color: Color32,
        /// Line width, screen points.
        width: f32,
        /// Dashed (predictions) or solid (measurements).
        dashed: bool,
    },
    /// A filled square of side `size` frame px centred on a point (1 = one pixel).
    Square {
        /// Centre.
        at: Point,
        /// Side, frame px.
        size: f64,
        /// Fill.
        color: Color32,
    },
    /// A marker of fixed screen size.
    Marker {
        /// Position.
        at: Point,
        /// Shape.
        shape: MarkerShape,
        /// Colour.
        color: Color32,
        /// Half-size, screen points.
        size: f32,
    },
    /// A circle.
    Circle {
        /// Centre.
        center: Point,
        /// Radius, frame px.
        radius: f64,
        /// Colour.
        color: Color32,
        /// Line width, screen points.
        width: f32,
    },
    /// An ellipse.
    Ellipse {
        /// Centre.
        center: Point,
        /// Semi-axis along `angle`, frame px.
        semi_major: f64,
        /// The other semi-axis, frame px.
        semi_minor: f64,
        /// Angle of the major axis from +x towards +y, radians.
        angle: f64,
        /// Colour.
        color: Color32,
        /// Line width, screen points.
        width: f32,
    },
    /// A line segment.
    Segment {
        /// Start.
        from: Point,
        /// End.
        to: Point,
        /// Colour.
        color: Color32,
        /// Line width, screen points.
        width: f32,
    },
    /// Mask `index` of the trace, tinted.
    Mask {
        /// Index into `Trace::masks`.
        index: usize,
        /// Rectangle it covers.
        rect: Rect,
        /// Tint of the set pixels.
        color: Color32,
    },
    /// A text label with its top-left corner at a point.
    Label {
        /// Anchor.
        at: Point,
        /// Text.
        text: String,
        /// Colour.
        color: Color32,
    },
}

impl Prim {
    /// The frame-coordinate box `(x0, y0, x1, y1)` the primitive can touch
    /// (screen-sized markers count as a point).
    pub fn bounds(&self) -> (f64, f64, f64, f64) {
        let rect_box = |r: &Rect| {
            (
                r.x as f64 - 0.5,
                r.y as f64 - 0.5,
                r.right() as f64 - 0.5,
                r.bottom() as f64 - 0.5,
            )
        };
        match self {
            Prim::Rect { rect, .. } | Prim::Mask { rect, .. } => rect_box(rect),
            Prim::Square { at, size, .. } => (at.x - size, at.y - size, at.x + size, at.y + size),
            Prim::Marker { at, .. } | Prim::Label { at, .. } => (at.x, at.y, at.x, at.y),
            Prim::Circle { center, radius, .. } => (
                center.x - radius,
                center.y - radius,
                center.x + radius,
                center.y + radius,
            ),
            Prim::Ellipse {
                center,
                semi_major,
                semi_minor,
                ..
            } => {
                let r = semi_major.abs().max(semi_minor.abs());
                (center.x - r, center.y - r, center.x + r, center.y + r)
            }
            Prim::Segment { from, to, .. } => (
                from.x.min(to.x),
                from.y.min(to.y),
                from.x.max(to.x),
                from.y.max(to.y),
            ),
        }
    }
}

/// Maps frame coordinates to screen points: `screen = origin + zoom · (x, y)`.
///
/// `origin` is where the centre of pixel (0, 0) lands, so the image texture
/// spans `origin − zoom/2 … origin + zoom · (W − ½)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ViewTransform {
    /// Screen position of frame point (0, 0).
    pub origin: Pos2,
    /// Screen points per frame pixel.
    pub zoom: f32,
}

impl ViewTransform {
    /// Frame point → screen.
    pub fn to_screen(&self, p: Point) -> Pos2 {
        Pos2::new(
            (self.origin.x as f64 + p.x * self.zoom as f64) as f32,
            (self.origin.y as f64 + p.y * self.zoom as f64) as f32,
        )
    }

    /// Screen → frame point.
    pub fn to_frame(&self, s: Pos2) -> Point {
        Point::new(
            (s.x as f64 - self.origin.x as f64) / self.zoom as f64,
            (s.y as f64 - self.origin.y as f64) / self.zoom as f64,
        )
    }

    /// The screen rectangle of a whole-pixel `Rect` (its pixels' outer edges).
    pub fn rect_to_screen(&self, r: &Rect) -> egui::Rect {
        egui::Rect::from_min_max(
            self.to_screen(Point::new(r.x as f64 - 0.5, r.y as f64 - 0.5)),
            self.to_screen(Point::new(r.right() as f64 - 0.5, r.bottom() as f64 - 0.5)),
        )
    }
}

/// A dark outline under coloured strokes, so they read on white (saturated)
/// discs as well as on a dark background.
const HALO: Color32 = Color32::from_rgba_premultiplied(0, 0, 0, 170);

/// Appends the screen shapes of `prims` that touch the visible frame box
/// `visible` = `(x0, y0, x1, y1)` to `shapes`. `masks[i]` is the texture of
/// `Trace::masks[i]`. Text labels go to `labels` (screen position of their
/// bottom-left corner, text, colour) for the caller's painter. Returns how many
/// primitives were drawn.
pub fn paint(
    prims: &[Prim],
    view: &ViewTransform,
    visible: (f64, f64, f64, f64),
    masks: &[TextureId],
    shapes: &mut Vec<Shape>,
    labels: &mut Vec<(Pos2, String, Color32)>,
) -> usize {
    let mut drawn = 0;
    for p in prims {
        let (x0, y0, x1, y1) = p.bounds();
        if x1 < visible.0 || x0 > visible.2 || y1 < visible.1 || y0 > visible.3 {
            continue;
        }
        drawn += 1;
        match p {
            Prim::Rect {
                rect,
                color,
                width,
                dashed,
            } => {
                let r = view.rect_to_screen(rect);
                let corners = [
                    r.left_top(),
                    r.right_top(),
                    r.right_bottom(),
                    r.left_bottom(),
                    r.left_top(),
                ];
                if *dashed {
                    shapes.extend(Shape::dashed_line(
                        &corners,
                        Stroke::new(width + 2.0, HALO),
                        6.0,
                        4.0,
                    ));
                    shapes.extend(Shape::dashed_line(
                        &corners,
                        Stroke::new(*width, *color),
                        6.0,
                        4.0,
                    ));
                } else {
                    shapes.push(Shape::line(
                        corners.to_vec(),
                        Stroke::new(width + 2.0, HALO),
                    ));
                    shapes.push(Shape::line(corners.to_vec(), Stroke::new(*width, *color)));
                }
            }
            Prim::Square { at, size, color } => {
                let c = view.to_screen(*at);
                let half = (*size as f32 * view.zoom / 2.0).max(0.75);
                shapes.push(Shape::rect_filled(
                    egui::Rect::from_center_size(c, vec2(2.0 * half, 2.0 * half)),
                    0.0,
                    *color,
                ));
            }
            Prim::Marker {
                at,
                shape,
                color,
                size,
            } => marker(view.to_screen(*at), *shape, *color, *size, shapes),
            Prim::Circle {
                center,
                radius,
                color,
                width,
            } => {
                let c = view.to_screen(*center);
                let r = (*radius as f32 * view.zoom).max(0.5);
                shapes.push(Shape::circle_stroke(c, r, Stroke::new(width + 2.0, HALO)));
                shapes.push(Shape::circle_stroke(c, r, Stroke::new(*width, *color)));
            }
            Prim::Ellipse {
                center,
                semi_major,
                semi_minor,
                angle,
                color,
                width,
            } => {
                let c = view.to_screen(*center);
                let radius = vec2(
                    (*semi_major as f32 * view.zoom).max(0.5),
                    (*semi_minor as f32 * view.zoom).max(0.5),
                );
                for (w, col) in [(width + 2.0, HALO), (*width, *color)] {
                    shapes.push(Shape::Ellipse(
                        egui::epaint::EllipseShape::stroke(c, radius, Stroke::new(w, col))
                            .with_angle(*angle as f32),
                    ));
                }
            }
            Prim::Segment {
                from,
                to,
                color,
                width,
            } => {
                let (a, b) = (view.to_screen(*from), view.to_screen(*to));
                shapes.push(Shape::line_segment([a, b], Stroke::new(width + 2.0, HALO)));
                shapes.push(Shape::line_segment([a, b], Stroke::new(*width, *color)));
            }
            Prim::Mask { index, rect, color } => {
                if let Some(tex) = masks.get(*index) {
                    let uv = egui::Rect::from_min_max(Pos2::ZERO, Pos2::new(1.0, 1.0));
                    shapes.push(Shape::image(*tex, view.rect_to_screen(rect), uv, *color));
                }
            }
            Prim::Label { at, text, color } => {
                labels.push((view.to_screen(*at), text.clone(), *color))
            }
        }
    }
    drawn
}

fn marker(c: Pos2, shape: MarkerShape, color: Color32, s: f32, shapes: &mut Vec<Shape>) {
    let seg = |a: Pos2, b: Pos2, shapes: &mut Vec<Shape>| {
        shapes.push(Shape::line_segment([a, b], Stroke::new(3.0, HALO)));
        shapes.push(Shape::line_segment([a, b], Stroke::new(1.5, color)));
    };
    match shape {
        MarkerShape::Dot => {
            shapes.push(Shape::circle_filled(c, s + 0.75, HALO));
            shapes.push(Shape::circle_filled(c, s, color));
        }
        MarkerShape::Plus => {
            seg(c - vec2(s, 0.0), c + vec2(s, 0.0), shapes);
            seg(c - vec2(0.0, s), c + vec2(0.0, s), shapes);
        }
        MarkerShape::Saltire => {
            seg(c - vec2(s, s), c + vec2(s, s), shapes);
            seg(c + vec2(-s, s), c + vec2(s, -s), shapes);
        }
        MarkerShape::Diamond => {
            let pts = vec![
                c - vec2(0.0, s),
                c + vec2(s, 0.0),
                c + vec2(0.0, s),
                c - vec2(s, 0.0),
                c - vec2(0.0, s),
            ];
            shapes.push(Shape::line(pts.clone(), Stroke::new(3.5, HALO)));
            shapes.push(Shape::line(pts, Stroke::new(1.75, color)));
        }
        MarkerShape::Crosshair => {
            let gap = (s * 0.3).max(2.0);
            for d in [
                vec2(1.0, 0.0),
                vec2(-1.0, 0.0),
                vec2(0.0, 1.0),
                vec2(0.0, -1.0),
            ] {
                seg(c + d * gap, c + d * s, shapes);
            }
        }
    }
}

/// Points as fixed-size markers.
pub(crate) fn markers(
    points: &[Point],
    shape: MarkerShape,
    color: Color32,
    size: f32,
    out: &mut Vec<Prim>,
) {
    out.extend(
        points
            .iter()
            .filter(|p| p.is_finite())
            .map(|&at| Prim::Marker {
                at,
                shape,
                color,
                size,
            }),
    );
}

/// Whole-pixel rectangles.
pub(crate) fn rects(rects: &[Rect], color: Color32, width: f32, dashed: bool, out: &mut Vec<Prim>) {
    out.extend(rects.iter().map(|&rect| Prim::Rect {
        rect,
        color,
        width,
        dashed,
    }));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pixel_centre_convention_on_screen() {
        let v = ViewTransform {
            origin: Pos2::new(100.0, 50.0),
            zoom: 10.0,
        };
        // Pixel (0, 0) covers [-0.5, 0.5]²: its screen square is centred on the origin.
        let r = v.rect_to_screen(&Rect::new(0, 0, 1, 1));
        assert_eq!(r.center(), Pos2::new(100.0, 50.0));
        assert_eq!(r.width(), 10.0);
        // A 6×6 ROI at (3, 4) spans frame [2.5, 8.5] × [3.5, 9.5].
        let r = v.rect_to_screen(&Rect::new(3, 4, 6, 6));
        assert_eq!(r.min, Pos2::new(125.0, 85.0));
        assert_eq!(r.max, Pos2::new(185.0, 145.0));
        let p = Point::new(12.34, 5.67);
        let back = v.to_frame(v.to_screen(p));
        assert!((back.x - p.x).abs() < 1e-4 && (back.y - p.y).abs() < 1e-4);
    }

    #[test]
    fn culling_skips_what_is_off_screen() {
        let v = ViewTransform {
            origin: Pos2::ZERO,
            zoom: 1.0,
        };
        let prims = vec![
            Prim::Marker {
                at: Point::new(5.0, 5.0),
                shape: MarkerShape::Dot,
                color: Color32::RED,
                size: 2.0,
            },
            Prim::Marker {
                at: Point::new(500.0, 5.0),
                shape: MarkerShape::Dot,
                color: Color32::RED,
                size: 2.0,
            },
            Prim::Circle {
                center: Point::new(-20.0, 5.0),
                radius: 25.0,
                color: Color32::RED,
                width: 1.0,
            },
        ];
        let mut shapes = Vec::new();
        assert_eq!(
            paint(
                &prims,
                &v,
                (0.0, 0.0, 100.0, 100.0),
                &[],
                &mut shapes,
                &mut Vec::new()
            ),
            2
        );
    }
}
