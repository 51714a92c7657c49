//! `kestrel track --ttc` end to end: the issue's unit case (a box growing 10 % per frame at 10 fps has a
//! TTC of 1 s) in the JSON Lines, the `ttc_s` column of the result rows, the warning label of the rendered
//! frames, the column of a KITTI run against the library's offline estimate, and kestrel's own readers
//! refusing files with the column.
use crate::common;

use kestrel::BBox;
use kestrel::io::jsonl::read_jsonl;
use kestrel::ttc::{TtcParams, ttc_series};
use kestrel::viz::draw::WARNING;
use std::collections::BTreeMap;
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

fn ok(out: &Output) {
    assert!(
        out.status.success(),
        "kestrel failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

const FRAMES: u32 = 8;
const W: u32 = 320;
const H: u32 = 240;

/// The approaching box of frame `k` (1-based): centred at (80, 120), its height 40 x 1.1^(k-1).
fn approaching(k: u32) -> BBox {
    centred(80.0, 40.0 * 1.1f64.powi(k as i32 - 1))
}

/// The receding box: centred at (240, 120), height 120 / 1.1^(k-1).
fn receding(k: u32) -> BBox {
    centred(240.0, 120.0 / 1.1f64.powi(k as i32 - 1))
}

fn centred(cx: f64, h: f64) -> BBox {
    BBox::new(cx - h / 4.0, 120.0 - h / 2.0, cx + h / 4.0, 120.0 + h / 2.0)
}

/// Grey frames and a detection file of the two boxes (MOTChallenge rows, 6 decimals).
fn clip(dir: &Path) -> (std::path::PathBuf, std::path::PathBuf) {
    let frames = dir.join("frames");
    std::fs::create_dir_all(&frames).unwrap();
    let mut det = String::new();
    for k in 1..=FRAMES {
        image::RgbImage::from_pixel(W, H, image::Rgb([70, 70, 70]))
            .save(frames.join(format!("{k:06}.png")))
            .unwrap();
        for b in [approaching(k), receding(k)] {
            let [l, t, w, h] = b.tlwh();
            det.push_str(&format!(
                "{k},-1,{l:.6},{t:.6},{w:.6},{h:.6},0.9,-1,-1,-1\n"
            ));
        }
    }
    let det_path = dir.join("det.txt");
    std::fs::write(&det_path, det).unwrap();
    (frames, det_path)
}

/// Pixels of exactly the warning colour in `[x0, x1) x [y0, y1)`.
fn warning_pixels(img: &image::RgbImage, x0: u32, y0: u32, x1: u32, y1: u32) -> usize {
    let mut n = 0;
    for y in y0..y1.min(img.height()) {
        for x in x0..x1.min(img.width()) {
            n += usize::from(*img.get_pixel(x, y) == WARNING);
        }
    }
    n
}

#[test]
fn ten_percent_per_frame_at_10_fps_is_one_second_end_to_end() {
    let dir = common::temp_dir("trackers_ttc_cli_clip");
    let (frames, det) = clip(&dir);
    let (jsonl, res, video) = (
        dir.join("out.jsonl"),
        dir.join("res.txt"),
        dir.join("out.mp4"),
    );
    let out = kestrel(&[
        "track",
        "--tracker",
        "centertrack",
        "--dets",
        s(&det),
        "--frames",
        s(&frames),
        "--frame-rate",
        "10",
        "--ttc",
        "--jsonl",
        s(&jsonl),
        "--out",
        s(&res),
        "--render",
        s(&video),
        "--ffmpeg",
        s(&dir.join("no-such-ffmpeg")),
    ]);
    ok(&out);

    // JSON Lines: no estimate in frame 1; then n = 1.1, TTC = 0.1 s / 0.1 = 1.0 s for the approaching box,
    // n = 1 / 1.1 = 0.91 and TTC = 0.1 / (1 / 1.1 - 1) = -1.1 s for the receding one (2 decimals).
    let recs = read_jsonl(&jsonl).unwrap();
    assert_eq!(recs.len(), FRAMES as usize);
    for rec in &recs {
        let ttc = rec.ttc.as_ref().expect("ttc fields on every track");
        assert_eq!(rec.tracks.len(), 2, "frame {}", rec.frame);
        for (t, x) in rec.tracks.iter().zip(ttc) {
            let near = t.bbox.center().0 < 160.0;
            let want = match (rec.frame, near) {
                (1, _) => (None, None),
                (_, true) => (Some(1.0), Some(1.1)),
                (_, false) => (Some(-1.1), Some(0.91)),
            };
            assert_eq!(
                (x.ttc_s, x.ratio),
                want,
                "frame {} track {}",
                rec.frame,
                t.id
            );
        }
    }
    let text = std::fs::read_to_string(&jsonl).unwrap();
    assert!(
        text.lines()
            .next()
            .unwrap()
            .contains(r#""time_since_update":0,"ttc_s":null,"ratio":null}"#),
        "{text}"
    );

    // The result rows: an 11th column, ttc_s with --decimals, `nan` without an estimate.
    let rows = std::fs::read_to_string(&res).unwrap();
    let mut seen = 0;
    for line in rows.lines() {
        let f: Vec<&str> = line.split(',').collect();
        assert_eq!(f.len(), 11, "{line}");
        let frame: u32 = f[0].parse().unwrap();
        let left: f64 = f[2].parse().unwrap();
        let want = match (frame, left < 160.0) {
            (1, _) => "nan",
            (_, true) => "1.00",
            (_, false) => "-1.10",
        };
        assert_eq!(f[10], want, "{line}");
        seen += 1;
    }
    assert_eq!(seen, 2 * FRAMES);

    // The rendered frames (PNG: no ffmpeg): a warning label under the approaching box from frame 2 on,
    // none under the receding one (its TTC is negative), none in frame 1 (no estimate yet).
    let png = |k: u32| {
        image::open(dir.join("out_frames").join(format!("{k:06}.png")))
            .unwrap_or_else(|e| panic!("frame {k}: {e}"))
            .to_rgb8()
    };
    let below = |img: &image::RgbImage, b: BBox| {
        let (x0, y0) = (b.x1.round().max(0.0) as u32, b.y2.round() as u32);
        warning_pixels(img, x0, y0, x0 + 80, y0 + 30)
    };
    let first = png(1);
    assert_eq!(warning_pixels(&first, 0, 0, W, H), 0);
    for k in 2..=FRAMES {
        let img = png(k);
        let (a, r) = (below(&img, approaching(k)), below(&img, receding(k)));
        assert!(
            a > 50,
            "frame {k}: {a} warning pixels under the approaching box"
        );
        assert_eq!(r, 0, "frame {k}: warning pixels under the receding box");
        // Nothing else in the frame is the warning colour.
        assert_eq!(warning_pixels(&img, 0, 0, W, H), a, "frame {k}");
    }

    // A threshold below 1 s: no label at all.
    let video2 = dir.join("strict.mp4");
    ok(&kestrel(&[
        "track",
        "--tracker",
        "centertrack",
        "--dets",
        s(&det),
        "--frames",
        s(&frames),
        "--frame-rate",
        "10",
        "--ttc",
        "--ttc-warn",
        "0.9",
        "--out",
        s(&dir.join("strict.txt")),
        "--render",
        s(&video2),
        "--ffmpeg",
        s(&dir.join("no-such-ffmpeg")),
    ]));
    let img = image::open(dir.join("strict_frames/000005.png"))
        .unwrap()
        .to_rgb8();
    assert_eq!(warning_pixels(&img, 0, 0, W, H), 0);

    // The same detections tracked from the file alone (--dets --seqinfo): the same column.
    let info = dir.join("seqinfo.ini");
    std::fs::write(
        &info,
        format!(
            "[Sequence]\nname=clip\nimDir=img1\nframeRate=10\nseqLength={FRAMES}\nimWidth={W}\n\
             imHeight={H}\nimExt=.png\n"
        ),
    )
    .unwrap();
    let res2 = dir.join("res2.txt");
    ok(&kestrel(&[
        "track",
        "--tracker",
        "centertrack",
        "--dets",
        s(&det),
        "--seqinfo",
        s(&info),
        "--out",
        s(&res2),
        "--ttc",
    ]));
    assert_eq!(std::fs::read_to_string(&res2).unwrap(), rows);

    // kestrel's own readers refuse the column, saying what it is.
    let refine_in = dir.join("refine_in");
    std::fs::create_dir_all(&refine_in).unwrap();
    std::fs::copy(&res, refine_in.join("clip.txt")).unwrap();
    let out = kestrel(&[
        "refine",
        "--in",
        s(&refine_in),
        "--out",
        s(&dir.join("refined")),
        "--interpolate",
        "5",
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("clip.txt:1: expected 6 to 10 fields")
            && err.contains("found 11 (an 11th column is the ttc_s of `kestrel track --ttc`"),
        "{err}"
    );
    assert!(!dir.join("refined/clip.txt").exists());

    // Without a frame rate there are no seconds.
    let out = kestrel(&[
        "track",
        "--tracker",
        "centertrack",
        "--dets",
        s(&det),
        "--out",
        s(&dir.join("res3.txt")),
        "--ttc",
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--ttc gives seconds and needs the frame rate"),
        "{err}"
    );
    assert!(!dir.join("res3.txt").exists());
}

/// KITTI sequence 0001 (447 frames), centertrack on PointRCNN's cars: the 19th column is, row for row, the
/// library's offline `ttc_series` over each track's rows as written (`--decimals 6`, so the boxes read
/// back are the ones estimated on up to 1e-6 px); `kestrel eval` and `kestrel refine` refuse the files.
#[test]
fn kitti_ttc_column_equals_the_offline_estimate() {
    let Some(kitti) = common::data("KITTI/tracking") else {
        return;
    };
    let dir = common::temp_dir("trackers_ttc_cli_kitti");
    let seqmap = dir.join("seqmap");
    std::fs::write(&seqmap, "0001 empty 000000 000447\n").unwrap();
    let res = dir.join("res");
    ok(&kestrel(&[
        "track",
        "--tracker",
        "centertrack",
        "--kitti-dets",
        s(&kitti.join("detections/pointrcnn_Car_val")),
        "--seqmap",
        s(&seqmap),
        "--out-dir",
        s(&res),
        "--decimals",
        "6",
        "--ttc",
        "--ttc-window",
        "4",
    ]));
    let text = std::fs::read_to_string(res.join("0001.txt")).unwrap();
    let mut tracks: BTreeMap<i64, Vec<(u32, BBox)>> = BTreeMap::new();
    let mut column: BTreeMap<(i64, u32), f64> = BTreeMap::new();
    for line in text.lines() {
        let f: Vec<&str> = line.split(' ').collect();
        assert_eq!(f.len(), 19, "{line}");
        let (frame, id): (u32, i64) = (f[0].parse().unwrap(), f[1].parse().unwrap());
        let n = |i: usize| f[i].parse::<f64>().unwrap();
        tracks
            .entry(id)
            .or_default()
            .push((frame, BBox::new(n(6), n(7), n(8), n(9))));
        column.insert((id, frame), n(18));
    }
    let params = TtcParams {
        window: 4,
        ..Default::default()
    };
    let (mut estimates, mut none) = (0, 0);
    for (id, history) in &tracks {
        let series: BTreeMap<u32, f64> = ttc_series(history, &params)
            .iter()
            .map(|e| (e.frame, e.ttc))
            .collect();
        for (frame, _) in history {
            let got = column[&(*id, *frame)];
            match series.get(frame) {
                None => {
                    assert!(got.is_nan(), "track {id} frame {frame}: {got}");
                    none += 1;
                }
                Some(&want) => {
                    let close = got == want
                        || (got - want).abs() <= 1e-3 * want.abs()
                        || (1.0 / got - 1.0 / want).abs() < 1e-6;
                    assert!(close, "track {id} frame {frame}: {got} vs {want}");
                    estimates += 1;
                }
            }
        }
    }
    // Every track's first row has no estimate; most rows have one.
    assert_eq!(none, tracks.len());
    assert!(estimates > 1000, "{estimates} estimates");

    let out = kestrel(&[
        "eval",
        "--benchmark",
        "KITTI",
        "--gt",
        s(&kitti.join("training")),
        "--results",
        s(&res),
        "--seqmap",
        s(&seqmap),
        "--quiet",
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("0001.txt:1: expected 17 fields")
            && err.contains("found 19 (a 19th column is the ttc_s of `kestrel track --ttc`"),
        "{err}"
    );
    let out = kestrel(&[
        "refine",
        "--in",
        s(&res),
        "--out",
        s(&dir.join("refined")),
        "--min-len",
        "3",
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("found 19 (a 19th column"), "{err}");
}
