//! From primitives to the screen: the frame → screen transform of the canvas,
//! culling to the visible part of the frame, and the egui shapes of each
//! primitive (with a dark halo so they read on bright and dark pixels alike).

use egui::{Color32, Pos2, Shape, Stroke, TextureId, vec2};
use spot_core::{Point, Rect};

use crate::overlays::prim::{MarkerShape, Prim};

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
