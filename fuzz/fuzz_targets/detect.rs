//! Fuzzes detection: any frame (size, depth and pixels from the input), any
//! registered method, any saturation level in `[1, storage maximum]`. The
//! method must not panic, must succeed, and must keep the border contract of
//! `Locator` (finite centres inside the frame, and inside the clipped ROI).
#![no_main]

use libfuzzer_sys::fuzz_target;
use spot_core::registry::{self, MethodConfig};
use spot_core::spot::MethodKind;
use spot_core::{Frame, Image, Rect};

fuzz_target!(|data: &[u8]| {
    let [w, h, flags, m, s0, s1, rx, ry, pixels @ ..] = data else {
        return;
    };
    let (w, h) = (1 + *w as usize % 96, 1 + *h as usize % 96);
    let sixteen = flags & 1 == 1;
    let kind = MethodKind::ALL[*m as usize % MethodKind::ALL.len()];
    let max: u32 = if sixteen { 65535 } else { 255 };
    let mut config = if flags & 2 == 2 {
        MethodConfig::paper_exact(kind)
    } else {
        MethodConfig::default_for(kind)
    };
    if flags & 4 == 4 {
        config.set_saturation(Some(1 + u16::from_le_bytes([*s0, *s1]) as u32 % max));
    }
    let n = w * h;
    let frame = if sixteen {
        let px = (0..n)
            .map(|i| {
                let k = (2 * i) % pixels.len().max(1);
                let lo = pixels.get(k).copied().unwrap_or(0);
                let hi = pixels.get(k + 1).copied().unwrap_or(0);
                u16::from_le_bytes([lo, hi])
            })
            .collect();
        Frame::U16(Image::from_vec(w, h, px).unwrap())
    } else {
        let px = (0..n)
            .map(|i| pixels.get(i % pixels.len().max(1)).copied().unwrap_or(0))
            .collect();
        Frame::U8(Image::from_vec(w, h, px).unwrap())
    };
    let Ok(mut loc) = registry::build(&config) else {
        return;
    };
    let d = loc.locate(frame.view(), None).expect("a valid frame is located");
    let full = Rect::full(w, h);
    for s in &d.spots {
        assert!(s.x.is_finite() && s.y.is_finite() && full.contains_point(s.x, s.y), "{s:?}");
    }
    let roi = Rect::new(*rx as usize % w, *ry as usize % h, 1 + *rx as usize, 1 + *ry as usize);
    let clipped = roi.intersect(&full).unwrap();
    let d = loc.locate_in(frame.view(), roi, None).expect("an ROI in the frame is searched");
    for s in &d.spots {
        assert!(clipped.contains_point(s.x, s.y), "{s:?} outside {clipped}");
    }
});
