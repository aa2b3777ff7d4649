//! Moving targets: paper 1's rail profile, the camera, and the 12-LED target.
//!
//! # The rail profile (paper 1 §4.2.1)
//!
//! Static 400 ms; +5 m/s² up to 2 m/s (0.4 s); cruise 400 ms; −6.25 m/s² to 0
//! (0.32 s); static 400 ms; −8.75 m/s² to −2 m/s (0.2286 s); cruise 400 ms;
//! +10 m/s² to 0 (0.2 s); static 400 ms. Total 3.1486 s. [`RailProfile`] is
//! exact and piecewise analytic (quadratic position per segment).
//!
//! Travel: the carriage goes out 1.52 m (0.4 + 0.8 + 0.32) and comes back
//! 1.2286 m (0.2286 + 0.8 + 0.2), ending 0.2914 m from its start; the path length
//! is 2.7486 m. Paper 1 says "运动全程约 1.36 m" (about 1.36 m overall), which
//! none of these figures matches — its segment durations are "about" values; we
//! keep the printed accelerations, speeds and 400 ms holds exactly.
//!
//! # Camera and target
//!
//! [`Camera::paper1`]: 50 mm lens, 3.45 µm pixels, 2432 × 2048 (HIKROBOT
//! MV-CH050-10CM), pinhole model with the principal point at the frame centre;
//! `f/(Z·p)` = 1449 px/m at 10 m.
//!
//! [`Target::paper1`]: 12 LEDs on a 4 × 3 grid of 40 mm pitch (120 × 80 mm), in a
//! plane facing the camera. Spot diameter `D(Z) = d_LED·f/(Z·p) + D_halo` with an
//! emitter of `d_LED` = 7.245 mm and an over-exposure halo `D_halo` = 4.5 px, so
//! that `D(10 m)` = 15 px and `D(30 m)` = 8 px (paper 1: 8–15 px over 10–30 m). A
//! pure `1/Z` law cannot give both (15 px at 10 m would be 5 px at 30 m); the
//! constant term is the part of the PSF wings lifted above full scale by
//! over-exposure, which does not shrink with distance. The plateau brightness is
//! independent of `Z` (surface brightness is conserved).
//!
//! # The two rail set-ups (paper 1 Fig. 9)
//!
//! * [`RailMode::Transverse`]: rail ⟂ optical axis, along the image x axis, at
//!   distance `Z`. The target centre starts at `X = −0.76 m` (half the 1.52 m
//!   excursion left of the axis), `Y = 0`, so the motion is centred in the frame:
//!   at 10 m the LEDs span x ≈ 27 … 2405 px of 2432, the tightest case.
//! * [`RailMode::AlongAxis`]: rail ∥ optical axis. The target starts at distance
//!   `Z` and moves away (`Z(t) = Z₀ + s(t)`, up to `Z₀ + 1.52 m`), its centre
//!   offset by (0.25 m, 0.15 m) from the axis so that the pattern both scales and
//!   drifts radially about the principal point (362 × 217 px off-centre at 10 m).
//!
//! Frames are instantaneous: the model has no exposure smear (at 2 m/s and 10 m
//! the image moves 2.9 px per millisecond of exposure).
//!
//! ```
//! use spot_core::sim::motion::{Phase, RailMode, RailProfile, RailSetup};
//! let p = RailProfile::paper1();
//! assert!((p.duration() - 3.148_571_428_571_4).abs() < 1e-9);
//! assert_eq!(p.velocity(1.0), 2.0);
//! assert_eq!(p.phase(0.5), Phase::Accelerating { acceleration: 5.0 });
//! let setup = RailSetup::paper1(RailMode::Transverse, 10.0);
//! let leds = setup.leds(0.0);
//! assert_eq!(leds.len(), 12);
//! assert!((leds[0].diameter - 15.0).abs() < 1e-9);
//! ```

use crate::error::{Error, check};
use crate::geom::Point;

/// What the carriage is doing in a segment of the profile.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Phase {
    /// At rest.
    Static,
    /// Speed increasing (acceleration with the velocity's sign), m/s².
    Accelerating {
        /// Signed acceleration, m/s².
        acceleration: f64,
    },
    /// Constant, non-zero velocity.
    Cruising {
        /// Signed velocity, m/s.
        velocity: f64,
    },
    /// Speed decreasing (acceleration against the velocity), m/s².
    Decelerating {
        /// Signed acceleration, m/s².
        acceleration: f64,
    },
}

impl Phase {
    /// The segment's acceleration, m/s² (0 when static or cruising).
    pub fn acceleration(&self) -> f64 {
        match *self {
            Phase::Accelerating { acceleration } | Phase::Decelerating { acceleration } => {
                acceleration
            }
            Phase::Static | Phase::Cruising { .. } => 0.0,
        }
    }
}

/// One constant-acceleration segment.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Segment {
    /// Start time, s.
    pub start: f64,
    /// Duration, s.
    pub duration: f64,
    /// Acceleration, m/s².
    pub acceleration: f64,
    /// Velocity at the start, m/s.
    pub v0: f64,
    /// Position at the start, m.
    pub x0: f64,
}

impl Segment {
    fn position(&self, dt: f64) -> f64 {
        self.x0 + self.v0 * dt + 0.5 * self.acceleration * dt * dt
    }
    fn velocity(&self, dt: f64) -> f64 {
        self.v0 + self.acceleration * dt
    }
    fn phase(&self) -> Phase {
        let v_mid = self.velocity(0.5 * self.duration);
        if self.acceleration == 0.0 {
            if self.v0 == 0.0 {
                Phase::Static
            } else {
                Phase::Cruising { velocity: self.v0 }
            }
        } else if self.acceleration * v_mid > 0.0 {
            Phase::Accelerating {
                acceleration: self.acceleration,
            }
        } else {
            Phase::Decelerating {
                acceleration: self.acceleration,
            }
        }
    }
}

/// A piecewise constant-acceleration motion starting at rest at position 0.
/// Before `t = 0` the carriage is at its start; after the end, at its end.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct RailProfile {
    segments: Vec<Segment>,
}

impl RailProfile {
    /// Paper 1 §4.2.1 (see the [module docs](self)).
    pub fn paper1() -> Self {
        let steps = [
            (0.4, 0.0),
            (2.0 / 5.0, 5.0),
            (0.4, 0.0),
            (2.0 / 6.25, -6.25),
            (0.4, 0.0),
            (2.0 / 8.75, -8.75),
            (0.4, 0.0),
            (2.0 / 10.0, 10.0),
            (0.4, 0.0),
        ];
        // The durations above are all finite and positive.
        RailProfile::from_steps(&steps).unwrap_or(RailProfile {
            segments: Vec::new(),
        })
    }

    /// A profile from `(duration s, acceleration m/s²)` steps, starting at rest at 0.
    pub fn from_steps(steps: &[(f64, f64)]) -> Result<Self, Error> {
        if steps.is_empty() {
            return Err(Error::invalid(
                "steps",
                "[]",
                "at least one (duration, acceleration) step",
            ));
        }
        let mut segments = Vec::with_capacity(steps.len());
        let (mut t, mut x, mut v) = (0.0, 0.0, 0.0);
        for (i, &(duration, acceleration)) in steps.iter().enumerate() {
            check::in_range(&format!("steps[{i}].duration"), duration, 1e-9, 1e6)?;
            check::in_range(&format!("steps[{i}].acceleration"), acceleration, -1e4, 1e4)?;
            let s = Segment {
                start: t,
                duration,
                acceleration,
                v0: v,
                x0: x,
            };
            x = s.position(duration);
            v = s.velocity(duration);
            // Snap round-off so that a profile meant to stop does stop.
            if v.abs() < 1e-12 {
                v = 0.0;
            }
            t += duration;
            segments.push(s);
        }
        Ok(RailProfile { segments })
    }

    /// The segments in time order.
    pub fn segments(&self) -> &[Segment] {
        &self.segments
    }

    /// Total duration, s.
    pub fn duration(&self) -> f64 {
        self.segments.last().map_or(0.0, |s| s.start + s.duration)
    }

    /// The segment active at `t` and the time into it (clamped to the profile).
    fn at(&self, t: f64) -> Option<(&Segment, f64)> {
        let first = self.segments.first()?;
        if t.is_nan() || t <= first.start {
            return Some((first, 0.0));
        }
        let i = self
            .segments
            .partition_point(|s| s.start <= t)
            .saturating_sub(1);
        let s = &self.segments[i];
        Some((s, (t - s.start).min(s.duration)))
    }

    /// Position at time `t`, m.
    pub fn position(&self, t: f64) -> f64 {
        self.at(t).map_or(0.0, |(s, dt)| s.position(dt))
    }

    /// Velocity at time `t`, m/s (0 outside the profile).
    pub fn velocity(&self, t: f64) -> f64 {
        if !(0.0..self.duration()).contains(&t) {
            return self.end_velocity_if_after(t);
        }
        self.at(t).map_or(0.0, |(s, dt)| s.velocity(dt))
    }

    fn end_velocity_if_after(&self, t: f64) -> f64 {
        match self.segments.last() {
            Some(s) if t >= self.duration() => s.velocity(s.duration),
            _ => 0.0,
        }
    }

    /// Acceleration at time `t`, m/s² (right-continuous; 0 outside the profile).
    pub fn acceleration(&self, t: f64) -> f64 {
        if !(0.0..self.duration()).contains(&t) {
            return 0.0;
        }
        self.at(t).map_or(0.0, |(s, _)| s.acceleration)
    }

    /// The phase at time `t` (static outside the profile if the ends are at rest).
    pub fn phase(&self, t: f64) -> Phase {
        if !(0.0..self.duration()).contains(&t) {
            let v = self.end_velocity_if_after(t);
            return if v == 0.0 {
                Phase::Static
            } else {
                Phase::Cruising { velocity: v }
            };
        }
        self.at(t).map_or(Phase::Static, |(s, _)| s.phase())
    }

    /// Smallest and largest positions over the motion, m.
    pub fn extent(&self) -> (f64, f64) {
        let mut lo = 0.0f64;
        let mut hi = 0.0f64;
        for s in &self.segments {
            let mut consider = |x: f64| {
                lo = lo.min(x);
                hi = hi.max(x);
            };
            consider(s.position(s.duration));
            if s.acceleration != 0.0 {
                let t_turn = -s.v0 / s.acceleration;
                if t_turn > 0.0 && t_turn < s.duration {
                    consider(s.position(t_turn));
                }
            }
        }
        (lo, hi)
    }

    /// Distance travelled (path length), m.
    pub fn path_length(&self) -> f64 {
        let mut total = 0.0;
        for s in &self.segments {
            let mut cuts = vec![0.0, s.duration];
            if s.acceleration != 0.0 {
                let t_turn = -s.v0 / s.acceleration;
                if t_turn > 0.0 && t_turn < s.duration {
                    cuts.insert(1, t_turn);
                }
            }
            for w in cuts.windows(2) {
                total += (s.position(w[1]) - s.position(w[0])).abs();
            }
        }
        total
    }
}

/// A pinhole camera.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Camera {
    /// Focal length, m.
    pub focal_m: f64,
    /// Pixel pitch, m.
    pub pixel_m: f64,
    /// Frame width, px.
    pub width: usize,
    /// Frame height, px.
    pub height: usize,
}

impl Default for Camera {
    fn default() -> Self {
        Camera::paper1()
    }
}

impl Camera {
    /// Paper 1 §4.2: 50 mm lens, 3.45 µm pixels, 2432 × 2048.
    pub fn paper1() -> Self {
        Camera {
            focal_m: 0.05,
            pixel_m: 3.45e-6,
            width: 2432,
            height: 2048,
        }
    }

    /// Image scale at distance `z`, px per metre: `f / (z · p)`.
    pub fn px_per_m(&self, z: f64) -> f64 {
        self.focal_m / (z * self.pixel_m)
    }

    /// The principal point (frame centre), px.
    pub fn principal_point(&self) -> Point {
        Point::new(
            0.5 * (self.width as f64 - 1.0),
            0.5 * (self.height as f64 - 1.0),
        )
    }

    /// The image of camera-frame point `(x, y, z)` (m; z along the optical axis,
    /// x right, y down); `None` behind or too close to the lens.
    pub fn project(&self, x: f64, y: f64, z: f64) -> Option<Point> {
        if z.is_nan() || z <= self.focal_m || !x.is_finite() || !y.is_finite() {
            return None;
        }
        let k = self.px_per_m(z);
        let c = self.principal_point();
        Some(Point::new(c.x + x * k, c.y + y * k))
    }
}

/// A rigid LED target.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Target {
    /// LED centres in the target plane about its centre, m (x right, y down).
    pub leds: Vec<(f64, f64)>,
    /// Emitter diameter, m.
    pub led_diameter_m: f64,
    /// Over-exposure halo added to the geometric image diameter, px.
    pub halo_px: f64,
}

impl Default for Target {
    fn default() -> Self {
        Target::paper1()
    }
}

impl Target {
    /// 12 LEDs on a 4 × 3 grid, 40 mm pitch; `D(10 m)` = 15 px, `D(30 m)` = 8 px
    /// with [`Camera::paper1`] (see the [module docs](self)).
    pub fn paper1() -> Self {
        let mut leds = Vec::with_capacity(12);
        for row in 0..3 {
            for col in 0..4 {
                leds.push((-0.06 + 0.04 * col as f64, -0.04 + 0.04 * row as f64));
            }
        }
        // D = a/Z + b with D(10) = 15 and D(30) = 8: a = 105 px·m, b = 4.5 px, and
        // d_LED = a·p/f.
        Target {
            leds,
            led_diameter_m: 105.0 * 3.45e-6 / 0.05,
            halo_px: 4.5,
        }
    }

    /// Spot diameter at distance `z` through `camera`, px.
    pub fn spot_diameter(&self, camera: &Camera, z: f64) -> f64 {
        self.led_diameter_m * camera.px_per_m(z) + self.halo_px
    }
}

/// How the rail is placed relative to the camera (paper 1 Fig. 9).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum RailMode {
    /// Rail perpendicular to the optical axis: the target moves across the image.
    Transverse,
    /// Rail along the optical axis: the distance changes, the pattern scales.
    AlongAxis,
}

impl std::str::FromStr for RailMode {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self, Error> {
        match s {
            "transverse" => Ok(RailMode::Transverse),
            "along-axis" | "axial" => Ok(RailMode::AlongAxis),
            _ => Err(Error::invalid("mode", s, "`transverse` or `along-axis`")),
        }
    }
}

/// One LED's image at an instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LedImage {
    /// LED number (0 ..= 11 for the paper-1 target), row-major on the grid.
    pub id: u32,
    /// Image position, px.
    pub center: Point,
    /// Spot diameter, px.
    pub diameter: f64,
}

/// Camera, target, rail profile and placement: the paper-1 moving-target experiment.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct RailSetup {
    /// The camera.
    pub camera: Camera,
    /// The target.
    pub target: Target,
    /// The motion.
    pub profile: RailProfile,
    /// Rail placement.
    pub mode: RailMode,
    /// Test distance, m: camera to rail (transverse) or to the start (along-axis).
    pub distance_m: f64,
}

/// Lateral offset of the target centre from the optical axis in the along-axis
/// set-up, m.
pub const ALONG_AXIS_OFFSET_M: (f64, f64) = (0.25, 0.15);

impl RailSetup {
    /// Paper 1's camera, target and profile in `mode` at `distance_m`.
    pub fn paper1(mode: RailMode, distance_m: f64) -> Self {
        RailSetup {
            camera: Camera::paper1(),
            target: Target::paper1(),
            profile: RailProfile::paper1(),
            mode,
            distance_m,
        }
    }

    /// Target centre in camera coordinates at time `t`, m.
    pub fn target_center(&self, t: f64) -> (f64, f64, f64) {
        let s = self.profile.position(t);
        match self.mode {
            RailMode::Transverse => {
                let (lo, hi) = self.profile.extent();
                (s - 0.5 * (lo + hi), 0.0, self.distance_m)
            }
            RailMode::AlongAxis => (
                ALONG_AXIS_OFFSET_M.0,
                ALONG_AXIS_OFFSET_M.1,
                self.distance_m + s,
            ),
        }
    }

    /// The LED images at time `t`.
    pub fn leds(&self, t: f64) -> Vec<LedImage> {
        let (cx, cy, z) = self.target_center(t);
        let diameter = self.target.spot_diameter(&self.camera, z);
        self.target
            .leds
            .iter()
            .enumerate()
            .filter_map(|(i, &(lx, ly))| {
                self.camera
                    .project(cx + lx, cy + ly, z)
                    .map(|center| LedImage {
                        id: i as u32,
                        center,
                        diameter,
                    })
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper1_profile_segments_and_travel() {
        let p = RailProfile::paper1();
        let d = p.duration();
        assert!((d - (2.0 + 0.4 + 0.32 + 2.0 / 8.75 + 0.2)).abs() < 1e-12);
        // Ends at rest; out 1.52 m, back 1.2286 m.
        assert!(p.velocity(d - 1e-9).abs() < 1e-8);
        let (lo, hi) = p.extent();
        assert_eq!(lo, 0.0);
        assert!((hi - 1.52).abs() < 1e-12);
        let end = p.position(d);
        assert!(
            (end - (1.52 - 2.0 / 8.75 * 1.0 - 0.8 - 0.2)).abs() < 1e-12,
            "end {end}"
        );
        assert!((p.path_length() - (1.52 + 1.52 - end)).abs() < 1e-12);
        // Phases and accelerations at mid-segment.
        let mids: Vec<(Phase, f64)> = p
            .segments()
            .iter()
            .map(|s| {
                let t = s.start + 0.5 * s.duration;
                (p.phase(t), p.acceleration(t))
            })
            .collect();
        use Phase::*;
        let expected = [
            Static,
            Accelerating { acceleration: 5.0 },
            Cruising { velocity: 2.0 },
            Decelerating {
                acceleration: -6.25,
            },
            Static,
            Accelerating {
                acceleration: -8.75,
            },
            Cruising { velocity: -2.0 },
            Decelerating { acceleration: 10.0 },
            Static,
        ];
        for ((ph, a), e) in mids.iter().zip(expected) {
            assert_eq!(*ph, e);
            assert_eq!(*a, e.acceleration());
        }
        // Outside the profile: at rest at the ends.
        assert_eq!(p.position(-1.0), 0.0);
        assert_eq!(p.position(100.0), end);
        assert_eq!(p.velocity(100.0), 0.0);
        assert_eq!(p.phase(-0.1), Static);
        assert_eq!(p.position(f64::NAN), 0.0);
    }

    #[test]
    fn position_and_velocity_are_continuous_and_consistent() {
        let p = RailProfile::paper1();
        for s in p.segments().iter().skip(1) {
            let t = s.start;
            let eps = 1e-9;
            assert!((p.position(t - eps) - p.position(t + eps)).abs() < 1e-8);
            assert!((p.velocity(t - eps) - p.velocity(t + eps)).abs() < 1e-7);
        }
        // v = dx/dt and a = dv/dt inside segments.
        for k in 1..300 {
            let t = k as f64 * p.duration() / 300.0;
            let h = 1e-6;
            let v = (p.position(t + h) - p.position(t - h)) / (2.0 * h);
            assert!((v - p.velocity(t)).abs() < 1e-5, "t={t}");
        }
        // Integral of the velocity = end position (trapezoid, fine steps).
        let n = 200_000;
        let dt = p.duration() / n as f64;
        let integral: f64 = (0..n)
            .map(|k| 0.5 * (p.velocity(k as f64 * dt) + p.velocity((k + 1) as f64 * dt)) * dt)
            .sum();
        assert!((integral - p.position(p.duration())).abs() < 1e-6);
        assert!(RailProfile::from_steps(&[]).is_err());
        assert!(RailProfile::from_steps(&[(f64::NAN, 1.0)]).is_err());
    }

    #[test]
    fn camera_and_target_scale() {
        let c = Camera::paper1();
        assert!((c.px_per_m(10.0) - 1_449.275_362_318_840_6).abs() < 1e-9);
        let t = Target::paper1();
        assert!((t.spot_diameter(&c, 10.0) - 15.0).abs() < 1e-9);
        assert!((t.spot_diameter(&c, 30.0) - 8.0).abs() < 1e-9);
        assert!((t.spot_diameter(&c, 20.0) - 9.75).abs() < 1e-9);
        assert_eq!(c.project(0.0, 0.0, 10.0), Some(c.principal_point()));
        assert_eq!(c.project(0.0, 0.0, 0.01), None);
    }

    #[test]
    fn whole_motion_stays_in_frame_at_every_distance() {
        for mode in [RailMode::Transverse, RailMode::AlongAxis] {
            for z in [10.0, 20.0, 30.0] {
                let s = RailSetup::paper1(mode, z);
                let (mut xmin, mut xmax, mut ymin, mut ymax) =
                    (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
                let n = 2000;
                for k in 0..=n {
                    let t = s.profile.duration() * k as f64 / n as f64;
                    let leds = s.leds(t);
                    assert_eq!(leds.len(), 12);
                    for l in leds {
                        let r = 0.5 * l.diameter + 3.0;
                        xmin = xmin.min(l.center.x - r);
                        xmax = xmax.max(l.center.x + r);
                        ymin = ymin.min(l.center.y - r);
                        ymax = ymax.max(l.center.y + r);
                    }
                }
                println!("{mode:?} {z} m: x {xmin:.1}..{xmax:.1}, y {ymin:.1}..{ymax:.1}");
                assert!(
                    xmin > 0.0 && xmax < 2431.0 && ymin > 0.0 && ymax < 2047.0,
                    "{mode:?} {z}"
                );
            }
        }
        // Along the axis the pattern shrinks as the target moves away.
        let s = RailSetup::paper1(RailMode::AlongAxis, 10.0);
        let (near, far) = (s.leds(0.0), s.leds(1.5));
        assert!(far[0].diameter < near[0].diameter);
        let span = |l: &[LedImage]| l[3].center.x - l[0].center.x;
        assert!(span(&far) < span(&near));
        assert!("along-axis".parse::<RailMode>().unwrap() == RailMode::AlongAxis);
        assert!("sideways".parse::<RailMode>().is_err());
    }
}
