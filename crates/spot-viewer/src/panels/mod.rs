//! The panels around the canvas. Each reads and changes the [`crate::app::ViewerApp`]
//! through its methods; none draws on the image (that is [`crate::overlays`]).
//!
//! | panel | where | what |
//! |---|---|---|
//! | [`menu`] | top | File (open, export), Simulate, View, Help |
//! | [`controls`] | left | method, live parameters, overlay toggles, contrast |
//! | [`results`] | right | the spot table ([`table`]) and the track plot ([`plot`]) |
//! | [`sequence`] | bottom | frame stepping, playback, tracking, status line |
//! | [`windows`] | floating | scenario settings, keyboard help |

pub mod controls;
pub mod menu;
pub mod plot;
pub mod results;
pub mod sequence;
pub mod table;
pub mod windows;
