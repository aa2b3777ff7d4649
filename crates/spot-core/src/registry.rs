//! The method registry: every method and its parameters as one [`MethodConfig`],
//! [`build`], which turns a configuration into a [`Locator`], and
//! [`build_tracker`], which turns it into the [`Tracker`] that method is
//! followed through a sequence with.
//!
//! Every method — the adaptive
//! edge path (paper 1), the FPGA reference and fixed-point model (paper 2), the
//! traditional Zernike baseline, the Gaussian fit and the grey centroid — is a
//! `Locator`, built from a [`MethodConfig`] by [`build`]. The CLI, the viewer and
//! the Python bindings reach all of them through this one door.
//!
//! ```
//! use spot_core::registry::{self, MethodConfig};
//! use spot_core::MethodKind;
//! use spot_core::image::{Image, FrameView};
//! use spot_core::math::gauss_pixel_fraction;
//!
//! // A 64×64 16-bit frame: background 100 DN, one Gaussian spot (σ = 1.5 px,
//! // peak 3000 DN) centred at (20.3, 30.7).
//! let img = Image::<u16>::from_fn(64, 64, |x, y| {
//!     let s = 3000.0 * 2.0 * std::f64::consts::PI * 1.5 * 1.5
//!         * gauss_pixel_fraction(x as f64, 20.3, 1.5)
//!         * gauss_pixel_fraction(y as f64, 30.7, 1.5);
//!     (100.0 + s).round() as u16
//! });
//! let mut locator = registry::build(&MethodConfig::default_for(MethodKind::Gauss)).unwrap();
//! let found = locator.locate(FrameView::from(img.view()), None).unwrap();
//! assert_eq!(found.spots.len(), 1);
//! assert!((found.spots[0].x - 20.3).abs() < 0.01 && (found.spots[0].y - 30.7).abs() < 0.01);
//! ```

use crate::adaptive::pipeline::{AdaptiveParams, AdaptivePipeline};
use crate::adaptive::traditional::{TraditionalParams, TraditionalZernike};
use crate::auto::pipeline::{AutoLocator, AutoParams};
use crate::baselines::locators::{CentroidLocator, CentroidParams, GaussLocator, GaussParams};
use crate::error::Error;
use crate::fpga::fixed::FpgaFixed;
use crate::fpga::params::FpgaParams;
use crate::fpga::reference::FpgaReference;
use crate::geom::Rect;
use crate::image::{FrameView, check_saturation};
use crate::locator::{Locator, SequenceLocator, TrackState};
use crate::spot::{Detections, MethodKind};
use crate::trace::Trace;
use crate::track::{Tracker, TrackerParams};

/// A method and its parameters: what [`build`] turns into a [`Locator`].
///
/// Serialised (feature `serde`) as `{"method": "gauss", "params": {...}}`, the
/// format `spot params` prints and `spot detect --params` reads.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(tag = "method", content = "params", rename_all = "kebab-case")
)]
#[non_exhaustive]
// One config per run or per locator: its size does not matter, and boxed
// variants would make every match and constructor noisier.
#[allow(clippy::large_enum_variant)]
pub enum MethodConfig {
    /// [`MethodKind::Auto`], the default.
    Auto(AutoParams),
    /// [`MethodKind::Centroid`].
    Centroid(CentroidParams),
    /// [`MethodKind::Gauss`].
    Gauss(GaussParams),
    /// [`MethodKind::Adaptive`].
    Adaptive(AdaptiveParams),
    /// [`MethodKind::Zernike`].
    Zernike(TraditionalParams),
    /// [`MethodKind::Fpga`].
    Fpga(FpgaParams),
    /// [`MethodKind::FpgaFixed`] (the same parameters; the arithmetic differs).
    FpgaFixed(FpgaParams),
}

/// Applies `$body` to the parameters inside whichever variant `$config` is.
macro_rules! with_params {
    ($config:expr, |$p:ident| $body:expr) => {
        match $config {
            MethodConfig::Auto($p) => $body,
            MethodConfig::Centroid($p) => $body,
            MethodConfig::Gauss($p) => $body,
            MethodConfig::Adaptive($p) => $body,
            MethodConfig::Zernike($p) => $body,
            MethodConfig::Fpga($p) => $body,
            MethodConfig::FpgaFixed($p) => $body,
        }
    };
}

impl MethodConfig {
    /// The corrected defaults of a method.
    pub fn default_for(kind: MethodKind) -> MethodConfig {
        match kind {
            MethodKind::Auto => MethodConfig::Auto(AutoParams::default()),
            MethodKind::Centroid => MethodConfig::Centroid(CentroidParams::default()),
            MethodKind::Gauss => MethodConfig::Gauss(GaussParams::default()),
            MethodKind::Adaptive => MethodConfig::Adaptive(AdaptiveParams::default()),
            MethodKind::Zernike => MethodConfig::Zernike(TraditionalParams::default()),
            MethodKind::Fpga => MethodConfig::Fpga(FpgaParams::default()),
            MethodKind::FpgaFixed => MethodConfig::FpgaFixed(FpgaParams::default()),
        }
    }

    /// The paper-as-printed preset of a method (the defaults for methods that
    /// do not come from one of the papers).
    pub fn paper_exact(kind: MethodKind) -> MethodConfig {
        match kind {
            MethodKind::Adaptive => MethodConfig::Adaptive(AdaptiveParams::paper_exact()),
            MethodKind::Zernike => MethodConfig::Zernike(TraditionalParams::paper_exact()),
            MethodKind::Fpga => MethodConfig::Fpga(FpgaParams::paper_exact()),
            MethodKind::FpgaFixed => MethodConfig::FpgaFixed(FpgaParams::paper_exact()),
            MethodKind::Auto | MethodKind::Centroid | MethodKind::Gauss => {
                MethodConfig::default_for(kind)
            }
        }
    }

    /// Which method this configures.
    pub fn kind(&self) -> MethodKind {
        match self {
            MethodConfig::Auto(_) => MethodKind::Auto,
            MethodConfig::Centroid(_) => MethodKind::Centroid,
            MethodConfig::Gauss(_) => MethodKind::Gauss,
            MethodConfig::Adaptive(_) => MethodKind::Adaptive,
            MethodConfig::Zernike(_) => MethodKind::Zernike,
            MethodConfig::Fpga(_) => MethodKind::Fpga,
            MethodConfig::FpgaFixed(_) => MethodKind::FpgaFixed,
        }
    }

    /// The saturation level in grey values (`None` = the frame's own level,
    /// [`crate::image::SignalDepth`]).
    pub fn saturation(&self) -> Option<u32> {
        match self {
            MethodConfig::Auto(p) => p.saturation,
            MethodConfig::Centroid(p) => p.saturation,
            MethodConfig::Gauss(p) => p.saturation,
            MethodConfig::Adaptive(p) => p.saturation,
            MethodConfig::Zernike(p) => p.pipeline.saturation,
            MethodConfig::Fpga(p) | MethodConfig::FpgaFixed(p) => p.stream.saturation,
        }
    }

    /// Sets the saturation level, wherever the method keeps it.
    pub fn set_saturation(&mut self, saturation: Option<u32>) {
        match self {
            MethodConfig::Auto(p) => p.saturation = saturation,
            MethodConfig::Centroid(p) => p.saturation = saturation,
            MethodConfig::Gauss(p) => p.saturation = saturation,
            MethodConfig::Adaptive(p) => p.saturation = saturation,
            MethodConfig::Zernike(p) => p.pipeline.saturation = saturation,
            MethodConfig::Fpga(p) | MethodConfig::FpgaFixed(p) => p.stream.saturation = saturation,
        }
    }

    /// Checks every parameter; the saturation level once for every method
    /// ([`crate::image::check_saturation`]: 1..=65535 or unset).
    pub fn validate(&self) -> Result<(), Error> {
        check_saturation("saturation", self.saturation())?;
        with_params!(self, |p| p.validate())
    }

    /// The configuration with parameters replaced by dotted key
    /// (see [`crate::config::apply_overrides`]).
    #[cfg(feature = "serde")]
    pub fn with_overrides(
        &self,
        overrides: &[(String, serde_json::Value)],
    ) -> Result<MethodConfig, Error> {
        use crate::config::apply_overrides;
        let context = format!("method `{}`", self.kind());
        Ok(match self {
            MethodConfig::Auto(p) => MethodConfig::Auto(apply_overrides(p, overrides, &context)?),
            MethodConfig::Centroid(p) => {
                MethodConfig::Centroid(apply_overrides(p, overrides, &context)?)
            }
            MethodConfig::Gauss(p) => MethodConfig::Gauss(apply_overrides(p, overrides, &context)?),
            MethodConfig::Adaptive(p) => {
                MethodConfig::Adaptive(apply_overrides(p, overrides, &context)?)
            }
            MethodConfig::Zernike(p) => {
                MethodConfig::Zernike(apply_overrides(p, overrides, &context)?)
            }
            MethodConfig::Fpga(p) => MethodConfig::Fpga(apply_overrides(p, overrides, &context)?),
            MethodConfig::FpgaFixed(p) => {
                MethodConfig::FpgaFixed(apply_overrides(p, overrides, &context)?)
            }
        })
    }

    /// The configuration with a partial JSON parameter object merged in (see
    /// [`crate::config::apply_patch`]); accepts the bare `params` object or a whole
    /// `{"method": …, "params": {…}}` document of the same method.
    #[cfg(feature = "serde")]
    pub fn with_patch(&self, patch: &serde_json::Value) -> Result<MethodConfig, Error> {
        use crate::config::apply_patch;
        let patch = match (patch.get("method"), patch.get("params")) {
            (Some(m), Some(p)) => {
                let name = m.as_str().unwrap_or_default();
                let kind: MethodKind = name.parse()?;
                if kind != self.kind() {
                    return Err(Error::invalid(
                        "method",
                        name,
                        &format!(
                            "parameters for `{}` (the method being configured)",
                            self.kind()
                        ),
                    ));
                }
                p
            }
            _ => patch,
        };
        let context = format!("method `{}`", self.kind());
        Ok(match self {
            MethodConfig::Auto(p) => MethodConfig::Auto(apply_patch(p, patch, &context)?),
            MethodConfig::Centroid(p) => MethodConfig::Centroid(apply_patch(p, patch, &context)?),
            MethodConfig::Gauss(p) => MethodConfig::Gauss(apply_patch(p, patch, &context)?),
            MethodConfig::Adaptive(p) => MethodConfig::Adaptive(apply_patch(p, patch, &context)?),
            MethodConfig::Zernike(p) => MethodConfig::Zernike(apply_patch(p, patch, &context)?),
            MethodConfig::Fpga(p) => MethodConfig::Fpga(apply_patch(p, patch, &context)?),
            MethodConfig::FpgaFixed(p) => MethodConfig::FpgaFixed(apply_patch(p, patch, &context)?),
        })
    }

    /// Every dotted parameter key [`MethodConfig::with_overrides`] accepts.
    #[cfg(feature = "serde")]
    pub fn keys(&self) -> Vec<String> {
        with_params!(self, |p| crate::config::param_keys(p))
    }
}

/// Builds the locator a configuration describes (validating it first).
///
/// Every locator built here resolves each frame's signal depth once, on the
/// whole frame ([`resolve_depth`]), hands the frame on with that depth
/// declared, and reports it in [`Detections::depth`]. A method reads it with
/// `view.depth_with(params.saturation)` ([`crate::image::ImageView::depth_with`]).
pub fn build(config: &MethodConfig) -> Result<Box<dyn Locator>, Error> {
    let inner = build_method(config)?;
    Ok(Box::new(DepthResolved {
        inner,
        saturation: config.saturation(),
    }))
}

/// The frame with its signal depth declared: the file's or the data's
/// ([`FrameView::signal_depth`], inferred on the whole frame), with the
/// configured `saturation` applied ([`crate::image::SignalDepth::with_user_saturation`]).
/// What every registry-built locator and tracker does before its method runs.
pub fn resolve_depth(frame: FrameView<'_>, saturation: Option<u32>) -> FrameView<'_> {
    let depth = frame.depth_with(saturation);
    frame.with_depth(depth)
}

/// A method behind [`resolve_depth`]: ROIs (`locate_in`) see the depth of the
/// whole frame, not of the ROI's pixels.
struct DepthResolved<L: ?Sized> {
    inner: Box<L>,
    saturation: Option<u32>,
}

impl Locator for DepthResolved<dyn Locator> {
    fn kind(&self) -> MethodKind {
        self.inner.kind()
    }

    fn locate(
        &mut self,
        frame: FrameView<'_>,
        trace: Option<&mut Trace>,
    ) -> Result<Detections, Error> {
        let frame = resolve_depth(frame, self.saturation);
        let mut d = self.inner.locate(frame, trace)?;
        d.depth = frame.declared_depth();
        Ok(d)
    }

    fn locate_in(
        &mut self,
        frame: FrameView<'_>,
        roi: Rect,
        trace: Option<&mut Trace>,
    ) -> Result<Detections, Error> {
        let frame = resolve_depth(frame, self.saturation);
        let mut d = self.inner.locate_in(frame, roi, trace)?;
        d.depth = frame.declared_depth();
        Ok(d)
    }
}

impl SequenceLocator for DepthResolved<dyn SequenceLocator> {
    fn kind(&self) -> MethodKind {
        self.inner.kind()
    }

    fn process_frame(
        &mut self,
        frame: FrameView<'_>,
        trace: Option<&mut Trace>,
    ) -> Result<Detections, Error> {
        let frame = resolve_depth(frame, self.saturation);
        let mut d = self.inner.process_frame(frame, trace)?;
        d.depth = frame.declared_depth();
        Ok(d)
    }

    fn reset(&mut self) {
        self.inner.reset();
    }

    fn tracks(&self) -> Vec<TrackState> {
        self.inner.tracks()
    }
}

/// The method's own locator, without [`resolve_depth`].
fn build_method(config: &MethodConfig) -> Result<Box<dyn Locator>, Error> {
    config.validate()?;
    Ok(match config {
        MethodConfig::Auto(p) => Box::new(AutoLocator::new(p.clone())?),
        MethodConfig::Centroid(p) => Box::new(CentroidLocator::new(p.clone())?),
        MethodConfig::Gauss(p) => Box::new(GaussLocator::new(p.clone())?),
        MethodConfig::Adaptive(p) => Box::new(AdaptivePipeline::new(p.clone())?),
        MethodConfig::Zernike(p) => Box::new(TraditionalZernike::new(p.clone())?),
        MethodConfig::Fpga(p) => Box::new(FpgaReference::new(p.clone())?),
        MethodConfig::FpgaFixed(p) => Box::new(FpgaFixed::new(p.clone())?),
    })
}

/// Builds the tracker for a method configuration (validating it first). For
/// [`MethodConfig::Fpga`] and [`MethodConfig::FpgaFixed`] this is the FPGA
/// path's own streaming α-β tracker ([`Tracker::with_sequence`]); every other
/// method is run in the predicted ROI ([`Tracker::new`]). Every front end drives
/// one type.
pub fn build_tracker(config: &MethodConfig, params: TrackerParams) -> Result<Tracker, Error> {
    config.validate()?;
    let seq = |inner: Box<dyn SequenceLocator>| -> Box<dyn SequenceLocator> {
        Box::new(DepthResolved {
            inner,
            saturation: config.saturation(),
        })
    };
    match config {
        MethodConfig::Fpga(p) => {
            Tracker::with_sequence(seq(Box::new(FpgaReference::new(p.clone())?)), params)
        }
        MethodConfig::FpgaFixed(p) => {
            Tracker::with_sequence(seq(Box::new(FpgaFixed::new(p.clone())?)), params)
        }
        other => Tracker::new(build(other)?, params),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::{DepthSource, Image};

    #[test]
    fn every_method_builds_from_defaults_and_paper_presets() {
        for kind in MethodKind::ALL {
            for config in [
                MethodConfig::default_for(kind),
                MethodConfig::paper_exact(kind),
            ] {
                assert_eq!(config.kind(), kind);
                let locator = build(&config).unwrap_or_else(|e| panic!("{kind}: {e}"));
                assert_eq!(locator.kind(), kind);
            }
            assert_eq!(kind.name().parse::<MethodKind>().unwrap(), kind);
        }
        let e = "gaussian".parse::<MethodKind>().unwrap_err().to_string();
        assert!(e.contains("fpga-fixed") && e.contains("gaussian"), "{e}");
    }

    #[test]
    fn saturation_is_set_where_each_method_keeps_it() {
        for kind in MethodKind::ALL {
            let mut c = MethodConfig::default_for(kind);
            c.set_saturation(Some(4095));
            assert_eq!(c.saturation(), Some(4095), "{kind}");
        }
    }

    #[cfg(feature = "serde")]
    #[test]
    fn configs_round_trip_through_json_and_reject_unknown_keys() {
        for kind in MethodKind::ALL {
            let c = MethodConfig::paper_exact(kind);
            let text = serde_json::to_string(&c).unwrap();
            let back: MethodConfig = serde_json::from_str(&text).unwrap();
            assert_eq!(back, c, "{kind}");
            assert!(!c.keys().is_empty());
            let e = c
                .with_overrides(&[("no_such_key".into(), serde_json::json!(1))])
                .unwrap_err();
            assert!(matches!(e, Error::UnknownParameter { .. }), "{e}");
            // A whole paper preset read back onto the corrected defaults is the preset.
            let doc = serde_json::to_value(&c).unwrap();
            assert_eq!(
                MethodConfig::default_for(kind).with_patch(&doc).unwrap(),
                c,
                "{kind}"
            );
        }
        let g = MethodConfig::default_for(MethodKind::Gauss);
        let bad = g.with_overrides(&[("max_iterations".into(), serde_json::json!("many"))]);
        assert!(matches!(bad, Err(Error::InvalidParameter { .. })));
    }

    /// Twelve soft discs (radius 3 px, 1400 DN above a 200 DN background,
    /// noise σ = 8 DN) on a 240×180 frame, at sub-pixel positions; `gain`
    /// scales the whole scene (1 = 12-bit data in 16-bit words, 16 = the same
    /// scene at full 16-bit scale). Returns the frame and the true centres.
    fn disc_scene(gain: f64) -> (Image<u16>, Vec<(f64, f64)>) {
        let mut st = 0x2545_F491_4F6C_DD1Du64;
        let mut uniform = move || {
            st ^= st << 13;
            st ^= st >> 7;
            st ^= st << 17;
            (st >> 11) as f64 / (1u64 << 53) as f64
        };
        let truth: Vec<(f64, f64)> = (0..12)
            .map(|i| {
                let (gx, gy) = ((i % 4) as f64, (i / 4) as f64);
                (40.0 + 50.0 * gx + uniform(), 40.0 + 50.0 * gy + uniform())
            })
            .collect();
        let mut noise = Vec::with_capacity(240 * 180);
        for _ in 0..240 * 180 {
            // Box–Muller.
            let (u, v) = (uniform().max(1e-12), uniform());
            noise.push((-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos());
        }
        let img = Image::from_fn(240, 180, |x, y| {
            let mut v = 200.0 + 8.0 * noise[y * 240 + x];
            for &(cx, cy) in &truth {
                let d = ((x as f64 - cx).powi(2) + (y as f64 - cy).powi(2)).sqrt();
                v += 1400.0 / (1.0 + ((d - 3.0) / 0.5).exp());
            }
            (v * gain).round().clamp(0.0, 65535.0) as u16
        });
        (img, truth)
    }

    fn recall(found: &Detections, truth: &[(f64, f64)]) -> f64 {
        let hit = |&(tx, ty): &(f64, f64)| {
            found
                .spots
                .iter()
                .any(|s| (s.x - tx).hypot(s.y - ty) <= 1.0)
        };
        truth.iter().filter(|t| hit(t)).count() as f64 / truth.len() as f64
    }

    #[test]
    fn every_method_finds_12_bit_data_in_16_bit_words_by_default() {
        let (twelve, truth) = disc_scene(1.0);
        let (full, _) = disc_scene(16.0);
        assert!(twelve.view().max_value() <= 4095);
        for kind in MethodKind::ALL {
            let mut locator = build(&MethodConfig::default_for(kind)).unwrap();
            let d12 = locator
                .locate(FrameView::from(twelve.view()), None)
                .unwrap();
            let d16 = locator.locate(FrameView::from(full.view()), None).unwrap();
            let depth = d12.depth.expect("registry locators report the depth");
            assert_eq!((depth.bits, depth.saturation), (12, 4095), "{kind}");
            assert_eq!(d16.depth.map(|d| d.bits), Some(16), "{kind}");
            let (r12, r16) = (recall(&d12, &truth), recall(&d16, &truth));
            assert!(r16 >= 0.9, "{kind}: the scene at full scale, recall {r16}");
            assert!(
                r12 >= r16,
                "{kind}: 12-bit recall {r12} < 16-bit recall {r16}"
            );
        }
    }

    #[test]
    fn the_configured_saturation_is_validated_once_and_reported() {
        for kind in MethodKind::ALL {
            for bad in [0, 70000] {
                let mut c = MethodConfig::default_for(kind);
                c.set_saturation(Some(bad));
                let e = build(&c).err().expect("refused");
                assert!(e.to_string().contains("saturation"), "{kind} {bad}: {e}");
            }
            // On an 8-bit frame a level above 255 is clamped: 255 flags SATURATED.
            let mut c = MethodConfig::default_for(kind);
            c.set_saturation(Some(4095));
            let img = Image::<u8>::from_fn(64, 64, |x, y| {
                let d = ((x as f64 - 30.2).powi(2) + (y as f64 - 31.7).powi(2)).sqrt();
                (10.0 + 300.0 / (1.0 + ((d - 4.0) / 0.5).exp())).min(255.0) as u8
            });
            let d = build(&c)
                .unwrap()
                .locate(FrameView::from(img.view()), None)
                .unwrap();
            let depth = d.depth.unwrap();
            assert_eq!(
                (depth.saturation, depth.source),
                (255, DepthSource::User),
                "{kind}"
            );
            assert!(!d.spots.is_empty(), "{kind}");
            assert!(
                d.spots
                    .iter()
                    .all(|s| s.flags.contains(crate::spot::Flags::SATURATED)),
                "{kind}: {:?}",
                d.spots
            );
        }
    }

    #[test]
    fn fpga_config_uses_the_streaming_tracker() {
        // Gaussian spots σ = 1.5 (paper 2's regime), moving 1 px per frame.
        let img = |dx: f64| {
            Image::<u8>::from_fn(128, 96, |x, y| {
                let g = |cx: f64, cy: f64| {
                    200.0 * (-((x as f64 - cx).powi(2) + (y as f64 - cy).powi(2)) / 4.5).exp()
                };
                (20.0 + g(30.2 + dx, 40.7) + g(80.6 + dx, 50.3)).round() as u8
            })
        };
        for config in [
            MethodConfig::default_for(MethodKind::Fpga),
            MethodConfig::default_for(MethodKind::FpgaFixed),
        ] {
            let mut t = build_tracker(&config, TrackerParams::default()).unwrap();
            let f0 = t.update(FrameView::from(img(0.0).view()), None).unwrap();
            assert_eq!(f0.born.len(), 2, "{:?}", config.kind());
            for k in 1..5 {
                let f = t
                    .update(FrameView::from(img(k as f64).view()), None)
                    .unwrap();
                assert!(f.born.is_empty() && f.lost.is_empty() && f.roi.is_none());
                let mut ids: Vec<u32> = f.detections.spots.iter().map(|s| s.id).collect();
                ids.sort();
                assert_eq!(ids, f0.born);
                assert!(f.detections.spots.iter().all(|s| s.filtered.is_some()));
            }
            assert_eq!(t.tracks().len(), 2);
            assert!(
                t.tracks().iter().all(|tr| tr.velocity.x > 0.1),
                "{:?}",
                t.tracks()
            );
        }
    }
}
