//! [`ViewerApp`]: the viewer's state and the actions on it.
//!
//! The app owns the frame source, the current frame and its result, the engine
//! (method + tracking), the per-frame history, the canvas and the settings.
//! Panels (in [`crate::panels`]) read and change it through the methods here;
//! overlays (in [`crate::overlays`]) turn its result into primitives; the
//! canvas draws them. The frame loop that draws everything into any `egui::Ui`
//! ([`ViewerApp::ui`], in `frame_loop.rs`) runs the same under eframe (native,
//! web) and under egui_kittest.

use std::collections::BTreeMap;

use serde_json::Value;
use spot_core::MethodKind;
use spot_core::registry::MethodConfig;
use spot_core::sim::scenarios::ScenarioParams;
use web_time::Instant;

use crate::canvas::Canvas;
use crate::engine::{Engine, FrameResult};
use crate::history::{History, Identity};
use crate::overlays::OverlayKind;
use crate::overlays::prim::Prim;
use crate::param_tree::Schema;
use crate::platform::Inbox;
use crate::settings::{STORAGE_KEY, Settings, config_from_tree, params_tree};
use crate::source::{LoadedFrame, Source};

/// How the viewer starts (command line on native, URL query on the web).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StartOptions {
    /// Ignore (and do not save) the stored settings.
    pub fresh: bool,
    /// Simulate this scenario at start (otherwise the stored / default one).
    pub scenario: Option<String>,
    /// Number of frames of that scenario.
    pub frames: Option<usize>,
    /// Seed of that scenario.
    pub seed: Option<u64>,
    /// Start with this method.
    pub method: Option<MethodKind>,
    /// Open these files (native) instead of simulating.
    pub files: Vec<std::path::PathBuf>,
    /// After the first detection, centre on this spot …
    pub focus_spot: Option<usize>,
    /// … at this zoom (screen points per pixel).
    pub focus_zoom: Option<f32>,
    /// Print a line to stdout after the first detection is drawn, and frame-time
    /// summaries (used by the Xvfb test).
    pub report: bool,
    /// Repaint continuously for this many frames and report the UI frame time.
    pub bench_frames: Option<usize>,
}

/// A summary of the shown result, for the web page's JS hooks and the native report.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Summary {
    /// Frame index.
    pub frame: usize,
    /// Number of frames in the sequence.
    pub frames: usize,
    /// Method name.
    pub method: String,
    /// Spots found.
    pub spots: usize,
    /// Truth spots (`None` when unknown).
    pub truth: Option<usize>,
    /// Matched detections.
    pub matched: Option<usize>,
    /// The method's error on this frame.
    pub error: Option<String>,
    /// Wall time of the method, ms.
    pub detect_ms: f64,
    /// UI frame time (ui pass, excluding detection), ms, smoothed.
    pub ui_ms: f64,
}

/// A callback told whenever a result has been drawn (the web page's JS hooks).
pub type DrawnHook = Box<dyn FnMut(&Summary)>;

/// Sorting of the spot table.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TableSort {
    /// Column index.
    pub column: usize,
    /// Ascending.
    pub ascending: bool,
}

/// The viewer.
pub struct ViewerApp {
    /// Persistent settings.
    pub settings: Settings,
    pub(crate) options: StartOptions,
    pub(crate) source: Source,
    pub(crate) frame: Option<LoadedFrame>,
    pub(crate) frame_generation: u64,
    pub(crate) index: usize,
    pub(crate) engine: Option<Engine>,
    /// The current method's parameter tree being edited.
    pub(crate) tree: Value,
    pub(crate) param_error: Option<String>,
    pub(crate) schemas: BTreeMap<String, Schema>,
    pub(crate) scenario_schema: Option<Schema>,
    pub(crate) result: Option<FrameResult>,
    pub(crate) layers: Vec<(OverlayKind, Vec<Prim>)>,
    pub(crate) layers_key: Option<(u64, Vec<bool>, u64, Option<usize>)>,
    pub(crate) history: History,
    pub(crate) canvas: Canvas,
    pub(crate) selected: Option<usize>,
    pub(crate) identity: Option<Identity>,
    pub(crate) playing: bool,
    pub(crate) last_step: f64,
    /// Next frame of a "run all frames" sweep, and the engine doing it.
    pub(crate) sweep: Option<(usize, Engine)>,
    pub(crate) inbox: Inbox,
    pub(crate) status: String,
    pub(crate) table_sort: TableSort,
    pub(crate) show_scenario_window: bool,
    pub(crate) show_help: bool,
    detections_run: u64,
    results_shown: u64,
    pub(crate) detect_ms_total: f64,
    pub(crate) ui_ms: f64,
    pub(crate) ui_samples: Vec<f64>,
    pub(crate) frames_drawn: u64,
    pub(crate) reported: bool,
    pub(crate) pending_focus: bool,
    pub(crate) drawn_hook: Option<DrawnHook>,
    pub(crate) last_drawn_generation: u64,
}

impl std::fmt::Debug for ViewerApp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ViewerApp")
            .field("source", &self.source.describe())
            .field("index", &self.index)
            .field("method", &self.settings.method)
            .finish()
    }
}

impl ViewerApp {
    /// The app under eframe: restores the settings (unless `fresh`) and starts.
    pub fn new(cc: &eframe::CreationContext<'_>, options: StartOptions) -> ViewerApp {
        let stored = if options.fresh {
            None
        } else {
            cc.storage
                .and_then(|s| eframe::get_value::<Settings>(s, STORAGE_KEY))
        };
        let app = ViewerApp::with_settings(stored.unwrap_or_default(), options);
        app.apply_theme(&cc.egui_ctx);
        app
    }

    /// The app without eframe (tests, benchmarks): default settings.
    pub fn headless(options: StartOptions) -> ViewerApp {
        ViewerApp::with_settings(Settings::default(), options)
    }

    /// The app with given settings.
    pub fn with_settings(mut settings: Settings, options: StartOptions) -> ViewerApp {
        if let Some(m) = options.method {
            settings.method = m.name().to_string();
        }
        if let Some(s) = &options.scenario {
            settings.scenario = s.clone();
        }
        if let Some(n) = options.frames {
            settings.scenario_params.frames = Some(n);
        }
        if let Some(seed) = options.seed {
            settings.scenario_params.seed = seed;
        }
        let kind = settings.method_kind();
        let tree = settings.params_of(kind);
        let mut app = ViewerApp {
            settings,
            options: options.clone(),
            source: Source::Empty,
            frame: None,
            frame_generation: 0,
            index: 0,
            engine: None,
            tree,
            param_error: None,
            schemas: BTreeMap::new(),
            scenario_schema: None,
            result: None,
            layers: Vec::new(),
            layers_key: None,
            history: History::default(),
            canvas: Canvas::default(),
            selected: None,
            identity: None,
            playing: false,
            last_step: 0.0,
            sweep: None,
            inbox: Inbox::default(),
            status: String::new(),
            table_sort: TableSort {
                column: 0,
                ascending: true,
            },
            show_scenario_window: false,
            show_help: false,
            detections_run: 0,
            results_shown: 0,
            detect_ms_total: 0.0,
            ui_ms: 0.0,
            ui_samples: Vec::new(),
            frames_drawn: 0,
            reported: false,
            pending_focus: options.focus_spot.is_some(),
            drawn_hook: None,
            last_drawn_generation: 0,
        };
        app.rebuild_engine();
        #[cfg(not(target_arch = "wasm32"))]
        if !options.files.is_empty() {
            let mut entries = Vec::new();
            for p in &options.files {
                if p.is_dir() {
                    match crate::source::folder_entries(p) {
                        Ok(mut e) => entries.append(&mut e),
                        Err(e) => app.status = e,
                    }
                } else {
                    entries.push(crate::source::path_entry(p.clone()));
                }
            }
            app.open_source(Source::files(entries));
            return app;
        }
        let name = app.settings.scenario.clone();
        app.simulate(&name);
        app
    }

    /// Sets the callback told after each newly drawn result.
    pub fn set_drawn_hook(&mut self, hook: DrawnHook) {
        self.drawn_hook = Some(hook);
    }

    // ----- state read by tests and hooks -----

    /// The shown frame.
    pub fn frame(&self) -> Option<&LoadedFrame> {
        self.frame.as_ref()
    }

    /// The current result.
    pub fn result(&self) -> Option<&FrameResult> {
        self.result.as_ref()
    }

    /// The overlay primitives drawn for the current result (enabled overlays only).
    pub fn layers(&self) -> &[(OverlayKind, Vec<Prim>)] {
        &self.layers
    }

    /// The primitives of one overlay (empty when off).
    pub fn layer(&self, kind: OverlayKind) -> &[Prim] {
        self.layers
            .iter()
            .find(|(k, _)| *k == kind)
            .map(|(_, p)| p.as_slice())
            .unwrap_or(&[])
    }

    /// How many times a method has run on a shown frame.
    pub fn detections_run(&self) -> u64 {
        self.detections_run
    }

    /// The current configuration (`None` while the parameters are invalid).
    pub fn config(&self) -> Option<&MethodConfig> {
        self.engine.as_ref().map(Engine::config)
    }

    /// Why the edited parameters are not in use, if they are not.
    pub fn param_error(&self) -> Option<&str> {
        self.param_error.as_deref()
    }

    /// The canvas (for its transform and hover state).
    pub fn canvas(&self) -> &Canvas {
        &self.canvas
    }

    /// The canvas, mutable (to zoom from tests).
    pub fn canvas_mut(&mut self) -> &mut Canvas {
        &mut self.canvas
    }

    /// The per-frame history.
    pub fn history(&self) -> &History {
        &self.history
    }

    /// Index of the shown frame.
    pub fn index(&self) -> usize {
        self.index
    }

    /// Number of frames of the sequence.
    pub fn len(&self) -> usize {
        self.source.len()
    }

    /// Whether the sequence is empty.
    pub fn is_empty(&self) -> bool {
        self.source.is_empty()
    }

    /// The selected spot.
    pub fn selected(&self) -> Option<usize> {
        self.selected
    }

    /// The status line.
    pub fn status(&self) -> &str {
        &self.status
    }

    /// The summary the hooks receive.
    pub fn summary(&self) -> Summary {
        let r = self.result.as_ref();
        Summary {
            frame: self.index,
            frames: self.source.len(),
            method: self.settings.method.clone(),
            spots: r.map(|r| r.detections.spots.len()).unwrap_or(0),
            truth: r.and_then(|r| r.matching.as_ref().map(|_| r.truth.len())),
            matched: r.and_then(|r| r.matching.as_ref().map(|m| m.matched())),
            error: r.and_then(|r| r.error.clone()),
            detect_ms: r.map(|r| r.elapsed_ms).unwrap_or(0.0),
            ui_ms: self.ui_ms,
        }
    }

    /// UI frame times measured so far (ms, excluding detection).
    pub fn ui_frame_times(&self) -> &[f64] {
        &self.ui_samples
    }

    // ----- actions -----

    /// Opens a simulator scenario with the current scenario parameters.
    pub fn simulate(&mut self, name: &str) {
        match Source::scenario(name, self.settings.scenario_params.clone()) {
            Ok(s) => {
                self.settings.scenario = name.to_string();
                self.open_source(s);
            }
            Err(e) => self.status = format!("cannot simulate `{name}`: {e}"),
        }
    }

    /// Replaces the sequence and shows its first frame.
    pub fn open_source(&mut self, source: Source) {
        if source.is_empty() {
            self.status = "nothing to open (no PNG/TIFF/BMP/PGM file)".to_string();
            return;
        }
        self.status = format!("opened {}", source.describe());
        self.source = source;
        self.history.clear();
        self.identity = None;
        self.selected = None;
        self.playing = false;
        self.sweep = None;
        if let Some(e) = &mut self.engine {
            e.reset_tracking();
        }
        self.canvas.fit();
        self.go_to(0);
    }

    /// Shows frame `i` (clamped) and runs the method on it.
    pub fn go_to(&mut self, i: usize) {
        let n = self.source.len();
        if n == 0 {
            return;
        }
        let i = i.min(n - 1);
        let start = Instant::now();
        let loaded = self.source.load(i);
        self.detect_ms_total += start.elapsed().as_secs_f64() * 1e3;
        match loaded {
            Ok(f) => {
                // With tracking on, the engine continues its sequence when `i` follows
                // the last tracked frame and starts a new one here otherwise.
                let track = self.settings.tracking;
                self.index = i;
                self.frame = Some(f);
                self.frame_generation += 1;
                self.detect(track);
            }
            Err(e) => {
                self.status = e;
                self.playing = false;
            }
        }
    }

    /// Next frame (continues tracking).
    pub fn step(&mut self, delta: i64) {
        let n = self.source.len() as i64;
        if n == 0 {
            return;
        }
        let i = (self.index as i64 + delta).clamp(0, n - 1) as usize;
        if i != self.index {
            self.go_to(i);
        }
    }

    /// Switches the method (keeping each method's tuned parameters).
    pub fn set_method(&mut self, kind: MethodKind) {
        if kind == self.settings.method_kind() {
            return;
        }
        self.store_tree();
        self.settings.method = kind.name().to_string();
        self.tree = self.settings.params_of(kind);
        self.rebuild_engine();
        self.rerun();
    }

    /// Sets one parameter by dotted key (what the editor does), and re-runs.
    pub fn set_param(&mut self, path: &str, value: Value) -> Result<(), String> {
        let slot = crate::param_tree::get_mut(&mut self.tree, path)
            .ok_or_else(|| format!("no parameter `{path}`"))?;
        *slot = value;
        self.params_changed();
        match &self.param_error {
            Some(e) => Err(e.clone()),
            None => Ok(()),
        }
    }

    /// Resets the current method's parameters to the defaults.
    pub fn reset_params(&mut self) {
        self.tree = params_tree(&MethodConfig::default_for(self.settings.method_kind()));
        self.params_changed();
    }

    /// Loads the paper-as-printed preset of the current method.
    pub fn paper_preset(&mut self) {
        self.tree = params_tree(&MethodConfig::paper_exact(self.settings.method_kind()));
        self.params_changed();
    }

    /// The edited tree changed: rebuild and re-run.
    pub(crate) fn params_changed(&mut self) {
        self.store_tree();
        self.rebuild_engine();
        self.rerun();
    }

    pub(crate) fn store_tree(&mut self) {
        self.settings
            .params
            .insert(self.settings.method.clone(), self.tree.clone());
    }

    fn rebuild_engine(&mut self) {
        let kind = self.settings.method_kind();
        let built = config_from_tree(kind, &self.tree).and_then(|c| {
            c.validate().map_err(|e| e.to_string())?;
            Engine::new(c)
        });
        match built {
            Ok(e) => {
                self.engine = Some(e);
                self.param_error = None;
            }
            Err(e) => {
                // Keep showing the last valid result; say why the edit is not in use.
                self.engine = None;
                self.param_error = Some(e);
            }
        }
        self.history.clear();
        self.sweep = None;
    }

    /// Runs the method again on the shown frame (parameters, method or tracking changed).
    pub fn rerun(&mut self) {
        if self.engine.is_some() && self.frame.is_some() {
            // A new engine (or new tracking state) starts its sequence on this frame.
            self.detect(self.settings.tracking);
        }
    }

    fn detect(&mut self, track: bool) {
        let (Some(engine), Some(frame)) = (&mut self.engine, &self.frame) else {
            return;
        };
        let truth = frame.has_truth.then_some(frame.truth.as_slice());
        let start = Instant::now();
        let mut result = engine.run(frame.frame.view(), frame.index, truth, track);
        // Unique across engines (a parameter change builds a new one), so the
        // overlay and mask caches never mistake a new result for the old one.
        self.results_shown += 1;
        result.generation = self.results_shown;
        self.detect_ms_total += start.elapsed().as_secs_f64() * 1e3;
        self.detections_run += 1;
        if let Some(e) = &result.error {
            self.status = format!("frame {}: {e}", frame.index);
        }
        self.history.record(&result, &frame.name);
        // Keep the chosen spot chosen: the detection that continues its identity.
        self.selected = self.identity.and_then(|id| self.spot_for(&result, id));
        self.result = Some(result);
    }

    /// The spot of `result` that `identity` names.
    fn spot_for(&self, result: &FrameResult, identity: Identity) -> Option<usize> {
        match identity {
            Identity::Truth(id) => {
                let ti = result.truth.iter().position(|t| t.id == id)?;
                let m = result.matching.as_ref()?;
                m.pairs.iter().find(|(t, _)| *t == ti).map(|(_, s)| *s)
            }
            Identity::Track(id) => result.detections.spots.iter().position(|s| s.id == id),
            Identity::Position { .. } => {
                let track = self.history.track(identity);
                let p = track.iter().find(|p| p.frame == result.index)?;
                result
                    .detections
                    .spots
                    .iter()
                    .position(|s| s.x == p.x && s.y == p.y)
            }
        }
    }

    /// Selects spot `i` of the current frame (for the plot and the table).
    pub fn select(&mut self, i: Option<usize>) {
        self.selected = i;
        self.identity = match (i, &self.result) {
            (Some(i), Some(r)) => History::identity_of(r, i),
            _ => None,
        };
    }

    /// Centres the view on spot `i` at `zoom`.
    pub fn zoom_to_spot(&mut self, i: usize, zoom: f32) {
        if let Some(s) = self.result.as_ref().and_then(|r| r.detections.spots.get(i)) {
            self.canvas.focus(s.center(), zoom);
        }
    }

    /// Starts measuring every frame of the sequence in the background (for the plot).
    pub fn run_all(&mut self) {
        if let Some(c) = self.config().cloned()
            && let Ok(e) = Engine::new(c)
        {
            self.sweep = Some((0, e));
        }
    }

    /// Starts or stops playback.
    pub fn toggle_play(&mut self, ctx: &egui::Context) {
        self.playing = !self.playing;
        if self.playing && self.index + 1 >= self.source.len() {
            self.go_to(0);
        }
        self.last_step = ctx.input(|i| i.time);
    }

    pub(crate) fn apply_theme(&self, ctx: &egui::Context) {
        let theme = if self.settings.display.dark {
            egui::Theme::Dark
        } else {
            egui::Theme::Light
        };
        if ctx.theme() != theme {
            ctx.set_theme(theme);
        }
    }
}

/// Helper for panels: the scenario parameters' schema (probed once).
pub(crate) fn scenario_schema(app: &mut ViewerApp) -> Schema {
    if app.scenario_schema.is_none() {
        let tree = serde_json::to_value(&app.settings.scenario_params).unwrap_or(Value::Null);
        let probe = |t: &Value| {
            serde_json::from_value::<ScenarioParams>(t.clone())
                .map(|_| ())
                .map_err(|e| e.to_string())
        };
        app.scenario_schema = Some(Schema::probe(&tree, &probe));
    }
    app.scenario_schema.clone().unwrap_or_default()
}

/// Helper for panels: the current method's schema (probed once per method).
pub(crate) fn method_schema(app: &mut ViewerApp) -> Schema {
    let kind = app.settings.method_kind();
    app.schemas
        .entry(kind.name().to_string())
        .or_insert_with(|| {
            let defaults = params_tree(&MethodConfig::default_for(kind));
            let probe = |t: &Value| config_from_tree(kind, t).map(|_| ());
            Schema::probe(&defaults, &probe)
        })
        .clone()
}
