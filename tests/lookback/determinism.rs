//! Determinism (issue 18, item 5): the virtual clock gives byte-identical output across runs and across
//! rayon pools of 1 and 2 threads (the sweep decodes frames and runs its modes in parallel): the sweep's
//! JSON through the library and through `kestrel lookback`, and `kestrel track --tracker lookback`'s
//! result file. Every mode, at skips where each one works differently.

use crate::common;

use kestrel::BBox;
use kestrel::lookback::{
    Clock, Mode, NcdThreshold, PreparedFrames, SimulatedDetector, SimulatedParams, SweepConfig,
    SweepGroundTruth, summaries_to_json, sweep_prepared,
};
use std::path::{Path, PathBuf};
use std::process::Command;

const W: u32 = 160;
const H: u32 = 120;
const N: usize = 40;

fn objects(k: usize) -> Vec<BBox> {
    vec![
        BBox::from_tlwh(15.0 + 2.0 * k as f64, 20.0, 26.0, 22.0),
        BBox::from_tlwh(120.0 - 1.5 * k as f64, 70.0, 24.0, 26.0),
    ]
}

fn frame_image(k: usize) -> image::RgbImage {
    let boxes = objects(k);
    image::RgbImage::from_fn(W, H, |x, y| {
        let (xf, yf) = (x as f64, y as f64);
        for (i, b) in boxes.iter().enumerate() {
            if xf >= b.x1 && xf < b.x2 && yf >= b.y1 && yf < b.y2 {
                let (u, v) = ((xf - b.x1) as u32 / 3, (yf - b.y1) as u32 / 3);
                let h = (u.wrapping_mul(2_654_435_761) ^ v.wrapping_mul(40_503) ^ i as u32) >> 7;
                let g = 60 + (h % 170) as u8;
                return image::Rgb([g, g, g]);
            }
        }
        image::Rgb([30, 30, 30])
    })
}

/// The frames, their ground truth (MOTChallenge) and a detection file (the ground truth with noise).
fn write_sequence(dir: &Path) -> Vec<PathBuf> {
    let img = dir.join("img1");
    std::fs::create_dir_all(&img).unwrap();
    let (mut gt, mut det) = (String::new(), String::new());
    let sim = SimulatedDetector::new(
        (0..N).map(objects).collect(),
        W as f64,
        H as f64,
        SimulatedParams::default(),
    )
    .unwrap();
    let mut paths = Vec::new();
    for k in 0..N {
        let p = img.join(format!("{:06}.png", k + 1));
        frame_image(k).save(&p).unwrap();
        paths.push(p);
        for (i, b) in objects(k).iter().enumerate() {
            let [x, y, w, h] = b.tlwh();
            gt += &format!("{},{},{x},{y},{w},{h},1,1,1\n", k + 1, i + 1);
        }
        for d in sim.frame(k) {
            let [x, y, w, h] = d.bbox.tlwh();
            det += &format!("{},-1,{x},{y},{w},{h},{}\n", k + 1, d.score);
        }
    }
    std::fs::write(dir.join("gt.txt"), gt).unwrap();
    std::fs::write(dir.join("det.txt"), det).unwrap();
    paths
}

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
}

#[test]
fn virtual_sweep_is_byte_identical_across_runs_and_thread_counts() {
    let dir = common::temp_dir("determinism-lookback-lib");
    let frames = write_sequence(&dir);
    let gt: Vec<BBox> = (0..N).map(|k| objects(k)[0]).collect();
    let cfg = SweepConfig {
        modes: vec![
            Mode::Lookback,
            Mode::LookbackPlus,
            Mode::MotionOff,
            Mode::RoiEveryFrame,
            Mode::FullFrameFlow,
            Mode::EveryFrame,
            Mode::InterpDelayed,
        ],
        skips: vec![0, 3],
        clock: Clock::Virtual {
            fps: 30.0,
            detector_ms: None,
        },
        params: Default::default(),
        frame_rate: 30.0,
        gt: SweepGroundTruth::Otb(gt),
        ncd: NcdThreshold::Calibrated,
    };
    let json = |threads: usize| {
        pool(threads).install(|| {
            let mut det = SimulatedDetector::new(
                (0..N).map(objects).collect(),
                W as f64,
                H as f64,
                SimulatedParams::default(),
            )
            .unwrap();
            let prepared = PreparedFrames::new(&frames, 3, &mut det).unwrap();
            let r = sweep_prepared(&prepared, &cfg, &|| {}).unwrap();
            serde_json::to_string(&summaries_to_json(&r)).unwrap()
        })
    };
    let one = json(1);
    assert!(one.contains("\"mode\":\"interp-delayed\""));
    assert_eq!(one, json(2), "1 vs 2 threads");
    assert_eq!(one, json(1), "two runs");
}

fn kestrel(args: &[&dyn AsRef<std::ffi::OsStr>], threads: &str) {
    let out = Command::new(env!("CARGO_BIN_EXE_kestrel"))
        .env("RAYON_NUM_THREADS", threads)
        .args(args.iter().map(|a| a.as_ref()))
        .output()
        .expect("running kestrel");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn cli_virtual_runs_are_byte_identical_across_runs_and_threads() {
    let dir = common::temp_dir("determinism-lookback-cli");
    write_sequence(&dir);
    let (img, det, gt) = (dir.join("img1"), dir.join("det.txt"), dir.join("gt.txt"));
    let read = |p: &Path| std::fs::read(p).unwrap();
    let modes = "lookback,lookback-plus,motion-off,roi-every-frame,full-frame-flow,every-frame,interp-delayed";
    let mut sweeps = Vec::new();
    let mut tracks = Vec::new();
    for (i, threads) in ["1", "2", "1"].iter().enumerate() {
        let json = dir.join(format!("sweep-{i}.json"));
        kestrel(
            &[
                &"lookback",
                &"--quiet",
                &"--frames",
                &img,
                &"--dets",
                &det,
                &"--gt",
                &gt,
                &"--gt-format",
                &"mot",
                &"--modes",
                &modes,
                &"--skips",
                &"0,2,5",
                &"--json",
                &json,
            ],
            threads,
        );
        sweeps.push(read(&json));
        for tracker in ["lookback", "lookback-plus"] {
            let res = dir.join(format!("{tracker}-{i}.txt"));
            kestrel(
                &[
                    &"track",
                    &"--tracker",
                    &tracker,
                    &"--frames",
                    &img,
                    &"--dets",
                    &det,
                    &"--out",
                    &res,
                ],
                threads,
            );
            tracks.push(read(&res));
        }
    }
    assert!(sweeps[0] == sweeps[1], "sweep JSON: 1 vs 2 threads");
    assert!(sweeps[0] == sweeps[2], "sweep JSON: two runs");
    assert!(tracks[0].len() > 500 && tracks[1].len() > 500);
    assert!(
        tracks[0] == tracks[2] && tracks[0] == tracks[4],
        "lookback results differ"
    );
    assert!(
        tracks[1] == tracks[3] && tracks[1] == tracks[5],
        "lookback-plus results differ"
    );
}
