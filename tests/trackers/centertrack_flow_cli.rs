//! CenterTrack's offset (c) through the CLI: `kestrel track --tracker centertrack --set offset=flow` on the
//! vtest frames and their YOLOX detections writes, row for row, what the library gives when
//! [`FlowOffsets`] is run on consecutive frames and passed to `update_with_offsets`; without frames the
//! run is refused. On vtest the pedestrians move little against their radius, so the flow changes no
//! identity there; a synthetic clip whose object jumps beyond its radius shows the CLI really uses it.
use crate::common;

use kestrel::flow::{GrayImage, Pyramid, load_frame};
use kestrel::io::mot::read_detections;
use kestrel::trackers::centertrack::{FlowOffsets, Offset};
use kestrel::trackers::{CenterTrack, CenterTrackParams};
use std::path::Path;
use std::process::{Command, Output};

fn kestrel(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_kestrel"))
        .args(args)
        .output()
        .expect("run kestrel")
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The rows as `kestrel track` writes them (frame, id, tlwh and score with 2 decimals), sorted.
fn line(frame: u32, id: u64, b: &kestrel::BBox, score: f64) -> String {
    let [l, t, w, h] = b.tlwh();
    format!("{frame},{id},{l:.2},{t:.2},{w:.2},{h:.2},{score:.2},-1,-1,-1")
}

#[test]
fn offset_flow_cli_equals_library_on_vtest() {
    let (Some(frames), Some(dets)) = (
        common::data("video/vtest_frames"),
        common::data("reference/yolox_vtest/vtest_dets.txt"),
    ) else {
        return;
    };
    let dir = common::temp_dir("trackers_centertrack_flow_cli");
    let out = dir.join("flow.txt");
    let run = kestrel(&[
        "track",
        "--tracker",
        "centertrack",
        "--set",
        "offset=flow",
        "--dets",
        s(&dets),
        "--frames",
        s(&frames),
        "--out",
        s(&out),
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let cli: Vec<String> = std::fs::read_to_string(&out)
        .unwrap()
        .lines()
        .map(str::to_owned)
        .collect();

    // The library: frame k's detections with the flow from frame k back to frame k - 1.
    let file = read_detections(&dets, &Default::default()).unwrap();
    let params = CenterTrackParams {
        offset: Offset::Flow,
        ..Default::default()
    };
    let mut tracker = CenterTrack::new(params);
    let mut flow = FlowOffsets::default();
    let (mut gray, mut prev, mut cur) = (GrayImage::default(), Pyramid::new(), Pyramid::new());
    let mut offsets = Vec::new();
    let mut lib = Vec::new();
    let (mut moved, mut boxes) = (0, 0);
    for k in 1..=100u32 {
        load_frame(&frames.join(format!("{k:06}.jpg")), &mut gray).unwrap();
        cur.build(&gray, flow.lk.max_level);
        let d = file.get(k);
        if k == 1 {
            offsets = vec![[0.0, 0.0]; d.len()];
        } else {
            flow.compute(&prev, &cur, d, &mut offsets);
        }
        moved += offsets.iter().filter(|o| **o != [0.0, 0.0]).count();
        boxes += d.len();
        for t in tracker.update_with_offsets(d, &offsets) {
            lib.push((k, t.id, line(k, t.id, &t.bbox, t.score)));
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    lib.sort_by_key(|r| (r.0, r.1));
    let lib: Vec<String> = lib.into_iter().map(|r| r.2).collect();
    assert_eq!(cli.len(), lib.len());
    for (i, (a, b)) in cli.iter().zip(&lib).enumerate() {
        assert_eq!(a, b, "row {}", i + 1);
    }
    // The flow did move the boxes: most of the 599 have points and a non-zero median motion.
    assert!(
        moved * 2 > boxes,
        "{moved} of {boxes} boxes got a flow offset"
    );

    // Without frames there is no flow: refused, nothing written.
    let none = dir.join("none.txt");
    let refused = kestrel(&[
        "track",
        "--tracker",
        "centertrack",
        "--set",
        "offset=flow",
        "--dets",
        s(&dets),
        "--out",
        s(&none),
    ]);
    assert!(!refused.status.success());
    let err = String::from_utf8_lossy(&refused.stderr);
    assert!(
        err.contains(
            "offset=flow computes CenterTrack's offsets on the frames: give them with --frames"
        ),
        "{err}"
    );
    assert!(!none.exists());
    if let Some(kitti) = common::data("KITTI/tracking") {
        let refused = kestrel(&[
            "track",
            "--tracker",
            "centertrack",
            "--set",
            "offset=flow",
            "--kitti-dets",
            s(&kitti.join("detections/pointrcnn_Car_val")),
            "--seqmap",
            s(&kitti.join("evaluate_tracking.seqmap.val")),
            "--out-dir",
            s(&dir.join("kitti")),
        ]);
        assert!(!refused.status.success());
        let err = String::from_utf8_lossy(&refused.stderr);
        assert!(err.contains("and --kitti-dets has none"), "{err}");
        assert!(!dir.join("kitti").exists());
    }
}

/// A textured 40 x 40 patch (the same in every frame) on flat grey at `(x, y)`, 640 x 360.
fn patch_frame(x: u32, y: u32) -> image::RgbImage {
    let mut img = image::RgbImage::from_pixel(640, 360, image::Rgb([90, 90, 90]));
    let mut state = 0x2545_f491_u32;
    for dy in 0..40 {
        for dx in 0..40 {
            state ^= state << 13;
            state ^= state >> 17;
            state ^= state << 5;
            let v = 30 + (state % 200) as u8;
            img.put_pixel(x + dx, y + dy, image::Rgb([v, v, v]));
        }
    }
    img
}

/// The object jumps 50 px right and 6 px down per frame: 50² + 6² = 2536 px² > 1600 px² (its box area), so
/// offset (a) starts a new identity every frame; `--set offset=flow` keeps identity 1 throughout.
#[test]
fn offset_flow_cli_keeps_a_jump_beyond_the_radius() {
    let dir = common::temp_dir("trackers_centertrack_flow_cli_jump");
    let frames = dir.join("frames");
    std::fs::create_dir_all(&frames).unwrap();
    let mut det = String::new();
    for k in 1..=4u32 {
        let (x, y) = (20 + 50 * (k - 1), 30 + 6 * (k - 1));
        patch_frame(x, y)
            .save(frames.join(format!("{k:06}.png")))
            .unwrap();
        det.push_str(&format!("{k},-1,{x},{y},40,40,0.9,-1,-1,-1\n"));
    }
    let dets = dir.join("det.txt");
    std::fs::write(&dets, det).unwrap();
    let ids = |offset: &str| -> Vec<String> {
        let out = dir.join(format!("{offset}.txt"));
        let run = kestrel(&[
            "track",
            "--tracker",
            "centertrack",
            "--set",
            &format!("offset={offset}"),
            "--dets",
            s(&dets),
            "--frames",
            s(&frames),
            "--jsonl",
            s(&dir.join(format!("{offset}.jsonl"))),
            "--out",
            s(&out),
        ]);
        assert!(
            run.status.success(),
            "{}",
            String::from_utf8_lossy(&run.stderr)
        );
        std::fs::read_to_string(&out)
            .unwrap()
            .lines()
            .map(|l| l.split(',').nth(1).unwrap().to_owned())
            .collect()
    };
    assert_eq!(ids("flow"), ["1", "1", "1", "1"]);
    assert_eq!(ids("none"), ["1", "2", "3", "4"]);
}
