//! YOLOX-Nano person detections on the real MOT17 frames of `MOT17/mini` against the ground truth.

use crate::common;

use kestrel::BBox;
use kestrel::detect::{Arch, Detector, DetectorOptions, OnnxDetector};
use kestrel::eval::det::{DetEvalOptions, GtObject, Prediction, evaluate_detections};

#[test]
fn yolox_nano_person_recall_on_mot17_mini() {
    let Some(data) = common::data_dir() else {
        return;
    };
    let mut det = OnnxDetector::new(
        &data.join("models/yolox_nano.onnx"),
        Arch::Yolox,
        &DetectorOptions {
            classes: Some(vec![0]),
            ..DetectorOptions::default()
        },
    )
    .unwrap();
    let split = kestrel::io::layout::read_split(&data.join("MOT17/mini")).unwrap();
    assert_eq!(split.len(), 7);
    let (mut gt, mut preds) = (Vec::new(), Vec::new());
    let (mut gt_visible, mut image_id) = (Vec::new(), 0u64);
    let mut spot_check = None;
    for seq in &split {
        let rows = kestrel::io::mot::read_rows(&seq.gt_path()).unwrap();
        let images = kestrel::io::frames::list_images(&seq.image_dir()).unwrap();
        let mut per_seq = (0usize, 0usize);
        for (k, path) in images.iter().enumerate() {
            let frame = k as u32 + 1;
            image_id += 1;
            // MOTChallenge evaluates pedestrians (class 1) marked "consider" (conf 1); gt is 1-based.
            for r in rows
                .iter()
                .filter(|r| r.frame == frame && r.class == 1 && r.conf == 1.0)
            {
                let g = GtObject {
                    image: image_id,
                    class: 0,
                    bbox: r.bbox.translated(-1.0, -1.0),
                };
                gt.push(g);
                if r.visibility >= 0.5 {
                    gt_visible.push(g);
                }
                per_seq.0 += 1;
            }
            let image = kestrel::io::frames::load_rgb(path).unwrap();
            for d in det.detect(&image).unwrap() {
                if seq.name == "MOT17-09-FRCNN" && frame == 1 {
                    let iou = d
                        .bbox
                        .iou(&BBox::new(1717.0, 397.0, 1871.0, 727.0), Default::default());
                    spot_check = spot_check.max(Some((iou * 1e6) as i64));
                    if iou > 0.5 {
                        eprintln!(
                            "MOT17-09 frame 1: {:?} score {:.4}, IoU {iou:.4} with the MANIFEST box",
                            d.bbox, d.score
                        );
                    }
                }
                preds.push(Prediction {
                    image: image_id,
                    class: 0,
                    bbox: d.bbox,
                    score: d.score,
                });
                per_seq.1 += 1;
            }
        }
        eprintln!(
            "{}: {} frames, {} gt pedestrians, {} detections",
            seq.name,
            images.len(),
            per_seq.0,
            per_seq.1
        );
    }
    let opts = DetEvalOptions {
        score_threshold: 0.3,
        iou_threshold: 0.5,
    };
    let all = evaluate_detections(&gt, &preds, &opts);
    let visible = evaluate_detections(&gt_visible, &preds, &opts);
    eprintln!(
        "person recall @IoU 0.5: {:.4} of {} gt ({} TP), precision {:.4}, AP50 {:.4}; \
         visibility >= 0.5: recall {:.4} of {}",
        all.counts.recall,
        gt.len(),
        all.counts.tp,
        all.counts.precision,
        all.map50,
        visible.counts.recall,
        gt_visible.len()
    );
    // MANIFEST section 4: MOT17-09 frame 1 has a person box at (1717,397)-(1871,727). That check resized
    // with an antialiasing filter (Pillow's bilinear gives exactly that box, score 0.764); YOLOX and the
    // vtest reference use cv2.resize INTER_LINEAR, which aliases on this 4.6x downscale and gives
    // (1728.9,404.7)-(1868.9,727.4), score 0.743: the same person, IoU 0.887.
    let best = spot_check.unwrap_or(0) as f64 / 1e6;
    assert!(
        best > 0.85,
        "MOT17-09 frame 1 spot-check box: best IoU {best}"
    );
    // YOLOX-Nano at 416x416 misses many of the small, distant pedestrians of the 1080p sequences (measured:
    // recall 0.308 of all 814 evaluated pedestrians, 0.431 of the 534 at least half visible, precision
    // 0.812); these bounds catch a regression.
    assert!(all.counts.recall > 0.29, "{}", all.counts.recall);
    assert!(visible.counts.recall > 0.41, "{}", visible.counts.recall);
    assert!(all.counts.precision > 0.79, "{}", all.counts.precision);
}
