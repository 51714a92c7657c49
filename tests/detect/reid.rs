//! OSNet x0.25 embeddings of the YOLOX boxes on vtest frames 1-10 against onnxruntime's
//! (`reference/osnet_vtest`, exact crop and resize rules in its README).

use crate::common;

use kestrel::BBox;
use kestrel::detect::Embedder;
use kestrel::detect::reid::{EmbedderOptions, OnnxEmbedder, cosine, crop_bounds};

fn csv_rows(path: &std::path::Path, header: bool) -> Vec<Vec<f64>> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .skip(header as usize)
        .filter(|l| !l.trim().is_empty())
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect()
}

#[test]
fn osnet_embeddings_match_onnxruntime() {
    let Some(data) = common::data_dir() else {
        return;
    };
    let dets = csv_rows(&data.join("reference/yolox_vtest/vtest_dets.txt"), false);
    let reference = csv_rows(&data.join("reference/osnet_vtest/embeddings.csv"), true);
    let reference_l2 = csv_rows(&data.join("reference/osnet_vtest/embeddings_l2.csv"), true);
    let crops: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(data.join("reference/osnet_vtest/crops.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(reference.len(), 41);
    let mut emb = OnnxEmbedder::new(
        &data.join("models/osnet_x0_25_msmt17.onnx"),
        &EmbedderOptions::default(),
    )
    .unwrap();
    let (mut worst_cos, mut worst_cos_l2, mut worst_rel) = (1.0f64, 1.0f64, 0.0f64);
    let mut checked = 0;
    for frame in 1..=10u32 {
        let image =
            kestrel::io::frames::load_rgb(&data.join(format!("video/vtest_frames/{frame:06}.jpg")))
                .unwrap();
        // The reference boxes are 0-based continuous; every box of the frame in one batch.
        let idx: Vec<usize> = (0..dets.len())
            .filter(|&i| dets[i][0] as u32 == frame)
            .collect();
        let boxes: Vec<BBox> = idx
            .iter()
            .map(|&i| BBox::from_tlwh(dets[i][2], dets[i][3], dets[i][4], dets[i][5]))
            .collect();
        for (&i, b) in idx.iter().zip(&boxes) {
            let want = &crops["crops"][i]["crop_x1y1x2y2"];
            let got = crop_bounds(b, image.width(), image.height());
            assert_eq!(
                [got.0, got.1, got.2, got.3].map(u64::from).to_vec(),
                want.as_array()
                    .unwrap()
                    .iter()
                    .map(|v| v.as_u64().unwrap())
                    .collect::<Vec<_>>(),
                "crop of det {i}"
            );
        }
        let mut raw = Vec::new();
        let dim = emb.embed_raw(&image, &boxes, &mut raw).unwrap();
        assert_eq!(dim, 512);
        let normalised = emb.embed(&image, &boxes).unwrap();
        for (k, &i) in idx.iter().enumerate() {
            let r = &reference[i];
            assert_eq!((r[0] as u32, r[1] as usize), (frame, i));
            let want: Vec<f32> = r[2..].iter().map(|&v| v as f32).collect();
            let got = &raw[k * dim..(k + 1) * dim];
            worst_cos = worst_cos.min(cosine(got, &want));
            let scale = want.iter().fold(0f32, |m, v| m.max(v.abs())) as f64;
            for (a, b) in got.iter().zip(&want) {
                worst_rel = worst_rel.max((a - b).abs() as f64 / scale);
            }
            let want_l2: Vec<f32> = reference_l2[i][2..].iter().map(|&v| v as f32).collect();
            let dot: f64 = normalised[k]
                .iter()
                .zip(&want_l2)
                .map(|(a, b)| *a as f64 * *b as f64)
                .sum();
            worst_cos_l2 = worst_cos_l2.min(dot);
            let norm: f64 = normalised[k]
                .iter()
                .map(|v| (*v as f64).powi(2))
                .sum::<f64>()
                .sqrt();
            assert!((norm - 1.0).abs() < 1e-6);
            checked += 1;
        }
    }
    eprintln!(
        "{checked} embeddings: min cosine {worst_cos:.9} (raw), {worst_cos_l2:.9} (L2 rows); \
         largest difference {worst_rel:.2e} of the largest component"
    );
    assert_eq!(checked, 41);
    // With bit-exact crops only the runtimes differ (the README measured 4.3e-8 between ORT settings).
    assert!(worst_cos >= 0.9999, "{worst_cos}");
    assert!(worst_cos_l2 >= 0.999, "{worst_cos_l2}");
}
