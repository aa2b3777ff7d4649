//! Fuzzes the decoders: any bytes, read as a whole file and as page 1 of a
//! TIFF. Decoding must return a frame or an error, never panic; a frame that
//! decodes must have the size and signal depth it claims, and its default
//! detection (`auto`) must succeed on it when it is small enough to be quick.
#![no_main]

use libfuzzer_sys::fuzz_target;
use spot_core::io::{ColourPolicy, decode_frame_with, decode_page};
use spot_core::registry::{self, MethodConfig};
use spot_core::spot::MethodKind;

fuzz_target!(|data: &[u8]| {
    let _ = decode_page(data, 1, ColourPolicy::Mean);
    let Ok(frame) = decode_frame_with(data, ColourPolicy::Mean) else {
        return;
    };
    let view = frame.view();
    let (w, h) = (view.width(), view.height());
    assert!(w > 0 && h > 0);
    let depth = view.signal_depth();
    assert!(depth.max_value() <= view.storage_max(), "{depth:?}");
    if w * h > 256 * 256 {
        return;
    }
    let mut loc = registry::build(&MethodConfig::default_for(MethodKind::Auto)).unwrap();
    let d = loc.locate(view, None).expect("a decoded frame is located");
    for s in &d.spots {
        assert!(s.x.is_finite() && s.y.is_finite(), "{s:?}");
    }
});
