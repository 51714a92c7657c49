//! The optional onnxruntime backend (`--features ort`) against the onnxruntime reference outputs.
//!
//! Needs `ORT_DYLIB_PATH` (the `libonnxruntime.so` of the PyPI wheel, as `.ci/run` sets it); skipped without
//! it unless `KESTREL_REQUIRE_DATA=1`.
#![cfg(feature = "ort")]

use crate::common;

use kestrel::BBox;
use kestrel::detect::reid::{EmbedderOptions, OnnxEmbedder, cosine};
use kestrel::detect::{Arch, Backend, Detector, DetectorOptions, OnnxDetector};

fn ort_available() -> bool {
    match std::env::var_os("ORT_DYLIB_PATH") {
        Some(p) if std::path::Path::new(&p).is_file() => true,
        _ => {
            common::skip(
                "ORT_DYLIB_PATH does not name libonnxruntime.so (pip install onnxruntime)",
            );
            false
        }
    }
}

fn reference(data: &std::path::Path) -> Vec<Vec<f64>> {
    std::fs::read_to_string(data.join("reference/yolox_vtest/vtest_dets.txt"))
        .unwrap()
        .lines()
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect()
}

#[test]
fn ort_yolox_matches_reference() {
    let Some(data) = common::data_dir() else {
        return;
    };
    if !ort_available() {
        return;
    }
    let refs = reference(&data);
    let mut det = OnnxDetector::new(
        &data.join("models/yolox_nano.onnx"),
        Arch::Yolox,
        &DetectorOptions {
            backend: Backend::Ort,
            classes: Some(vec![0]),
            ..DetectorOptions::default()
        },
    )
    .unwrap();
    assert_eq!(det.backend_name(), "ort");
    let (mut n, mut worst_score, mut worst_coord) = (0usize, 0f64, 0f64);
    for frame in 1..=100u32 {
        let img =
            kestrel::io::frames::load_rgb(&data.join(format!("video/vtest_frames/{frame:06}.jpg")))
                .unwrap();
        let dets = det.detect(&img).unwrap();
        let want: Vec<&Vec<f64>> = refs.iter().filter(|r| r[0] as u32 == frame).collect();
        assert_eq!(dets.len(), want.len(), "frame {frame}");
        for (d, r) in dets.iter().zip(want) {
            let b = BBox::from_tlwh(r[2], r[3], r[4], r[5]);
            for (x, y) in d.bbox.xyxy().iter().zip(b.xyxy()) {
                worst_coord = worst_coord.max((x - y).abs());
            }
            worst_score = worst_score.max((d.score - r[6]).abs());
            n += 1;
        }
    }
    eprintln!(
        "ort: {n} boxes, largest score difference {worst_score:.2e}, coordinate {worst_coord:.2e} px"
    );
    assert_eq!(n, 599);
    // The reference prints 4 decimals for boxes and 6 for scores.
    assert!(worst_score <= 1e-6 + 1e-9, "{worst_score}");
    assert!(worst_coord < 1e-3, "{worst_coord}");
}

#[test]
fn ort_osnet_matches_reference() {
    let Some(data) = common::data_dir() else {
        return;
    };
    if !ort_available() {
        return;
    }
    let dets = reference(&data);
    let emb_ref: Vec<Vec<f32>> =
        std::fs::read_to_string(data.join("reference/osnet_vtest/embeddings.csv"))
            .unwrap()
            .lines()
            .skip(1)
            .map(|l| l.split(',').skip(2).map(|v| v.parse().unwrap()).collect())
            .collect();
    let mut emb = OnnxEmbedder::new(
        &data.join("models/osnet_x0_25_msmt17.onnx"),
        &EmbedderOptions {
            backend: Backend::Ort,
            ..EmbedderOptions::default()
        },
    )
    .unwrap();
    let mut worst = 1f64;
    let mut raw = Vec::new();
    for frame in 1..=10u32 {
        let img =
            kestrel::io::frames::load_rgb(&data.join(format!("video/vtest_frames/{frame:06}.jpg")))
                .unwrap();
        let idx: Vec<usize> = (0..dets.len())
            .filter(|&i| dets[i][0] as u32 == frame)
            .collect();
        let boxes: Vec<BBox> = idx
            .iter()
            .map(|&i| BBox::from_tlwh(dets[i][2], dets[i][3], dets[i][4], dets[i][5]))
            .collect();
        let dim = emb.embed_raw(&img, &boxes, &mut raw).unwrap();
        for (k, &i) in idx.iter().enumerate() {
            worst = worst.min(cosine(&raw[k * dim..(k + 1) * dim], &emb_ref[i]));
        }
    }
    eprintln!("ort OSNet: min cosine {worst:.9}");
    assert!(worst >= 0.9999, "{worst}");
}
