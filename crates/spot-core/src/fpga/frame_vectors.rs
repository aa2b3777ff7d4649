//! What one frame of the fixed-point model produced, event by event: the
//! candidates, survivors, ROIs, fit accumulators and solver outputs and the track
//! states the pipeline records when asked to
//! ([`crate::fpga::fixed::FpgaFixed::process_frame_recorded`]). The golden
//! vectors ([`crate::fpga::vectors`]) write and read these records.

use crate::fpga::candidate::{BackgroundEstimate, WindowHit};
use crate::fpga::fixed::fit::FitRecord;
use crate::fpga::local_background::RingSums;
use crate::fpga::nms::Survivor;
use crate::fpga::roi_fifo::RoiWindow;
use crate::spot::Flags;

/// Why a fit ran.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FitKind {
    /// At an NMS survivor (single frame, or a newborn track).
    Detect,
    /// At a track's prediction.
    Predict,
    /// At the survivor matched to a track whose ROI missed.
    Reacquire,
}

impl FitKind {
    /// The name in the golden-vector text.
    pub fn name(self) -> &'static str {
        match self {
            FitKind::Detect => "detect",
            FitKind::Predict => "predict",
            FitKind::Reacquire => "reacquire",
        }
    }
    /// The kind a name of [`FitKind::name`] stands for.
    pub fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "detect" => FitKind::Detect,
            "predict" => FitKind::Predict,
            "reacquire" => FitKind::Reacquire,
            _ => return None,
        })
    }
}

/// One fit's vectors.
#[derive(Clone, Debug, PartialEq)]
pub struct FitVector {
    /// Why it ran.
    pub kind: FitKind,
    /// The track it measured (or is born as).
    pub track: Option<u32>,
    /// The ROI.
    pub window: RoiWindow,
    /// The seed, raw seed format.
    pub seed_q: (i64, i64),
    /// The ROI FIFO contents.
    pub pixels: Vec<u32>,
    /// The background ring's accumulators (`None`: the frame level was used).
    pub ring: Option<RingSums>,
    /// The per-pixel background `bg_pix` the fit used.
    pub background: Vec<i32>,
    /// Samples, accumulators and solver outputs.
    pub record: FitRecord,
    /// Output position, raw `pos`.
    pub out_q: (i64, i64),
    /// Output flags.
    pub flags: Flags,
}

/// One track's state after a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TrackVector {
    /// Track id.
    pub id: u32,
    /// Raw `[p_x, p_y, v_x, v_y]`.
    pub state: [i64; 4],
    /// Consecutive misses.
    pub missed: u32,
}

/// Everything one frame produced.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct FrameVectors {
    /// Frame index in the set.
    pub index: usize,
    /// Width.
    pub width: usize,
    /// Height.
    pub height: usize,
    /// Sequence mode (tracks) or single frame.
    pub sequence: bool,
    /// Input clocks: (row, group, lanes).
    pub beats: Vec<(usize, usize, Vec<u32>)>,
    /// Background used.
    pub background: BackgroundEstimate,
    /// Threshold used (with a mesh: its lowest tile threshold).
    pub threshold: u32,
    /// The local-threshold mesh used, if any.
    pub mesh: Option<crate::fpga::mesh::Mesh>,
    /// Candidates.
    pub candidates: Vec<WindowHit>,
    /// Survivors.
    pub survivors: Vec<Survivor>,
    /// Fits, in the order they ran.
    pub fits: Vec<FitVector>,
    /// Tracks after the frame.
    pub tracks: Vec<TrackVector>,
    /// Reported spots: (id, x_q, y_q, flags).
    pub spots: Vec<(u32, i64, i64, u32)>,
}
