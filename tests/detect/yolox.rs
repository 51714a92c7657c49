//! YOLOX-Nano on `video/vtest_frames` against onnxruntime's reference detections
//! (`reference/yolox_vtest`, produced with the same preprocessing and decoding, see its README).

use crate::common;

use std::path::Path;

use kestrel::detect::{Arch, Detector, DetectorOptions, OnnxDetector};
use kestrel::{BBox, Detection};

/// Reference rows `frame,-1,x,y,w,h,score,...` (0-based continuous coordinates), grouped by frame.
fn read_reference(path: &Path) -> Vec<Vec<(BBox, f64)>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut frames: Vec<Vec<(BBox, f64)>> = vec![Vec::new(); 101];
    for line in text.lines().filter(|l| !l.trim().is_empty()) {
        let f: Vec<f64> = line.split(',').map(|v| v.trim().parse().unwrap()).collect();
        frames[f[0] as usize].push((BBox::from_tlwh(f[2], f[3], f[4], f[5]), f[6]));
    }
    frames
}

#[derive(Default, Debug)]
struct Match {
    reference: usize,
    matched: usize,
    kestrel: usize,
    kestrel_unmatched: usize,
    min_iou: f64,
    max_score_diff: f64,
}

/// Greedy one-to-one matching by IoU; a pair counts when IoU >= 0.99 and the scores differ by <= 0.002.
fn compare(refs: &[(BBox, f64)], dets: &[Detection], m: &mut Match) {
    m.reference += refs.len();
    m.kestrel += dets.len();
    let mut used = vec![false; dets.len()];
    for (rb, rs) in refs {
        let best = dets
            .iter()
            .enumerate()
            .filter(|(j, _)| !used[*j])
            .map(|(j, d)| (j, d.bbox.iou(rb, Default::default()), (d.score - rs).abs()))
            .max_by(|a, b| a.1.total_cmp(&b.1));
        if let Some((j, iou, ds)) = best
            && iou >= 0.99
            && ds <= 0.002
        {
            used[j] = true;
            m.matched += 1;
            m.min_iou = m.min_iou.min(iou);
            m.max_score_diff = m.max_score_diff.max(ds);
        }
    }
    m.kestrel_unmatched += used.iter().filter(|u| !**u).count();
}

fn detector(data: &Path) -> OnnxDetector {
    OnnxDetector::new(
        &data.join("models/yolox_nano.onnx"),
        Arch::Yolox,
        &DetectorOptions {
            classes: Some(vec![0]),
            conf: 0.3,
            nms: 0.45,
            ..DetectorOptions::default()
        },
    )
    .unwrap()
}

/// All 100 JPEG frames, decoded by kestrel's libjpeg-turbo-exact decoder: >= 99% of reference boxes matched,
/// <= 1% extra.
#[test]
fn yolox_nano_matches_onnxruntime_on_vtest_jpegs() {
    let Some(data) = common::data_dir() else {
        return;
    };
    let refs = read_reference(&data.join("reference/yolox_vtest/vtest_dets.txt"));
    let mut det = detector(&data);
    let mut m = Match {
        min_iou: 1.0,
        ..Default::default()
    };
    for (frame, want) in refs.iter().enumerate().skip(1) {
        let path = data.join(format!("video/vtest_frames/{frame:06}.jpg"));
        let img = kestrel::io::frames::load_rgb(&path).unwrap();
        let dets = det.detect(&img).unwrap();
        compare(want, &dets, &mut m);
    }
    eprintln!("jpeg (kestrel decoder): {m:?}");
    assert_eq!(m.reference, 599);
    assert!(m.matched as f64 >= 0.99 * m.reference as f64, "{m:?}");
    assert!(
        m.kestrel_unmatched as f64 <= 0.01 * m.kestrel as f64,
        "{m:?}"
    );
}

/// Frames 1-10 from OpenCV's own decoded pixels: with the decoder out of the way, preprocessing, inference
/// and decoding agree with onnxruntime almost exactly.
#[test]
fn yolox_nano_matches_onnxruntime_on_opencv_pixels() {
    let Some(data) = common::data_dir() else {
        return;
    };
    let refs = read_reference(&data.join("reference/yolox_vtest/vtest_dets.txt"));
    let mut det = detector(&data);
    let mut m = Match {
        min_iou: 1.0,
        ..Default::default()
    };
    let mut worst_coord: f64 = 0.0;
    for (frame, want) in refs.iter().enumerate().take(11).skip(1) {
        let path = data.join(format!("reference/yolox_vtest/frames_png/{frame:06}.png"));
        let img = kestrel::io::frames::load_rgb(&path).unwrap();
        let dets = det.detect(&img).unwrap();
        assert_eq!(dets.len(), want.len(), "frame {frame}");
        for (d, (rb, rs)) in dets.iter().zip(want) {
            for (a, b) in d.bbox.xyxy().iter().zip(rb.xyxy()) {
                worst_coord = worst_coord.max((a - b).abs());
            }
            assert!(
                (d.score - rs).abs() < 1e-4,
                "frame {frame}: {} vs {rs}",
                d.score
            );
        }
        compare(want, &dets, &mut m);
    }
    eprintln!("opencv pixels: {m:?}, largest coordinate difference {worst_coord:.5} px");
    assert_eq!(m.matched, m.reference);
    assert_eq!(m.kestrel_unmatched, 0);
    assert!(worst_coord < 0.01, "{worst_coord}");
}
