//! Look-back tracking inside your own camera loop.
//!
//! A camera thread pushes frames into a small bounded channel, as a driver callback would;
//! `run_real_from` takes them from the channel, runs the ONNX detector in its own thread on the newest frame
//! it can take, and hands every frame's tracks to a callback as soon as they are ready — here it prints one
//! line per frame, where a robot would publish the tracks or steer.
//!
//! ```sh
//! cargo run --release --example camera_loop -- ../shared/data/video/vtest_frames \
//!     ../shared/data/models/yolox_nano.onnx person
//! ```
//!
//! Arguments: a folder of frames standing in for the camera (read at 10 frames per second), a YOLOX model,
//! and the class names to keep (COCO, comma-separated; default `person`).

use kestrel::detect::classes::ClassNames;
use kestrel::detect::{Arch, DetectorOptions, OnnxDetector};
use kestrel::lookback::{Clock, Mode, OnnxSource, RunConfig, run_real_from};
use std::path::PathBuf;
use std::sync::mpsc::sync_channel;
use std::time::Duration;

const CAMERA_FPS: f64 = 10.0;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let (Some(frames_dir), Some(model)) = (args.next(), args.next()) else {
        eprintln!("usage: camera_loop FRAMES_DIR MODEL.onnx [CLASSES]");
        std::process::exit(2);
    };
    let classes = ClassNames::coco80().parse_filter(&args.next().unwrap_or("person".into()))?;

    let opts = DetectorOptions {
        classes: Some(classes),
        ..DetectorOptions::default()
    };
    let detector = OnnxDetector::new(&PathBuf::from(model), Arch::Yolox, &opts)?;

    // The camera: a thread that delivers one frame every 1 / CAMERA_FPS seconds. The channel holds two
    // frames, so a tracker that falls behind slows the camera instead of filling memory.
    let files = kestrel::io::frames::list_images(frames_dir.as_ref())?;
    let (tx, rx) = sync_channel(2);
    let camera = std::thread::spawn(move || {
        for (k, path) in files.iter().enumerate() {
            let frame = kestrel::io::frames::load_rgb(path).map(|img| (k, img));
            if tx.send(frame).is_err() {
                return; // the tracker stopped
            }
            std::thread::sleep(Duration::from_secs_f64(1.0 / CAMERA_FPS));
        }
    });

    // lookback-plus, detector offered every frame (skip 0): it takes the newest one whenever it is free.
    let mut cfg = RunConfig::new(
        Mode::LookbackPlus,
        0,
        Clock::Real {
            fps: None,
            detector_ms: None,
        },
    );
    cfg.frame_rate = CAMERA_FPS;
    let out = run_real_from(rx, None, Box::new(OnnxSource(detector)), &cfg, |ev| {
        let ids: Vec<String> = ev.tracks.iter().map(|t| t.id.to_string()).collect();
        println!(
            "frame {:4}: {:2} tracks in {:5.1} ms  [{}]",
            ev.frame + 1,
            ev.tracks.len(),
            ev.latency_ms,
            ids.join(" ")
        );
        Ok(())
    })?;
    camera.join().expect("camera thread");

    let mut lat = out.latency_ms.clone();
    lat.sort_by(f64::total_cmp);
    let p99 = lat.get(lat.len().saturating_sub(1) * 99 / 100).copied();
    eprintln!(
        "{} frames, {} detector answers, latency mean {:.2} ms, p99 {:.2} ms",
        out.frames.len(),
        out.detector_frames.len(),
        lat.iter().sum::<f64>() / lat.len().max(1) as f64,
        p99.unwrap_or(0.0)
    );
    for e in &out.detector_errors {
        eprintln!("warning: detector: {e}");
    }
    Ok(())
}
