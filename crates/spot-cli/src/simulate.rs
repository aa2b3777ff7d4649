//! `spot simulate`: frames and ground truth of a named scenario.

use std::io::Write;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;

use spot_core::config::apply_overrides;
use spot_core::image::{Frame, Image};
use spot_core::io::save_frame;
use spot_core::sim::scenarios::{NAMES, Scenario, ScenarioParams};
use spot_core::sim::truth;

use crate::args::{ScenarioOptions, SimulateArgs, parse_sets};
use crate::status::Status;

/// The scenario parameters the options describe (`--set` applied last).
pub fn scenario_params(o: &ScenarioOptions) -> Result<ScenarioParams, String> {
    let mut params = ScenarioParams {
        seed: o.seed,
        frames: o.frames,
        bits: o.bits,
        snr_db: o.snr,
        diameter: o.diameter,
        fps: o.fps,
        distance_m: o.distance,
        static_position: o.static_position,
        diffraction: o.diffraction,
        ..ScenarioParams::default()
    };
    if let Some(n) = &o.noise {
        params.noise = n.parse().map_err(|e: spot_core::Error| e.to_string())?;
    }
    if let Some(m) = &o.mode {
        params.mode = m.parse().map_err(|e: spot_core::Error| e.to_string())?;
    }
    let sets = parse_sets(&o.set)?;
    if !sets.is_empty() {
        params = apply_overrides(&params, &sets, "the scenario").map_err(|e| e.to_string())?;
    }
    Ok(params)
}

/// Writes a 16-bit greyscale PNG with an `sBIT` chunk declaring `bits`
/// significant bits (what a 12-bit camera's driver writes; the `image` crate's
/// encoder has no way to add it).
pub fn save_png_with_sbit(
    img: &Image<u16>,
    bits: u8,
    path: &std::path::Path,
) -> Result<(), String> {
    let what = |e: &dyn std::fmt::Display| format!("cannot write {}: {e}", path.display());
    let file = std::fs::File::create(path).map_err(|e| what(&e))?;
    let mut enc = png::Encoder::new(
        std::io::BufWriter::new(file),
        img.width() as u32,
        img.height() as u32,
    );
    enc.set_color(png::ColorType::Grayscale);
    enc.set_depth(png::BitDepth::Sixteen);
    let mut writer = enc.write_header().map_err(|e| what(&e))?;
    // sBIT must come before the image data (PNG spec §11.3.3.4).
    writer
        .write_chunk(png::chunk::sBIT, &[bits])
        .map_err(|e| what(&e))?;
    let data: Vec<u8> = img
        .as_slice()
        .iter()
        .flat_map(|v| v.to_be_bytes())
        .collect();
    writer.write_image_data(&data).map_err(|e| what(&e))?;
    writer.finish().map_err(|e| what(&e))
}

pub fn run(a: SimulateArgs) -> Result<Status, String> {
    if a.list {
        for name in NAMES {
            println!("{name}");
        }
        return Ok(Status::Ok);
    }
    let name = a.scenario.clone().expect("clap requires a scenario");
    let dir = a.out.clone().expect("clap requires --out");
    let ext = match a.format.to_ascii_lowercase().as_str() {
        "png" => "png",
        "tif" | "tiff" => "tif",
        "pgm" => "pgm",
        other => return Err(format!("--format must be png, tif or pgm, not `{other}`")),
    };
    let params = scenario_params(&a.options)?;
    let scenario = Scenario::by_name(&name, params.clone()).map_err(|e| e.to_string())?;
    std::fs::create_dir_all(&dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let params_json = serde_json::json!({ "scenario": name, "params": params });
    std::fs::write(
        dir.join("scenario.json"),
        serde_json::to_string_pretty(&params_json).expect("serialisable"),
    )
    .map_err(|e| format!("cannot write scenario.json: {e}"))?;

    let truth_path = dir.join("truth.csv");
    let mut truth_file = std::io::BufWriter::new(
        std::fs::File::create(&truth_path)
            .map_err(|e| format!("cannot create {}: {e}", truth_path.display()))?,
    );
    writeln!(truth_file, "{}", truth::HEADER).map_err(|e| e.to_string())?;

    let n = scenario.len();
    let digits = n.saturating_sub(1).to_string().len().max(5);
    let threads = a
        .threads
        .unwrap_or_else(|| {
            std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(1)
        })
        .clamp(1, n.max(1));
    let next = AtomicUsize::new(0);
    let (tx, rx) = mpsc::channel();
    let bar = indicatif::ProgressBar::new(n as u64);
    let written =
        std::thread::scope(|scope| -> Result<usize, String> {
            for _ in 0..threads {
                let tx = tx.clone();
                let (scenario, next, dir) = (&scenario, &next, &dir);
                scope.spawn(move || {
                    loop {
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        if i >= n {
                            break;
                        }
                        let result = scenario.frame(i).map_err(|e| e.to_string()).and_then(
                            |(frame, rows)| {
                                let path = dir.join(format!("frame_{i:0digits$}.{ext}"));
                                match (scenario.significant_bits(), &frame, ext) {
                                    (Some(bits), Frame::U16(img), "png") => {
                                        save_png_with_sbit(img, bits, &path)?
                                    }
                                    _ => save_frame(&frame, &path).map_err(|e| e.to_string())?,
                                }
                                Ok(rows)
                            },
                        );
                        if tx.send((i, result)).is_err() {
                            break;
                        }
                    }
                });
            }
            drop(tx);
            // Truth rows are written in frame order as frames complete.
            let mut pending = std::collections::BTreeMap::new();
            let mut next_write = 0;
            for (i, result) in rx {
                pending.insert(i, result);
                while let Some(result) = pending.remove(&next_write) {
                    let rows = result.map_err(|e| {
                        next.store(n, Ordering::Relaxed);
                        format!("frame {next_write}: {e}")
                    })?;
                    truth::write_csv_rows(&rows, &mut truth_file).map_err(|e| e.to_string())?;
                    truth_file.flush().map_err(|e| e.to_string())?;
                    next_write += 1;
                    bar.inc(1);
                }
            }
            Ok(next_write)
        })?;
    bar.finish_and_clear();
    eprintln!(
        "spot: wrote {written} frame(s) of {name} and truth.csv to {}",
        dir.display()
    );
    Ok(Status::Ok)
}
