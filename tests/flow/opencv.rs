//! kestrel's corners and Lucas-Kanade against OpenCV 5.1's own output on 10 real frame pairs
//! (`reference/opencv_lk/`: the exact grayscale PNGs OpenCV saw, its corners, tracked points, status, error).

use crate::common;

use kestrel::flow::*;
use std::path::Path;

struct RefRow {
    x: f32,
    y: f32,
    x2: f32,
    y2: f32,
    status: bool,
    err: f32,
}

fn read_ref(path: &Path) -> Vec<RefRow> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next().unwrap().trim(), "x,y,x2,y2,status,err");
    lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let f: Vec<f64> = l.split(',').map(|v| v.trim().parse().unwrap()).collect();
            RefRow {
                x: f[0] as f32,
                y: f[1] as f32,
                x2: f[2] as f32,
                y2: f[3] as f32,
                status: f[4] != 0.0,
                err: f[5] as f32,
            }
        })
        .collect()
}

fn load(path: &Path) -> GrayImage {
    GrayImage::from_image(&kestrel::io::frames::load_gray(path).unwrap())
}

fn quantile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

#[test]
fn lk_matches_opencv_on_vtest_pairs() {
    let Some(dir) = common::data("reference/opencv_lk") else {
        return;
    };
    let params = LkParams::default();
    let (mut p0, mut p1) = (Pyramid::new(), Pyramid::new());
    let mut ws = LkWorkspace::default();
    let mut out = Vec::new();
    let mut diffs = Vec::new();
    let mut err_diffs = Vec::new();
    let (mut agree, mut total) = (0usize, 0usize);
    for pair in 1..=10 {
        let rows = read_ref(&dir.join(format!("pair_{pair:03}.csv")));
        p0.build(&load(&dir.join(format!("frames/{pair:06}.png"))), 3);
        p1.build(&load(&dir.join(format!("frames/{:06}.png", pair + 1))), 3);
        let pts: Vec<Point2> = rows.iter().map(|r| Point2::new(r.x, r.y)).collect();
        track_points(&p0, &p1, &pts, &params, &mut ws, &mut out);
        for (r, k) in rows.iter().zip(&out) {
            total += 1;
            if r.status == k.found {
                agree += 1;
            }
            if r.status && k.found {
                let d = ((r.x2 - k.point.x) as f64).hypot((r.y2 - k.point.y) as f64);
                diffs.push(d);
                err_diffs.push((r.err - k.err).abs() as f64);
            }
        }
    }
    let n = diffs.len();
    let within = diffs.iter().filter(|&&d| d <= 0.1).count() as f64 / n as f64;
    let median = quantile(&mut diffs, 0.5);
    let max = diffs[n - 1];
    let status = agree as f64 / total as f64;
    let err_med = quantile(&mut err_diffs, 0.5);
    eprintln!(
        "LK vs OpenCV: {n} points found by both, median endpoint difference {median:.2e} px, max {max:.2e} px, \
         {:.2}% within 0.1 px, status agreement {:.2}%, median |err difference| {err_med:.2e}",
        within * 100.0,
        status * 100.0
    );
    // As measured: every status agrees, most points are bit-identical, the largest endpoint difference
    // (OpenCV's f32 window sums against kestrel's exact integers) is 0.0078 px.
    assert_eq!((agree, total, n), (5000, 5000, 5000));
    assert_eq!(median, 0.0, "median endpoint difference");
    assert!(max <= 0.0079, "largest endpoint difference {max}");
    assert!(err_med <= 2.5e-7, "median error difference {err_med}");
}

#[test]
fn corners_match_opencv_on_vtest_frames() {
    let Some(dir) = common::data("reference/opencv_lk") else {
        return;
    };
    let params = CornerParams::default();
    let mut ws = CornerWorkspace::default();
    let mut out = Vec::new();
    let (mut matched, mut total, mut exact) = (0usize, 0usize, 0usize);
    for pair in 1..=10 {
        let rows = read_ref(&dir.join(format!("pair_{pair:03}.csv")));
        let img = load(&dir.join(format!("frames/{pair:06}.png")));
        good_features_to_track(&img, &params, None, &mut ws, &mut out);
        assert_eq!(out.len(), rows.len(), "pair {pair}: corner count");
        for (i, r) in rows.iter().enumerate() {
            total += 1;
            if out
                .iter()
                .any(|c| ((c.x - r.x) as f64).hypot((c.y - r.y) as f64) <= 1.0)
            {
                matched += 1;
            }
            if out[i].x == r.x && out[i].y == r.y {
                exact += 1;
            }
        }
    }
    let frac = matched as f64 / total as f64;
    eprintln!(
        "corners vs OpenCV: {:.2}% of OpenCV's corners have a kestrel corner within 1 px; {:.2}% identical \
         in the same rank",
        frac * 100.0,
        exact as f64 * 100.0 / total as f64
    );
    // Every corner of OpenCV's, at the same rank and the same position.
    assert_eq!((matched, exact), (total, total), "of {total} corners");
}

#[test]
fn gray_conversion_vs_opencv_decoder() {
    // OpenCV read the JPEGs with IMREAD_GRAYSCALE, which is libjpeg's Y plane as decoded; kestrel decodes the
    // same libjpeg-turbo RGB (its frame loader) and converts it back with BT.601. The round trip through
    // RGB rounds, and clamps saturated colours: the agreement below is what it comes to, sample for sample.
    let Some(dir) = common::data("reference/opencv_lk") else {
        return;
    };
    let Some(jpgs) = common::data("video/vtest_frames") else {
        return;
    };
    let mut gray = GrayImage::new();
    let (mut same, mut within1, mut total, mut abs_sum, mut max) =
        (0usize, 0usize, 0usize, 0u64, 0u32);
    for k in 1..=11 {
        let rgb = kestrel::io::frames::load_rgb(&jpgs.join(format!("{k:06}.jpg"))).unwrap();
        rgb_to_gray(&rgb, &mut gray);
        let cv = load(&dir.join(format!("frames/{k:06}.png")));
        assert_eq!((gray.width, gray.height), (cv.width, cv.height));
        for (&a, &b) in gray.data.iter().zip(&cv.data) {
            let d = (a as i32 - b as i32).unsigned_abs();
            total += 1;
            same += (d == 0) as usize;
            within1 += (d <= 1) as usize;
            abs_sum += d as u64;
            max = max.max(d);
        }
    }
    let counts = (same, within1, total, abs_sum, max);
    let (same, within1) = (same as f64 / total as f64, within1 as f64 / total as f64);
    eprintln!(
        "rgb_to_gray(decoded JPEG) vs OpenCV IMREAD_GRAYSCALE: {:.2}% identical, {:.2}% within 1, mean \
         |diff| {:.3}",
        same * 100.0,
        within1 * 100.0,
        abs_sum as f64 / total as f64
    );
    // 4,649,252 of 4,866,048 samples identical, 4,762,200 within 1 level, |diff| summing to 466,885, at most
    // 19 (a saturated colour clamped in RGB).
    assert_eq!(counts, (4_649_252, 4_762_200, 4_866_048, 466_885, 19));
}
