//! Headless UI tests (egui_kittest, no display, no GPU): the viewer loads a
//! simulated frame, runs each method, and what it draws matches what the core
//! computes — the same trace, one primitive per record at the record's position,
//! and the painted shapes where the canvas transform puts them. Parameter
//! changes (through the UI and through the parameter tree) re-run detection.

use egui::epaint::{CircleShape, EllipseShape};
use egui::{Pos2, Shape};
use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use spot_core::registry;
use spot_core::registry::MethodConfig;
use spot_core::sim::scenarios::{Scenario, ScenarioParams};
use spot_core::{Detections, MethodKind, Trace};
use spot_viewer::overlays::OverlayKind;
use spot_viewer::overlays::prim::{MarkerShape, Prim};
use spot_viewer::{StartOptions, ViewerApp};

/// The scene each method is made for.
fn scenario_for(kind: MethodKind) -> &'static str {
    match kind {
        MethodKind::Adaptive | MethodKind::Zernike => "paper1-discs",
        _ => "paper2-small",
    }
}

fn app_for(kind: MethodKind, scenario: &str, frames: usize) -> ViewerApp {
    app_tracking(kind, scenario, frames, false)
}

/// With `tracking` off every frame is measured on its own by the method's
/// locator, which is what [`core_result`] reproduces.
fn app_tracking(kind: MethodKind, scenario: &str, frames: usize, tracking: bool) -> ViewerApp {
    let settings = spot_viewer::settings::Settings {
        tracking,
        ..Default::default()
    };
    let mut app = ViewerApp::with_settings(
        settings,
        StartOptions {
            fresh: true,
            scenario: Some(scenario.to_string()),
            frames: Some(frames),
            method: Some(kind),
            ..StartOptions::default()
        },
    );
    for k in OverlayKind::ALL {
        app.settings.set_overlay(k, true);
    }
    app
}

fn harness(app: ViewerApp) -> Harness<'static, ViewerApp> {
    let mut h = Harness::builder()
        .with_size([1400.0, 900.0])
        .build_ui_state(|ui, app: &mut ViewerApp| app.ui(ui), app);
    h.run_steps(3);
    h
}

/// What the core finds on frame `i` of the scene, with its trace.
fn core_result(
    config: &MethodConfig,
    scenario: &str,
    frames: usize,
    i: usize,
) -> (Detections, Trace) {
    let s = Scenario::by_name(
        scenario,
        ScenarioParams {
            frames: Some(frames),
            ..Default::default()
        },
    )
    .unwrap();
    let (frame, _) = s.frame(i).unwrap();
    let mut locator = registry::build(config).unwrap();
    let mut trace = Trace::new();
    let d = locator.locate(frame.view(), Some(&mut trace)).unwrap();
    (d, trace)
}

fn marker_points(prims: &[Prim], want: MarkerShape) -> Vec<(f64, f64)> {
    prims
        .iter()
        .filter_map(|p| match p {
            Prim::Marker { at, shape, .. } if *shape == want => Some((at.x, at.y)),
            _ => None,
        })
        .collect()
}

fn painted_circles(h: &Harness<'_, ViewerApp>) -> Vec<CircleShape> {
    let mut out = Vec::new();
    for clipped in &h.output().shapes {
        collect_circles(&clipped.shape, &mut out);
    }
    out
}

fn collect_circles(s: &Shape, out: &mut Vec<CircleShape>) {
    match s {
        Shape::Circle(c) => out.push(*c),
        Shape::Vec(v) => v.iter().for_each(|s| collect_circles(s, out)),
        _ => {}
    }
}

fn painted_ellipses(h: &Harness<'_, ViewerApp>) -> Vec<EllipseShape> {
    let mut out = Vec::new();
    for clipped in &h.output().shapes {
        if let Shape::Ellipse(e) = &clipped.shape {
            out.push(*e);
        }
    }
    out
}

#[test]
fn every_method_draws_what_the_core_records() {
    for kind in MethodKind::ALL {
        let scenario = scenario_for(kind);
        let h = harness(app_for(kind, scenario, 2));
        let app = h.state();
        let result = app.result().unwrap_or_else(|| panic!("{kind}: no result"));
        assert!(result.error.is_none(), "{kind}: {:?}", result.error);
        let (core, trace) = core_result(&MethodConfig::default_for(kind), scenario, 2, 0);
        // The viewer shows the core's own numbers and trace, unchanged.
        assert_eq!(result.detections, core, "{kind}");
        assert_eq!(result.trace, trace, "{kind}");
        assert!(
            !core.spots.is_empty(),
            "{kind}: the core found nothing on `{scenario}`"
        );

        let with_sigma = assert_centres_drawn(kind, app, &core);
        assert_edge_points_drawn(kind, app, &trace);
        assert_fits_drawn(kind, app, &trace);
        assert_rects_and_points_drawn(kind, app, &trace);
        let matched = assert_truth_drawn(kind, app);
        assert_painted_where_the_transform_puts_them(kind, &h, &core, &trace, with_sigma);
        println!(
            "{kind:>10} on {scenario}: {} spots, {} circles, {} kept / {} rejected edge points, {} canny px, {} fpga rois, {} matched of {} truth",
            core.spots.len(),
            trace.circles.len(),
            trace.subpixel_kept.len(),
            trace.subpixel_rejected.len(),
            trace.canny_edges.len(),
            trace.fpga_rois.len(),
            matched,
            result.truth.len()
        );
    }
}

/// Centres: one crosshair per spot, at the spot, and a 1σ ellipse for every
/// spot with both σ. Returns how many spots have both σ.
fn assert_centres_drawn(kind: MethodKind, app: &ViewerApp, core: &Detections) -> usize {
    let centres = app.layer(OverlayKind::Centroids);
    let cross = marker_points(centres, MarkerShape::Crosshair);
    let want: Vec<(f64, f64)> = core.spots.iter().map(|s| (s.x, s.y)).collect();
    assert_eq!(cross, want, "{kind}");
    let with_sigma = core
        .spots
        .iter()
        .filter(|s| s.sigma_x.is_some() && s.sigma_y.is_some())
        .count();
    let sigma_ellipses = centres
        .iter()
        .filter(|p| matches!(p, Prim::Ellipse { .. }))
        .count();
    assert_eq!(sigma_ellipses, with_sigma, "{kind}");
    with_sigma
}

/// Edge points, kept and rejected, each at its recorded position.
fn assert_edge_points_drawn(kind: MethodKind, app: &ViewerApp, trace: &Trace) {
    let kept = marker_points(app.layer(OverlayKind::SubpixelKept), MarkerShape::Dot);
    assert_eq!(
        kept,
        trace
            .subpixel_kept
            .iter()
            .map(|p| (p.x, p.y))
            .collect::<Vec<_>>(),
        "{kind}"
    );
    let rejected = marker_points(
        app.layer(OverlayKind::SubpixelRejected),
        MarkerShape::Saltire,
    );
    assert_eq!(
        rejected,
        trace
            .subpixel_rejected
            .iter()
            .map(|p| (p.x, p.y))
            .collect::<Vec<_>>(),
        "{kind}"
    );
}

/// Fits: one circle per fitted circle, same centre and radius; one ellipse per
/// fitted ellipse.
fn assert_fits_drawn(kind: MethodKind, app: &ViewerApp, trace: &Trace) {
    let circles: Vec<_> = app
        .layer(OverlayKind::Fits)
        .iter()
        .filter_map(|p| match p {
            Prim::Circle { center, radius, .. } => Some((center.x, center.y, *radius)),
            _ => None,
        })
        .collect();
    let want: Vec<_> = trace
        .circles
        .iter()
        .map(|c| (c.center.x, c.center.y, c.radius))
        .collect();
    assert_eq!(circles, want, "{kind}");
    let ellipses = app
        .layer(OverlayKind::Fits)
        .iter()
        .filter(|p| matches!(p, Prim::Ellipse { .. }))
        .count();
    assert_eq!(ellipses, trace.ellipses.len(), "{kind}");
}

/// Rectangles and the remaining point records: one primitive per record.
fn assert_rects_and_points_drawn(kind: MethodKind, app: &ViewerApp, trace: &Trace) {
    let rect_count = |k: OverlayKind| {
        app.layer(k)
            .iter()
            .filter(|p| matches!(p, Prim::Rect { .. }))
            .count()
    };
    assert_eq!(
        rect_count(OverlayKind::RoisPredicted),
        trace.rois_predicted.len(),
        "{kind}"
    );
    assert_eq!(
        rect_count(OverlayKind::RoisMeasured),
        trace.rois_measured.len(),
        "{kind}"
    );
    assert_eq!(
        rect_count(OverlayKind::SpotRegions),
        trace.spot_regions.len(),
        "{kind}"
    );
    assert_eq!(
        rect_count(OverlayKind::FpgaRois),
        trace.fpga_rois.len(),
        "{kind}"
    );
    let fpga_rois: Vec<_> = app
        .layer(OverlayKind::FpgaRois)
        .iter()
        .filter_map(|p| {
            if let Prim::Rect { rect, .. } = p {
                Some(*rect)
            } else {
                None
            }
        })
        .collect();
    assert_eq!(fpga_rois, trace.fpga_rois, "{kind}");
    let interior_candidates = trace
        .fpga_candidates
        .iter()
        .filter(|p| p.x >= 0.5 && p.y >= 0.5)
        .count();
    assert_eq!(
        rect_count(OverlayKind::FpgaCandidates),
        interior_candidates,
        "{kind}"
    );
    assert_eq!(
        app.layer(OverlayKind::CannyEdges).len(),
        trace.canny_edges.len(),
        "{kind}"
    );
    assert_eq!(
        app.layer(OverlayKind::SobelEdges).len(),
        trace.sobel_edges.len(),
        "{kind}"
    );
    let nms = marker_points(app.layer(OverlayKind::NmsSurvivors), MarkerShape::Plus);
    assert_eq!(
        nms,
        trace
            .nms_survivors
            .iter()
            .map(|p| (p.x, p.y))
            .collect::<Vec<_>>(),
        "{kind}"
    );
    let masks = app
        .layer(OverlayKind::ThresholdMask)
        .iter()
        .filter(|p| matches!(p, Prim::Mask { .. }))
        .count();
    assert_eq!(masks, trace.masks.len(), "{kind}");
}

/// Truth: one error segment per matched truth spot, and at least one match.
/// Returns the number of matches.
fn assert_truth_drawn(kind: MethodKind, app: &ViewerApp) -> usize {
    let result = app.result().expect("a result");
    let m = result
        .matching
        .as_ref()
        .expect("simulated frames carry truth");
    let segments = app
        .layer(OverlayKind::Truth)
        .iter()
        .filter(|p| matches!(p, Prim::Segment { .. }))
        .count();
    assert_eq!(segments, m.matched(), "{kind}");
    assert!(m.matched() > 0, "{kind}: nothing matched the truth");
    m.matched()
}

/// The painted screen shapes are where the canvas transform puts the fitted
/// circles and (when a spot has σ) the 1σ ellipse.
fn assert_painted_where_the_transform_puts_them(
    kind: MethodKind,
    h: &Harness<'_, ViewerApp>,
    core: &Detections,
    trace: &Trace,
    with_sigma: usize,
) {
    let app = h.state();
    let t = app.canvas().transform().expect("drawn");
    let painted = painted_circles(h);
    for c in &trace.circles {
        let want = t.to_screen(c.center);
        let r = c.radius as f32 * t.zoom;
        assert!(
            painted
                .iter()
                .any(|p| (p.center - want).length() < 0.01 && (p.radius - r).abs() < 0.01),
            "{kind}: circle at {:?} r {} not painted at {want:?} r {r}",
            c.center,
            c.radius
        );
    }
    if with_sigma > 0 {
        let s = core.spots.iter().find(|s| s.sigma_x.is_some()).unwrap();
        let want = t.to_screen(s.center());
        let rx = (s.sigma_x.unwrap() * app.settings.display.magnification) as f32 * t.zoom;
        assert!(
            painted_ellipses(h)
                .iter()
                .any(|e| (e.center - want).length() < 0.01
                    && (e.radius.x - rx.max(0.5)).abs() < 0.01),
            "{kind}: 1σ ellipse not painted"
        );
    }
}

#[test]
fn parameter_changes_rerun_the_detection() {
    let scenario = "paper2-small";
    let mut h = harness(app_for(MethodKind::Centroid, scenario, 2));
    let runs = h.state().detections_run();
    let before = h.state().result().unwrap().detections.clone();
    assert!(!before.spots.is_empty());

    // A threshold so high nothing passes: the frame is re-measured at once.
    h.state_mut()
        .set_param("detector.threshold.sigma", serde_json::json!(1.0e4))
        .unwrap();
    h.run_steps(2);
    assert_eq!(h.state().detections_run(), runs + 1);
    let config = h.state().config().unwrap().clone();
    let (core, _) = core_result(&config, scenario, 2, 0);
    assert_eq!(h.state().result().unwrap().detections, core);
    assert!(
        core.spots.is_empty(),
        "threshold 1e4 σ still found {}",
        core.spots.len()
    );
    assert!(h.state().layer(OverlayKind::Centroids).is_empty());

    // An invalid value is refused by the core's validation; the last result stays.
    let e = h
        .state_mut()
        .set_param("detector.threshold.sigma", serde_json::json!(-1.0))
        .unwrap_err();
    assert!(e.contains("threshold.sigma"), "{e}");
    assert_eq!(h.state().detections_run(), runs + 1);
    h.run_steps(2);
    assert!(h.query_by_label_contains("not applied").is_some());

    // "Defaults" in the panel restores the defaults and re-runs.
    h.get_by_label("Defaults").click();
    h.run_steps(2);
    assert_eq!(h.state().detections_run(), runs + 2);
    assert_eq!(
        h.state().config().unwrap(),
        &MethodConfig::default_for(MethodKind::Centroid)
    );
    assert_eq!(h.state().result().unwrap().detections, before);
    assert!(h.state().param_error().is_none());

    // "Paper preset" on the FPGA path loads the printed paper and re-runs.
    h.state_mut().set_method(MethodKind::Fpga);
    h.run_steps(2);
    let runs = h.state().detections_run();
    h.get_by_label("Paper preset").click();
    h.run_steps(2);
    assert_eq!(h.state().detections_run(), runs + 1);
    assert_eq!(
        h.state().config().unwrap(),
        &MethodConfig::paper_exact(MethodKind::Fpga)
    );
    let (core, _) = core_result(&MethodConfig::paper_exact(MethodKind::Fpga), scenario, 2, 0);
    assert_eq!(h.state().result().unwrap().detections, core);
}

#[test]
fn stepping_with_tracking_continues_the_fpga_tracks() {
    let mut h = harness(app_tracking(MethodKind::Fpga, "paper2-small", 4, true));
    assert_eq!(h.state().index(), 0);
    h.key_press(egui::Key::ArrowRight);
    h.run_steps(2);
    assert_eq!(h.state().index(), 1);
    let r = h.state().result().unwrap();
    assert!(r.tracked);
    // The sequence API predicts every track for the next frame and reports the
    // prediction each ROI was placed at.
    assert!(!r.trace.kalman_predictions.is_empty());
    assert_eq!(
        h.state().layer(OverlayKind::KalmanPredictions).len(),
        r.trace.kalman_predictions.len()
    );
    assert!(r.detections.spots.iter().any(|s| s.predicted.is_some()));
    // Back one frame: a new sequence starts there, with no prediction yet.
    h.key_press(egui::Key::ArrowLeft);
    h.run_steps(2);
    assert_eq!(h.state().index(), 0);
    let r = h.state().result().unwrap();
    assert!(r.tracked);
    assert!(r.detections.spots.iter().all(|s| s.predicted.is_none()));
    // Tracking off: every frame is measured on its own, like the core's locator.
    h.state_mut().settings.tracking = false;
    h.key_press(egui::Key::ArrowRight);
    h.run_steps(2);
    let r = h.state().result().unwrap();
    assert!(!r.tracked);
    let (core, _) = core_result(
        &MethodConfig::default_for(MethodKind::Fpga),
        "paper2-small",
        4,
        1,
    );
    assert_eq!(r.detections, core);
}

#[test]
fn zoom_to_a_spot_shows_the_pixel_value_under_the_cursor() {
    let mut h = harness(app_for(MethodKind::Adaptive, "paper1-discs", 1));
    h.state_mut().zoom_to_spot(4, 40.0);
    h.run_steps(2);
    let app = h.state();
    let s = app.result().unwrap().detections.spots[4].clone();
    let t = app.canvas().transform().unwrap();
    assert_eq!(t.zoom, 40.0);
    // The spot is in the middle of the canvas.
    let centre = app.canvas().screen_rect().unwrap().center();
    assert!((t.to_screen(s.center()) - centre).length() < 0.5);
    // Hover one pixel right of the spot's pixel centre.
    let (px, py) = (s.x.round() as i64 + 1, s.y.round() as i64);
    let pos: Pos2 = t.to_screen(spot_core::Point::new(px as f64 + 0.2, py as f64 - 0.3));
    h.hover_at(pos);
    h.run_steps(2);
    let hover = h.state().canvas().hover.expect("hovering");
    assert_eq!(hover.pixel, (px, py));
    let want = h.state().frame().unwrap().frame.view().get_checked(px, py);
    assert_eq!(hover.value, want);
    assert!(
        (hover.at.x - (px as f64 + 0.2)).abs() < 1e-3
            && (hover.at.y - (py as f64 - 0.3)).abs() < 1e-3
    );
    assert!(
        h.query_by_label_contains(&format!("pixel ({px}, {py}) = {}", want.unwrap()))
            .is_some()
    );
}

#[test]
fn clicking_a_spot_selects_it_and_the_table_exports_it() {
    let mut h = harness(app_for(MethodKind::Gauss, "paper2-small", 3));
    let s = h.state().result().unwrap().detections.spots[5].clone();
    let pos = h
        .state()
        .canvas()
        .transform()
        .unwrap()
        .to_screen(s.center());
    h.hover_at(pos);
    h.event(egui::Event::PointerButton {
        pos,
        button: egui::PointerButton::Primary,
        pressed: true,
        modifiers: Default::default(),
    });
    h.event(egui::Event::PointerButton {
        pos,
        button: egui::PointerButton::Primary,
        pressed: false,
        modifiers: Default::default(),
    });
    h.run_steps(3);
    assert_eq!(h.state().selected(), Some(5));
    let csv = spot_viewer::panels::menu::current_csv(h.state()).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(
        lines.len(),
        1 + h.state().result().unwrap().detections.spots.len()
    );
    assert_eq!(lines[0], spot_core::spot::csv::COLUMNS.join(","));
    let row6: Vec<&str> = lines[6].split(',').collect();
    assert_eq!(row6[3].parse::<f64>().unwrap(), s.x);
    assert_eq!(row6[4].parse::<f64>().unwrap(), s.y);
    // Stepping keeps following the same truth spot; the track grows.
    h.key_press(egui::Key::ArrowRight);
    h.run_steps(2);
    h.key_press(egui::Key::ArrowRight);
    h.run_steps(2);
    let sel = h.state().selected().expect("still selected");
    let r = h.state().result().unwrap();
    let truth_id = r.truth_of(sel).unwrap().id;
    let first = spot_viewer::history::History::identity_of(r, sel).unwrap();
    assert_eq!(first, spot_viewer::history::Identity::Truth(truth_id));
    assert_eq!(h.state().history().track(first).len(), 3);
}

#[test]
fn a_dropped_png_opens_as_a_sequence() {
    #[derive(Debug)]
    struct Bytes(std::path::PathBuf, Vec<u8>);
    impl egui::DroppedFile for Bytes {
        fn path(&self) -> &std::path::Path {
            &self.0
        }
        fn bytes(&self) -> Result<Vec<u8>, String> {
            Ok(self.1.clone())
        }
    }
    // A 16-bit frame with one 12-bit Gaussian spot, encoded as PNG in memory.
    let s = Scenario::by_name(
        "paper2-snr",
        ScenarioParams {
            bits: Some(12),
            frames: Some(1),
            ..Default::default()
        },
    )
    .unwrap();
    let (frame, truth) = s.frame(0).unwrap();
    let dir = std::env::temp_dir().join(format!("spot-viewer-drop-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("spot16.png");
    spot_core::io::save_frame(&frame, &path).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    std::fs::remove_dir_all(&dir).ok();

    let mut h = harness(app_for(MethodKind::Gauss, "paper1-discs", 1));
    let handle: egui::DroppedFileHandle =
        std::sync::Arc::new(Bytes("dropped/spot16.png".into(), bytes));
    h.input_mut().dropped_files.push(handle);
    h.run_steps(3);
    let app = h.state();
    assert_eq!(app.len(), 1);
    let f = app.frame().unwrap();
    assert_eq!(f.name, "spot16.png");
    assert_eq!(*f.frame, frame);
    assert_eq!(f.frame.view().storage_bits(), 16);
    let r = app.result().unwrap();
    assert_eq!(r.detections.spots.len(), 1);
    assert!(
        (r.detections.spots[0].x - truth[0].x).abs() < 0.3
            && (r.detections.spots[0].y - truth[0].y).abs() < 0.3
    );
}

/// Prints the UI frame time on a full 2432×2048 frame (no assertion: the machine is shared).
#[test]
fn ui_frame_time_on_a_full_frame() {
    let mut app = ViewerApp::headless(StartOptions {
        fresh: true,
        scenario: Some("led-target".into()),
        frames: Some(1),
        method: Some(MethodKind::Adaptive),
        ..StartOptions::default()
    });
    for k in OverlayKind::ALL {
        app.settings.set_overlay(k, true);
    }
    let mut h = harness(app);
    let f = h.state().frame().unwrap().frame.clone();
    assert_eq!((f.width(), f.height()), (2432, 2048));
    assert_eq!(h.state().result().unwrap().detections.spots.len(), 12);
    for _ in 0..20 {
        // Move the cursor so every pass recomputes the hover readout.
        h.hover_at(Pos2::new(
            700.0,
            400.0 + h.state().ui_frame_times().len() as f32,
        ));
        h.step();
    }
    let t = h.state().ui_frame_times();
    let steady = &t[t.len() - 20..];
    let mean = steady.iter().sum::<f64>() / steady.len() as f64;
    let mut sorted = steady.to_vec();
    sorted.sort_by(f64::total_cmp);
    println!(
        "ui frame time, 2432x2048 led-target, adaptive, all overlays, whole frame in view: first pass {:.1} ms (texture), steady mean {mean:.2} ms, median {:.2} ms, max {:.2} ms",
        t[0],
        sorted[sorted.len() / 2],
        sorted[sorted.len() - 1]
    );
}

#[test]
fn playing_the_led_target_with_tracking_keeps_the_ids() {
    // The core's tracker on paper 1's moving target: after the first (full-frame)
    // frame, the search runs inside the predicted ROI and the 12 ids persist.
    let mut h = harness(app_tracking(MethodKind::Adaptive, "led-target", 3, true));
    let first = h.state().result().unwrap().clone();
    assert!(first.tracked);
    assert_eq!(first.detections.spots.len(), 12);
    assert_eq!(first.born.len(), 12);
    for _ in 0..2 {
        h.key_press(egui::Key::ArrowRight);
        h.run_steps(2);
    }
    assert_eq!(h.state().index(), 2);
    let r = h.state().result().unwrap();
    assert!(
        r.tracked && r.born.is_empty() && r.lost.is_empty(),
        "born {:?} lost {:?}",
        r.born,
        r.lost
    );
    let mut ids: Vec<u32> = r.detections.spots.iter().map(|s| s.id).collect();
    let mut want: Vec<u32> = first.detections.spots.iter().map(|s| s.id).collect();
    ids.sort_unstable();
    want.sort_unstable();
    assert_eq!(ids, want);
    // The predicted ROI the tracker searched is in the trace and drawn.
    assert_eq!(r.trace.rois_predicted.len(), 1, "{:?}", r.trace.notes);
    assert_eq!(h.state().layer(OverlayKind::RoisPredicted).len(), 1);
    assert_eq!(r.matching.as_ref().unwrap().matched(), 12);
}
