//! What the overlays build: the drawing primitives in frame coordinates, the
//! input an overlay is built from, and the helpers the overlay files share.

use egui::Color32;
use spot_core::{Point, Rect};

use crate::engine::FrameResult;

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
