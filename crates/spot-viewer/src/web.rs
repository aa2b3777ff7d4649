//! The browser entry point: `start(canvas_id)` exported to JavaScript, URL query
//! options, and the JS hooks a test reads (`window.spotViewer`, and the text of
//! the `#spot-status` element).
//!
//! Hooks, set after each newly drawn result:
//! `window.spotViewer = { ready: true, frame, frames, method, spots, truth,
//! matched, error, detect_ms, ui_ms, draws }`. The page's own script adds
//! `panicked` (see `web/index.html`).

use wasm_bindgen::{JsCast, prelude::*};

use crate::app::{StartOptions, Summary, ViewerApp};

/// The running app, kept so the page can ask whether it panicked.
#[wasm_bindgen]
pub struct WebHandle {
    runner: eframe::WebRunner,
}

impl std::fmt::Debug for WebHandle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WebHandle")
            .field("panicked", &self.runner.has_panicked())
            .finish()
    }
}

#[wasm_bindgen]
impl WebHandle {
    /// Whether the app has panicked.
    #[wasm_bindgen]
    pub fn has_panicked(&self) -> bool {
        self.runner.has_panicked()
    }

    /// The panic message, if any.
    #[wasm_bindgen]
    pub fn panic_message(&self) -> Option<String> {
        self.runner.panic_summary().map(|s| s.message())
    }
}

/// Starts the viewer on the `<canvas id=canvas_id>`.
///
/// URL query options: `scenario`, `frames`, `seed`, `method`, `spot` (focus
/// spot index), `zoom`, `fresh` (ignore stored settings), `bench` (frames).
#[wasm_bindgen]
pub async fn start(canvas_id: String) -> Result<WebHandle, JsValue> {
    let window = web_sys::window().ok_or("no window")?;
    let document = window.document().ok_or("no document")?;
    let canvas = document
        .get_element_by_id(&canvas_id)
        .ok_or_else(|| format!("no element #{canvas_id}"))?
        .dyn_into::<web_sys::HtmlCanvasElement>()?;
    let options = options_from_query(&window.location().search().unwrap_or_default());
    let runner = eframe::WebRunner::new();
    runner
        .start(
            canvas,
            eframe::WebOptions::default(),
            Box::new(move |cc| {
                let mut app = ViewerApp::new(cc, options);
                let mut draws = 0u64;
                app.set_drawn_hook(Box::new(move |s| {
                    draws += 1;
                    publish(s, draws);
                }));
                Ok(Box::new(app))
            }),
        )
        .await?;
    Ok(WebHandle { runner })
}

fn options_from_query(search: &str) -> StartOptions {
    let mut o = StartOptions::default();
    for pair in search
        .trim_start_matches('?')
        .split('&')
        .filter(|p| !p.is_empty())
    {
        let (k, v) = pair.split_once('=').unwrap_or((pair, ""));
        match k {
            "scenario" => o.scenario = Some(v.to_string()),
            "frames" => o.frames = v.parse().ok(),
            "seed" => o.seed = v.parse().ok(),
            "method" => o.method = v.parse().ok(),
            "spot" => o.focus_spot = v.parse().ok(),
            "zoom" => o.focus_zoom = v.parse().ok(),
            "fresh" => o.fresh = true,
            "bench" => {
                o.bench_frames = v.parse().ok();
                o.report = true;
            }
            _ => {}
        }
    }
    o
}

fn publish(s: &Summary, draws: u64) {
    let Some(window) = web_sys::window() else {
        return;
    };
    let obj = js_sys::Object::new();
    let set = |k: &str, v: JsValue| {
        let _ = js_sys::Reflect::set(&obj, &JsValue::from_str(k), &v);
    };
    set("ready", JsValue::TRUE);
    set("frame", JsValue::from_f64(s.frame as f64));
    set("frames", JsValue::from_f64(s.frames as f64));
    set("method", JsValue::from_str(&s.method));
    set("spots", JsValue::from_f64(s.spots as f64));
    set(
        "truth",
        s.truth
            .map(|t| JsValue::from_f64(t as f64))
            .unwrap_or(JsValue::NULL),
    );
    set(
        "matched",
        s.matched
            .map(|t| JsValue::from_f64(t as f64))
            .unwrap_or(JsValue::NULL),
    );
    set(
        "error",
        s.error
            .as_deref()
            .map(JsValue::from_str)
            .unwrap_or(JsValue::NULL),
    );
    set("detect_ms", JsValue::from_f64(s.detect_ms));
    set("ui_ms", JsValue::from_f64(s.ui_ms));
    set("draws", JsValue::from_f64(draws as f64));
    let _ = js_sys::Reflect::set(&window, &JsValue::from_str("spotViewer"), &obj);
    if let Some(el) = window
        .document()
        .and_then(|d| d.get_element_by_id("spot-status"))
    {
        el.set_text_content(Some(&format!(
            "ready frame={} method={} spots={} truth={} matched={} ui_ms={:.2} detect_ms={:.2}",
            s.frame,
            s.method,
            s.spots,
            s.truth.map(|t| t.to_string()).unwrap_or_else(|| "-".into()),
            s.matched
                .map(|t| t.to_string())
                .unwrap_or_else(|| "-".into()),
            s.ui_ms,
            s.detect_ms
        )));
    }
}
