//! Golden vectors: every event of the fixed-point model for a few small frames,
//! in a line-oriented text format an RTL test bench can read.
//!
//! # Format (version 2; the `mesh` line appears only with the local threshold)
//!
//! One event per line, fields separated by single spaces, integers in decimal,
//! fixed-point values as their **raw** integers (formats in
//! `docs/fpga-datapath.md`). Lines starting with `#` are comments.
//!
//! ```text
//! spot-fpga-vectors 2
//! preset <name> storage <8|16> lanes <N>      parameters: a named preset (FpgaParams)
//! frame <index> <width> <height> <single|sequence>
//! pix <row> <group> <v0> … <vk>               one input clock: the valid lanes (stream values)
//! bg <level> <mad> <samples>                  background estimate used by this frame
//! thr <T>                                     threshold of eq. (1) (with a mesh: the lowest tile threshold)
//! mesh <tile> <l> <s> <t> …                   local-threshold mesh: per tile, row-major, raw `mesh_level`,
//!                                             `mesh_noise`, `mesh_thr` (absent for a flat threshold)
//! cand <x> <y> <weight>                       a candidate window centre (eq. 2), raster order
//! nms <x_q> <y_q> <Σω> <Σωx> <Σωy> <members> a survivor (seed format, 8 fraction bits)
//! roi <k> <kind> <track|-> <x0> <y0> <n> <ref2x> <ref2y> <clamped> <seed_x_q> <seed_y_q>
//! roipix <k> <v0> … <v(n²−1)>                 the ROI FIFO contents, row-major
//! ring <k> <x0> <y0> <side> <s0> <su> <sv>    background ring square and its accumulators
//!                                             (raw `ring_s0`, `ring_su`, `ring_sv`), or `ring <k> -`
//! bgpix <k> <b0> … <b(n²−1)>                  the per-pixel background `bg_pix` of the fit
//! samp <k> <mask> <y0> … <y(n²−1)>            fit samples y (raw `y`), mask of used pixels (0/1 string)
//! pass <k> <p> <kappa_x> <kappa_y> <c_x> <c_y>  pass p's κ (raw Q.24) and weight centre (raw Q.12)
//! acc <k> <p> m <15 moments> r <6 rhs>        normal-matrix accumulators (raw `m_acc`, `r_acc`)
//! solve <k> <p> d <pivots…> a <coeffs…> uv <u v>  LDLᵀ pivots, coefficients, centre (raw)
//! out <k> <x_q> <y_q> <flags>                 the fit's output position (raw `pos`) and flags (bits)
//! track <id> <p_x> <p_y> <v_x> <v_y> <missed> α-β state after the frame (raw `kal_p`, `kal_v`)
//! spot <id> <x_q> <y_q> <flags>               the reported spots (positions × 2¹⁰)
//! end
//! ```
//!
//! `kind` is `detect` (fit at an NMS seed), `predict` (at a track's prediction)
//! or `reacquire`. A missing list (e.g. no coefficients after a singular pivot) is
//! written as nothing between its tag and the next tag.

use crate::error::Error;
use crate::fpga::candidate::{BackgroundEstimate, CandidateTest, ThresholdMap, WindowHit};
use crate::fpga::fixed::FpgaFixed;
use crate::fpga::fixed::fit::{FitRecord, PassRecord};
use crate::fpga::frame_vectors::{FitKind, FitVector, FrameVectors, TrackVector};
use crate::fpga::local_background::RingSums;
use crate::fpga::mesh::{Mesh, MeshTile};
use crate::fpga::nms::Survivor;
use crate::fpga::params::FpgaParams;
use crate::fpga::roi_fifo::RoiWindow;
use crate::fpga::stream::{GroupBeat, clocked_candidates};
use crate::geom::Rect;
use crate::image::{Frame, FrameView, Image};
use crate::spot::Flags;
use std::fmt::Write as _;

/// A set of frames and the preset that produced them.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct VectorSet {
    /// Parameter preset: `default` or `paper`.
    pub preset: String,
    /// Storage bits of the input frames (8 or 16).
    pub storage: u32,
    /// Lanes.
    pub lanes: usize,
    /// The frames.
    pub frames: Vec<FrameVectors>,
}

/// The parameters of a named preset (`default`, `paper`).
pub fn preset(name: &str) -> Result<FpgaParams, Error> {
    match name {
        "default" => Ok(FpgaParams::default()),
        "paper" => Ok(FpgaParams::paper_exact()),
        _ => Err(Error::Parse {
            what: "fpga vectors".into(),
            line: 0,
            message: format!("unknown preset `{name}`; valid presets: default, paper"),
        }),
    }
}

/// Runs the fixed-point model over `frames` (a sequence when `sequence`) and
/// records every event. The stream beats come from the clocked model
/// ([`clocked_candidates`]), whose candidates must equal the pipeline's
/// fast-path ones (an error otherwise).
pub fn record(
    preset_name: &str,
    frames: &[FrameView<'_>],
    sequence: bool,
) -> Result<VectorSet, Error> {
    let params = preset(preset_name)?;
    let lanes = params.stream.lanes;
    let mut model = FpgaFixed::new(params.clone())?;
    let mut set = VectorSet {
        preset: preset_name.to_string(),
        storage: frames.first().map(|f| f.storage_bits()).unwrap_or(8),
        lanes,
        frames: Vec::new(),
    };
    for (index, frame) in frames.iter().enumerate() {
        let mut v = FrameVectors {
            index,
            width: frame.width(),
            height: frame.height(),
            sequence,
            ..FrameVectors::default()
        };
        let det = if sequence {
            model.process_frame_recorded(*frame, &mut v)?
        } else {
            model.locate_recorded(*frame, &mut v)?
        };
        let scale = params
            .stream
            .scale_for(&frame.depth_with(params.stream.saturation))?;
        let test = CandidateTest {
            map: match &v.mesh {
                Some(m) => ThresholdMap::Mesh(m.clone()),
                None => ThresholdMap::Flat(v.threshold),
            },
            min_count: params.candidate.min_count,
            peak_count: params.candidate.peak_count,
        };
        let mut beats = Vec::new();
        let mut clocked = Vec::new();
        let mut hook = |b: &GroupBeat<'_>| beats.push((b.row, b.group, b.lanes.to_vec()));
        match frame {
            FrameView::U8(view) => {
                clocked_candidates(view, scale, lanes, &test, &mut clocked, Some(&mut hook))
            }
            FrameView::U16(view) => {
                clocked_candidates(view, scale, lanes, &test, &mut clocked, Some(&mut hook))
            }
        };
        if clocked != v.candidates {
            return Err(Error::Parse {
                what: "fpga vectors".into(),
                line: 0,
                message: "clocked stream model and fast scan disagree".into(),
            });
        }
        v.beats = beats;
        let s = (FpgaFixed::POSITION_FRAC_BITS as f64).exp2();
        v.spots = det
            .spots
            .iter()
            .map(|sp| {
                (
                    sp.id,
                    (sp.x * s).round() as i64,
                    (sp.y * s).round() as i64,
                    sp.flags.0,
                )
            })
            .collect();
        set.frames.push(v);
    }
    Ok(set)
}

/// Rebuilds the input frames of a set from its `pix` lines (stream values; valid
/// for presets whose stream width equals the input width).
pub fn frames_of(set: &VectorSet) -> Result<Vec<Frame>, Error> {
    set.frames
        .iter()
        .map(|f| {
            let mut data = vec![0u32; f.width * f.height];
            for (row, group, lanes) in &f.beats {
                let x0 = group * set.lanes;
                for (l, v) in lanes.iter().enumerate() {
                    if *row < f.height && x0 + l < f.width {
                        data[row * f.width + x0 + l] = *v;
                    }
                }
            }
            Ok(if set.storage == 8 {
                Frame::U8(Image::from_vec(
                    f.width,
                    f.height,
                    data.iter().map(|&v| v.min(255) as u8).collect(),
                )?)
            } else {
                Frame::U16(Image::from_vec(
                    f.width,
                    f.height,
                    data.iter().map(|&v| v.min(65535) as u16).collect(),
                )?)
            })
        })
        .collect()
}

fn join<T: std::fmt::Display>(out: &mut String, items: impl IntoIterator<Item = T>) {
    for i in items {
        let _ = write!(out, " {i}");
    }
}

/// Writes the set in the text format.
pub fn write(set: &VectorSet) -> String {
    let mut o = String::new();
    let _ = writeln!(o, "spot-fpga-vectors 2");
    let _ = writeln!(
        o,
        "preset {} storage {} lanes {}",
        set.preset, set.storage, set.lanes
    );
    for f in &set.frames {
        let _ = writeln!(
            o,
            "frame {} {} {} {}",
            f.index,
            f.width,
            f.height,
            if f.sequence { "sequence" } else { "single" }
        );
        for (r, g, lanes) in &f.beats {
            let _ = write!(o, "pix {r} {g}");
            join(&mut o, lanes);
            o.push('\n');
        }
        let _ = writeln!(
            o,
            "bg {} {} {}",
            f.background.level, f.background.mad, f.background.samples
        );
        let _ = writeln!(o, "thr {}", f.threshold);
        if let Some(m) = &f.mesh {
            let _ = write!(o, "mesh {}", m.tile);
            join(
                &mut o,
                m.tiles.iter().flat_map(|t| [t.level, t.noise, t.threshold]),
            );
            o.push('\n');
        }
        for c in &f.candidates {
            let _ = writeln!(o, "cand {} {} {}", c.x, c.y, c.weight);
        }
        for s in &f.survivors {
            let _ = writeln!(
                o,
                "nms {} {} {} {} {} {}",
                s.x_q, s.y_q, s.weight, s.wx, s.wy, s.members
            );
        }
        for (k, fit) in f.fits.iter().enumerate() {
            let w = &fit.window;
            let track = fit
                .track
                .map(|t| t.to_string())
                .unwrap_or_else(|| "-".into());
            let _ = writeln!(
                o,
                "roi {k} {} {track} {} {} {} {} {} {} {} {}",
                fit.kind.name(),
                w.rect.x,
                w.rect.y,
                w.rect.width,
                w.ref2_x,
                w.ref2_y,
                u8::from(w.clamped),
                fit.seed_q.0,
                fit.seed_q.1
            );
            let _ = write!(o, "roipix {k}");
            join(&mut o, &fit.pixels);
            o.push('\n');
            match &fit.ring {
                Some(r) => {
                    let _ = writeln!(
                        o,
                        "ring {k} {} {} {} {} {} {}",
                        r.rect.x, r.rect.y, r.rect.width, r.s0, r.su, r.sv
                    );
                }
                None => {
                    let _ = writeln!(o, "ring {k} -");
                }
            }
            let _ = write!(o, "bgpix {k}");
            join(&mut o, &fit.background);
            o.push('\n');
            let mask: String = fit
                .record
                .samples
                .iter()
                .map(|(u, _)| if *u { '1' } else { '0' })
                .collect();
            let _ = write!(o, "samp {k} {}", if mask.is_empty() { "-" } else { &mask });
            join(&mut o, fit.record.samples.iter().map(|(_, y)| *y));
            o.push('\n');
            for (p, pass) in fit.record.passes.iter().enumerate() {
                let _ = writeln!(
                    o,
                    "pass {k} {p} {} {} {} {}",
                    pass.kappa[0], pass.kappa[1], pass.centre[0], pass.centre[1]
                );
                let _ = write!(o, "acc {k} {p} m");
                join(&mut o, pass.moments);
                o.push_str(" r");
                join(&mut o, pass.rhs);
                o.push('\n');
                let _ = write!(o, "solve {k} {p} d");
                join(&mut o, &pass.pivots);
                o.push_str(" a");
                join(&mut o, &pass.coeffs);
                o.push_str(" uv");
                join(&mut o, &pass.centre_uv);
                o.push('\n');
            }
            let _ = writeln!(o, "out {k} {} {} {}", fit.out_q.0, fit.out_q.1, fit.flags.0);
        }
        for t in &f.tracks {
            let _ = writeln!(
                o,
                "track {} {} {} {} {} {}",
                t.id, t.state[0], t.state[1], t.state[2], t.state[3], t.missed
            );
        }
        for (id, x, y, fl) in &f.spots {
            let _ = writeln!(o, "spot {id} {x} {y} {fl}");
        }
        let _ = writeln!(o, "end");
    }
    o
}

struct Fields<'a> {
    it: std::str::SplitWhitespace<'a>,
    line: usize,
}

impl<'a> Fields<'a> {
    fn err(&self, m: impl Into<String>) -> Error {
        Error::Parse {
            what: "fpga vectors".into(),
            line: self.line,
            message: m.into(),
        }
    }
    fn word(&mut self) -> Result<&'a str, Error> {
        self.it.next().ok_or_else(|| self.err("missing field"))
    }
    fn num<T: std::str::FromStr>(&mut self) -> Result<T, Error> {
        let w = self.word()?;
        w.parse()
            .map_err(|_| self.err(format!("`{w}` is not a number")))
    }
    fn expect(&mut self, tag: &str) -> Result<(), Error> {
        let w = self.word()?;
        if w == tag {
            Ok(())
        } else {
            Err(self.err(format!("expected `{tag}`, found `{w}`")))
        }
    }
    /// Numbers up to (not including) the tag `stop` (or the end of the line).
    fn list_until(&mut self, stop: Option<&str>) -> Result<Vec<i64>, Error> {
        let mut v = Vec::new();
        for w in self.it.by_ref() {
            if Some(w) == stop {
                return Ok(v);
            }
            v.push(w.parse().map_err(|_| Error::Parse {
                what: "fpga vectors".into(),
                line: self.line,
                message: format!("`{w}` is not a number"),
            })?);
        }
        if stop.is_some() {
            return Err(self.err(format!("missing `{}`", stop.unwrap_or_default())));
        }
        Ok(v)
    }
}

/// A `roi` line: a new fit, its window and seed (the rest of its lines follow).
fn parse_roi(f: &mut Fields<'_>) -> Result<FitVector, Error> {
    let _k: usize = f.num()?;
    let kw = f.word()?;
    let kind = FitKind::parse(kw).ok_or_else(|| f.err(format!("unknown fit kind `{kw}`")))?;
    let tw = f.word()?;
    let track = if tw == "-" {
        None
    } else {
        Some(tw.parse().map_err(|_| f.err("bad track id"))?)
    };
    let (x0, y0, n, rx, ry, cl) = (
        f.num()?,
        f.num()?,
        f.num()?,
        f.num()?,
        f.num()?,
        f.num::<u8>()?,
    );
    let seed_q = (f.num()?, f.num()?);
    Ok(FitVector {
        kind,
        track,
        window: RoiWindow {
            rect: Rect::new(x0, y0, n, n),
            ref2_x: rx,
            ref2_y: ry,
            clamped: cl != 0,
        },
        seed_q,
        pixels: Vec::new(),
        ring: None,
        background: Vec::new(),
        record: FitRecord::default(),
        out_q: (0, 0),
        flags: Flags::NONE,
    })
}

/// A `ring` line's body: `-` (the frame level was used) or the ring square and
/// its accumulators.
fn parse_ring(f: &mut Fields<'_>) -> Result<Option<RingSums>, Error> {
    let first = f.word()?;
    if first == "-" {
        return Ok(None);
    }
    let x0 = first
        .parse()
        .map_err(|_| f.err(format!("`{first}` is not a number")))?;
    let (y0, side) = (f.num()?, f.num()?);
    Ok(Some(RingSums {
        rect: Rect::new(x0, y0, side, side),
        s0: f.num()?,
        su: f.num()?,
        sv: f.num()?,
    }))
}

/// An `acc` or `solve` line: one pass's accumulators or solver outputs.
fn parse_pass_line(tag: &str, f: &mut Fields<'_>, fit: &mut FitVector) -> Result<(), Error> {
    let p: usize = f.num()?;
    let pass = fit
        .record
        .passes
        .get_mut(p)
        .ok_or_else(|| f.err(format!("pass {p} has no `pass` line")))?;
    if tag == "acc" {
        f.expect("m")?;
        let m = f.list_until(Some("r"))?;
        let r = f.list_until(None)?;
        pass.moments = m.try_into().map_err(|_| f.err("need 15 moments"))?;
        pass.rhs = r.try_into().map_err(|_| f.err("need 6 rhs values"))?;
    } else {
        f.expect("d")?;
        pass.pivots = f.list_until(Some("a"))?;
        pass.coeffs = f.list_until(Some("uv"))?;
        pass.centre_uv = f.list_until(None)?;
    }
    Ok(())
}

/// A line that belongs to fit `k` (its first field), after its `roi` line.
fn parse_fit_line(tag: &str, f: &mut Fields<'_>, fr: &mut FrameVectors) -> Result<(), Error> {
    let k: usize = f.num()?;
    let fit = fr
        .fits
        .get_mut(k)
        .ok_or_else(|| f.err(format!("fit {k} has no `roi` line")))?;
    match tag {
        "roipix" => fit.pixels = f.list_until(None)?.into_iter().map(|v| v as u32).collect(),
        "ring" => fit.ring = parse_ring(f)?,
        "bgpix" => fit.background = f.list_until(None)?.into_iter().map(|v| v as i32).collect(),
        "samp" => {
            let mask = f.word()?.to_string();
            let ys = f.list_until(None)?;
            let mask = if mask == "-" { String::new() } else { mask };
            if mask.len() != ys.len() {
                return Err(f.err("mask and samples differ in length"));
            }
            fit.record.samples = mask.chars().map(|c| c == '1').zip(ys).collect();
        }
        "pass" => {
            let _p: usize = f.num()?;
            fit.record.passes.push(PassRecord {
                kappa: [f.num()?, f.num()?],
                centre: [f.num()?, f.num()?],
                ..PassRecord::default()
            });
        }
        "acc" | "solve" => parse_pass_line(tag, f, fit)?,
        "out" => {
            fit.out_q = (f.num()?, f.num()?);
            fit.flags = Flags(f.num()?);
        }
        _ => return Err(f.err(format!("unknown tag `{tag}`"))),
    }
    Ok(())
}

/// A line inside a frame (between `frame` and `end`).
fn parse_frame_line(tag: &str, f: &mut Fields<'_>, fr: &mut FrameVectors) -> Result<(), Error> {
    match tag {
        "pix" => {
            let (r, g) = (f.num()?, f.num()?);
            let lanes = f.list_until(None)?.into_iter().map(|v| v as u32).collect();
            fr.beats.push((r, g, lanes));
        }
        "bg" => {
            fr.background = BackgroundEstimate {
                level: f.num()?,
                mad: f.num()?,
                samples: f.num()?,
            }
        }
        "thr" => fr.threshold = f.num()?,
        "mesh" => {
            let tile: usize = f.num()?;
            let v = f.list_until(None)?;
            if v.len() % 3 != 0 {
                return Err(f.err("mesh values come in threes (level, noise, threshold)"));
            }
            let tiles = v
                .chunks(3)
                .map(|c| MeshTile {
                    level: c[0] as u32,
                    noise: c[1] as u32,
                    threshold: c[2] as u32,
                })
                .collect();
            fr.mesh = Some(
                Mesh::from_tiles(tile, fr.width, fr.height, tiles)
                    .map_err(|e| f.err(e.to_string()))?,
            );
        }
        "track" => fr.tracks.push(TrackVector {
            id: f.num()?,
            state: [f.num()?, f.num()?, f.num()?, f.num()?],
            missed: f.num()?,
        }),
        "spot" => fr.spots.push((f.num()?, f.num()?, f.num()?, f.num()?)),
        "cand" => fr.candidates.push(WindowHit {
            x: f.num()?,
            y: f.num()?,
            weight: f.num()?,
        }),
        "nms" => {
            let (x_q, y_q, weight, wx, wy, members) =
                (f.num()?, f.num()?, f.num()?, f.num()?, f.num()?, f.num()?);
            // The bbox is not part of the vectors; the replay compares without it.
            fr.survivors.push(Survivor {
                x_q,
                y_q,
                weight,
                wx,
                wy,
                members,
                bbox: Rect::default(),
            });
        }
        "roi" => fr.fits.push(parse_roi(f)?),
        _ => parse_fit_line(tag, f, fr)?,
    }
    Ok(())
}

/// Parses the text format.
pub fn parse(text: &str) -> Result<VectorSet, Error> {
    let mut set = VectorSet::default();
    let mut cur: Option<FrameVectors> = None;
    let mut header = false;
    for (ln, line) in text.lines().enumerate() {
        let t = line.trim();
        if t.is_empty() || t.starts_with('#') {
            continue;
        }
        let mut f = Fields {
            it: t.split_whitespace(),
            line: ln + 1,
        };
        let tag = f.word()?;
        if !header {
            if tag != "spot-fpga-vectors" || f.word()? != "2" {
                return Err(f.err("not a version-2 golden vector file"));
            }
            header = true;
            continue;
        }
        match tag {
            "preset" => {
                set.preset = f.word()?.to_string();
                f.expect("storage")?;
                set.storage = f.num()?;
                f.expect("lanes")?;
                set.lanes = f.num()?;
            }
            "frame" => {
                if cur.is_some() {
                    return Err(f.err("`frame` before `end`"));
                }
                cur = Some(FrameVectors {
                    index: f.num()?,
                    width: f.num()?,
                    height: f.num()?,
                    sequence: f.word()? == "sequence",
                    ..FrameVectors::default()
                });
            }
            _ => {
                let Some(fr) = cur.as_mut() else {
                    return Err(f.err(format!("`{tag}` outside a frame")));
                };
                if tag == "end" {
                    set.frames.extend(cur.take());
                } else {
                    parse_frame_line(tag, &mut f, fr)?;
                }
            }
        }
    }
    if cur.is_some() {
        return Err(Error::Parse {
            what: "fpga vectors".into(),
            line: text.lines().count(),
            message: "missing `end`".into(),
        });
    }
    Ok(set)
}
