//! The frame loop: one pass of the viewer ([`ViewerApp::ui`]: input, playback,
//! the background sweep, the panels, the canvas with its overlays, UI timing and
//! the drawn-result hooks) and eframe's [`eframe::App`] for it.
//!
//! It lives apart from [`crate::app`], which holds the state and the actions, so
//! the panels depend on the app and this loop depends on both: every import runs
//! one way.

use web_time::Instant;

use crate::app::ViewerApp;
use crate::overlays::OverlayKind;
use crate::overlays::prim::OverlayInput;
use crate::platform::Incoming;
use crate::settings::STORAGE_KEY;
use crate::source::Source;

impl ViewerApp {
    /// Advances a running sweep by frames for up to `budget_ms`.
    fn advance_sweep(&mut self, budget_ms: f64) {
        let start = Instant::now();
        while let Some((next, engine)) = &mut self.sweep {
            if *next >= self.source.len() {
                self.sweep = None;
                break;
            }
            let i = *next;
            *next += 1;
            if let Ok(f) = self.source.load(i) {
                let truth = f.has_truth.then_some(f.truth.as_slice());
                let r = engine.run(f.frame.view(), i, truth, self.settings.tracking);
                self.history.record(&r, &f.name);
            }
            if start.elapsed().as_secs_f64() * 1e3 > budget_ms {
                break;
            }
        }
        self.detect_ms_total += start.elapsed().as_secs_f64() * 1e3;
    }

    fn poll_inbox(&mut self, ctx: &egui::Context) {
        let dropped = ctx.input_mut(|i| std::mem::take(&mut i.raw.dropped_files));
        crate::platform::receive_dropped(dropped, &self.inbox, ctx);
        for item in self.inbox.take() {
            match item {
                Incoming::Files(entries) => self.open_source(Source::files(entries)),
                Incoming::Message(m) => self.status = m,
            }
        }
    }

    fn update_layers(&mut self) {
        let Some(result) = &self.result else {
            self.layers.clear();
            return;
        };
        let toggles: Vec<bool> = OverlayKind::ALL
            .iter()
            .map(|k| self.settings.overlay_on(*k))
            .collect();
        let key = (
            result.generation,
            toggles.clone(),
            self.settings.display.magnification.to_bits(),
            self.selected,
        );
        if self.layers_key.as_ref() == Some(&key) {
            return;
        }
        let input = OverlayInput {
            result,
            magnification: self.settings.display.magnification,
            selected: self.selected,
        };
        self.layers = OverlayKind::ALL
            .iter()
            .zip(&toggles)
            .filter(|(_, on)| **on)
            .map(|(k, _)| (*k, k.build(&input)))
            .collect();
        self.layers_key = Some(key);
    }

    fn handle_keys(&mut self, ctx: &egui::Context) {
        if ctx.egui_wants_keyboard_input() {
            return;
        }
        use egui::Key;
        let (left, right, home, end, space, f, plus, minus, z) = ctx.input(|i| {
            (
                i.key_pressed(Key::ArrowLeft),
                i.key_pressed(Key::ArrowRight),
                i.key_pressed(Key::Home),
                i.key_pressed(Key::End),
                i.key_pressed(Key::Space),
                i.key_pressed(Key::F),
                i.key_pressed(Key::Plus) || i.key_pressed(Key::Equals),
                i.key_pressed(Key::Minus),
                i.key_pressed(Key::Z),
            )
        });
        if left {
            self.playing = false;
            self.step(-1);
        }
        if right {
            self.playing = false;
            self.step(1);
        }
        if home {
            self.go_to(0);
        }
        if end {
            self.go_to(self.source.len().saturating_sub(1));
        }
        if space {
            self.toggle_play(ctx);
        }
        if f {
            self.canvas.fit();
        }
        if plus {
            self.canvas.zoom_by(2.0);
        }
        if minus {
            self.canvas.zoom_by(0.5);
        }
        if z && let Some(i) = self.selected {
            self.zoom_to_spot(i, 24.0);
        }
    }

    fn advance_playback(&mut self, ctx: &egui::Context) {
        if !self.playing {
            return;
        }
        let period = 1.0 / self.settings.fps.clamp(0.1, 1000.0);
        let now = ctx.input(|i| i.time);
        if now - self.last_step >= period {
            // Keep the cadence; if detection is slower than the period, play as fast as it goes.
            self.last_step = if now - self.last_step > 2.0 * period {
                now
            } else {
                self.last_step + period
            };
            if self.index + 1 >= self.source.len() {
                self.playing = false;
            } else {
                self.step(1);
            }
        }
        ctx.request_repaint_after(std::time::Duration::from_secs_f64(
            (period - (now - self.last_step)).max(0.001),
        ));
    }

    /// Draws the whole viewer into `ui` (one frame of the loop).
    pub fn ui(&mut self, ui: &mut egui::Ui) {
        let start = Instant::now();
        let detect_before = self.detect_time_marker();
        let ctx = ui.ctx().clone();
        self.apply_theme(&ctx);
        self.poll_inbox(&ctx);
        self.handle_keys(&ctx);
        self.advance_playback(&ctx);
        if self.sweep.is_some() {
            self.advance_sweep(30.0);
            ctx.request_repaint();
        }

        crate::panels::menu::show(self, ui);
        crate::panels::sequence::show(self, ui);
        crate::panels::controls::show(self, ui);
        if self.settings.show_table || self.settings.show_plot {
            crate::panels::results::show(self, ui);
        }
        self.update_layers();
        egui::CentralPanel::default()
            .frame(egui::Frame::NONE)
            .show(ui, |ui| {
                self.central(ui);
            });
        crate::panels::windows::show(self, &ctx);

        if self.pending_focus
            && let (Some(i), Some(r)) = (self.options.focus_spot, &self.result)
            && i < r.detections.spots.len()
        {
            self.pending_focus = false;
            self.select(Some(i));
            self.zoom_to_spot(i, self.options.focus_zoom.unwrap_or(24.0));
            ctx.request_repaint();
        }

        // UI time of this pass without the detections it triggered.
        let detect_ms = self.detect_time_marker() - detect_before;
        let ms = (start.elapsed().as_secs_f64() * 1e3 - detect_ms).max(0.0);
        self.ui_ms = if self.frames_drawn == 0 {
            ms
        } else {
            0.9 * self.ui_ms + 0.1 * ms
        };
        self.ui_samples.push(ms);
        if self.ui_samples.len() > 10_000 {
            self.ui_samples.drain(..5_000);
        }
        self.frames_drawn += 1;
        self.after_draw(&ctx);
    }

    /// Sum of the detection (and frame loading) times so far, ms: the
    /// difference across a pass is the time spent measuring in it.
    fn detect_time_marker(&self) -> f64 {
        self.detect_ms_total
    }

    fn after_draw(&mut self, ctx: &egui::Context) {
        let generation = self.result.as_ref().map(|r| r.generation).unwrap_or(0);
        if self.result.is_some() && generation != self.last_drawn_generation && !self.pending_focus
        {
            self.last_drawn_generation = generation;
            let summary = self.summary();
            if self.options.report && !self.reported {
                self.reported = true;
                println!(
                    "spot-viewer: first detection drawn: frame {} method {} spots {} truth {} detect_ms {:.2}",
                    summary.frame,
                    summary.method,
                    summary.spots,
                    summary
                        .truth
                        .map(|t| t.to_string())
                        .unwrap_or_else(|| "-".into()),
                    summary.detect_ms
                );
            }
            if let Some(hook) = &mut self.drawn_hook {
                hook(&summary);
            }
        }
        if let Some(n) = self.options.bench_frames {
            if (self.frames_drawn as usize) < n + 5 {
                ctx.request_repaint();
            } else if (self.frames_drawn as usize) == n + 5 && self.options.report {
                // Skip the first frames (texture upload, font atlas).
                let s = &self.ui_samples[5.min(self.ui_samples.len())..];
                let mean = s.iter().sum::<f64>() / s.len().max(1) as f64;
                let mut sorted = s.to_vec();
                sorted.sort_by(f64::total_cmp);
                let median = sorted.get(sorted.len() / 2).copied().unwrap_or(0.0);
                println!(
                    "spot-viewer: ui frame time over {} frames: mean {mean:.2} ms, median {median:.2} ms (frame {}x{})",
                    s.len(),
                    self.frame.as_ref().map(|f| f.frame.width()).unwrap_or(0),
                    self.frame.as_ref().map(|f| f.frame.height()).unwrap_or(0),
                );
                let mut summary = self.summary();
                summary.ui_ms = mean;
                if let Some(hook) = &mut self.drawn_hook {
                    hook(&summary);
                }
            }
        }
    }

    fn central(&mut self, ui: &mut egui::Ui) {
        let Some(frame) = &self.frame else {
            ui.centered_and_justified(|ui| {
                ui.heading("Open frames (File > Open, or drop files here) or simulate a scene (Simulate > …)");
            });
            return;
        };
        let frame_arc = frame.frame.clone();
        let empty = Vec::new();
        let (masks, result_gen) = match (
            &self.result,
            self.settings.overlay_on(OverlayKind::ThresholdMask),
        ) {
            (Some(r), true) => (&r.trace.masks, r.generation),
            _ => (&empty, 0),
        };
        let out = self.canvas.show(
            ui,
            &frame_arc,
            self.frame_generation,
            &self.settings.display,
            &self.layers,
            masks,
            result_gen,
        );
        if let Some(p) = out.clicked {
            let zoom = self.canvas.view().map(|v| v.zoom).unwrap_or(1.0) as f64;
            let nearest = self.result.as_ref().and_then(|r| {
                r.detections
                    .spots
                    .iter()
                    .enumerate()
                    .map(|(i, s)| (i, s.center().distance(p)))
                    .filter(|(_, d)| d.is_finite())
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .filter(|(i, d)| {
                        let r = r.detections.spots[*i].radius;
                        *d <= (12.0 / zoom)
                            .max(if r.is_finite() { r } else { 0.0 })
                            .max(1.0)
                    })
                    .map(|(i, _)| i)
            });
            self.select(nearest);
        }
    }
}

impl eframe::App for ViewerApp {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        ViewerApp::ui(self, ui);
    }

    fn save(&mut self, storage: &mut dyn eframe::Storage) {
        if !self.options.fresh {
            self.store_tree();
            eframe::set_value(storage, STORAGE_KEY, &self.settings);
        }
    }

    fn persist_egui_memory(&self) -> bool {
        !self.options.fresh
    }

    #[cfg(target_arch = "wasm32")]
    fn as_any_mut(&mut self) -> Option<&mut dyn std::any::Any> {
        Some(&mut *self)
    }
}
