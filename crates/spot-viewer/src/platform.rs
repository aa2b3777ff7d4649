//! What differs between the native window and the browser: file dialogs, reading
//! dropped files, saving a CSV (a file dialog, or a browser download). Results that arrive later (the browser reads
//! files asynchronously) are posted to an [`Inbox`] the app empties each frame.

use std::sync::{Arc, Mutex};

use crate::source::FileEntry;

/// Something that arrived from outside the frame loop.
#[derive(Debug)]
pub enum Incoming {
    /// Files to open as a sequence (replacing the current one).
    Files(Vec<FileEntry>),
    /// A message for the status line.
    Message(String),
}

/// A shared queue of [`Incoming`] items.
#[derive(Clone, Debug, Default)]
pub struct Inbox(Arc<Mutex<Vec<Incoming>>>);

impl Inbox {
    /// Posts an item.
    pub fn post(&self, item: Incoming) {
        if let Ok(mut q) = self.0.lock() {
            q.push(item);
        }
    }

    /// Takes every posted item.
    pub fn take(&self) -> Vec<Incoming> {
        self.0
            .lock()
            .map(|mut q| std::mem::take(&mut *q))
            .unwrap_or_default()
    }
}

/// Whether there is a native file system (folders, paths).
pub const NATIVE: bool = cfg!(not(target_arch = "wasm32"));

/// Image file extensions the dialogs offer.
const EXTENSIONS: [&str; 6] = ["png", "tif", "tiff", "bmp", "pgm", "pnm"];

/// Asks for one or several image files.
pub fn open_files(inbox: &Inbox, ctx: &egui::Context) {
    #[cfg(not(target_arch = "wasm32"))]
    {
        let _ = ctx;
        let picked = rfd::FileDialog::new()
            .add_filter("images", &EXTENSIONS)
            .add_filter("truth", &["csv"])
            .set_title("Open frames")
            .pick_files();
        if let Some(paths) = picked {
            inbox.post(Incoming::Files(
                paths.into_iter().map(crate::source::path_entry).collect(),
            ));
        }
    }
    #[cfg(target_arch = "wasm32")]
    {
        let inbox = inbox.clone();
        let ctx = ctx.clone();
        wasm_bindgen_futures::spawn_local(async move {
            let picked = rfd::AsyncFileDialog::new()
                .add_filter("images", &EXTENSIONS)
                .pick_files()
                .await;
            if let Some(handles) = picked {
                let mut entries = Vec::new();
                for h in handles {
                    let bytes = h.read().await;
                    entries.push(FileEntry {
                        name: h.file_name(),
                        path: None,
                        bytes: Some(bytes.into()),
                    });
                }
                inbox.post(Incoming::Files(entries));
                ctx.request_repaint();
            }
        });
    }
}

/// Asks for a folder and opens its image files as a sequence (native only).
pub fn open_folder(inbox: &Inbox) {
    #[cfg(not(target_arch = "wasm32"))]
    if let Some(dir) = rfd::FileDialog::new()
        .set_title("Open a folder of frames")
        .pick_folder()
    {
        match crate::source::folder_entries(&dir) {
            Ok(entries) if entries.is_empty() => inbox.post(Incoming::Message(format!(
                "no PNG/TIFF/BMP/PGM files in {}",
                dir.display()
            ))),
            Ok(entries) => inbox.post(Incoming::Files(entries)),
            Err(e) => inbox.post(Incoming::Message(e)),
        }
    }
    #[cfg(target_arch = "wasm32")]
    let _ = inbox;
}

/// Reads files dropped on the window and posts them.
pub fn receive_dropped(files: Vec<egui::DroppedFileHandle>, inbox: &Inbox, ctx: &egui::Context) {
    if files.is_empty() {
        return;
    }
    #[cfg(not(target_arch = "wasm32"))]
    {
        let _ = ctx;
        let mut entries = Vec::new();
        for f in files {
            let path = f.path().to_path_buf();
            if path.is_dir() {
                match crate::source::folder_entries(&path) {
                    Ok(mut e) => entries.append(&mut e),
                    Err(e) => inbox.post(Incoming::Message(e)),
                }
            } else if path.is_file() {
                entries.push(crate::source::path_entry(path));
            } else {
                match f.bytes() {
                    Ok(b) => entries.push(FileEntry {
                        name: path
                            .file_name()
                            .map(|n| n.to_string_lossy().into_owned())
                            .unwrap_or_default(),
                        path: None,
                        bytes: Some(b.into()),
                    }),
                    Err(e) => inbox.post(Incoming::Message(e)),
                }
            }
        }
        inbox.post(Incoming::Files(entries));
    }
    #[cfg(target_arch = "wasm32")]
    {
        let inbox = inbox.clone();
        let ctx = ctx.clone();
        wasm_bindgen_futures::spawn_local(async move {
            let mut entries = Vec::new();
            for f in files {
                let name = f
                    .path()
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default();
                match f.bytes_async().await {
                    Ok(b) => entries.push(FileEntry {
                        name,
                        path: None,
                        bytes: Some(b.into()),
                    }),
                    Err(e) => inbox.post(Incoming::Message(format!("{name}: {e}"))),
                }
            }
            inbox.post(Incoming::Files(entries));
            ctx.request_repaint();
        });
    }
}

/// Saves `text` as a file the user chooses (native) or downloads it (web).
/// Returns a message for the status line.
pub fn save_text(suggested_name: &str, text: &str) -> String {
    #[cfg(not(target_arch = "wasm32"))]
    {
        let Some(path) = rfd::FileDialog::new()
            .set_file_name(suggested_name)
            .add_filter("CSV", &["csv"])
            .save_file()
        else {
            return "export cancelled".to_string();
        };
        match std::fs::write(&path, text) {
            Ok(()) => format!("wrote {}", path.display()),
            Err(e) => format!("cannot write {}: {e}", path.display()),
        }
    }
    #[cfg(target_arch = "wasm32")]
    {
        match download(suggested_name, text) {
            Ok(()) => format!("downloaded {suggested_name}"),
            Err(e) => format!("download failed: {e}"),
        }
    }
}

/// Offers `text` as a file download.
#[cfg(target_arch = "wasm32")]
fn download(name: &str, text: &str) -> Result<(), String> {
    use wasm_bindgen::{JsCast, JsValue};
    let err = |e: JsValue| format!("{e:?}");
    let window = web_sys::window().ok_or("no window")?;
    let document = window.document().ok_or("no document")?;
    let parts = js_sys::Array::of1(&JsValue::from_str(text));
    let props = web_sys::BlobPropertyBag::new();
    props.set_type("text/csv");
    let blob = web_sys::Blob::new_with_str_sequence_and_options(&parts, &props).map_err(err)?;
    let url = web_sys::Url::create_object_url_with_blob(&blob).map_err(err)?;
    let a = document
        .create_element("a")
        .map_err(err)?
        .dyn_into::<web_sys::HtmlAnchorElement>()
        .map_err(|_| "not an anchor")?;
    a.set_href(&url);
    a.set_download(name);
    a.click();
    web_sys::Url::revoke_object_url(&url).map_err(err)?;
    Ok(())
}
