//! Global motion on real frames: warp by a known affine / homography, recover it with corners + LK + RANSAC,
//! and require the image-corner reprojection error of the estimate to be under 0.1 px.

use crate::common;

use kestrel::flow::*;
use std::path::Path;

fn load(path: &Path) -> GrayImage {
    let mut g = GrayImage::new();
    load_frame(path, &mut g).unwrap();
    g
}

/// Corner error of the transform recovered from `img` -> warp(img, truth).
fn recover(img: &GrayImage, truth: &Transform, model: MotionModel) -> (f64, usize, usize) {
    let mut warped = GrayImage::new();
    warp_gray(img, truth, &mut warped);
    let (mut p0, mut p1) = (Pyramid::new(), Pyramid::new());
    p0.build(img, 3);
    p1.build(&warped, 3);
    let mut corners = Vec::new();
    let cp = CornerParams {
        max_corners: 2000,
        min_distance: 5.0,
        ..CornerParams::default()
    };
    // Stay clear of the edges, where the warped frame shows the black fill around the moved image.
    let m = 20.0;
    let roi = kestrel::BBox::new(
        m,
        m,
        img.width as f64 - 1.0 - m,
        img.height as f64 - 1.0 - m,
    );
    good_features_to_track(
        img,
        &cp,
        Some(roi),
        &mut CornerWorkspace::default(),
        &mut corners,
    );
    let mut res = Vec::new();
    let lk = LkParams {
        // Sub-pixel accuracy matters more than speed here: finer termination, tighter consistency.
        epsilon: 0.001,
        max_iters: 50,
        fb_threshold: Some(0.2),
        ..LkParams::default()
    };
    track_points(
        &p0,
        &p1,
        &corners,
        &lk,
        &mut LkWorkspace::default(),
        &mut res,
    );
    let (src, dst): (Vec<Point2>, Vec<Point2>) = corners
        .iter()
        .zip(&res)
        .filter(|(_, r)| r.found)
        .map(|(c, r)| (*c, r.point))
        .unzip();
    let ransac = RansacParams {
        threshold: 0.5,
        ..RansacParams::default()
    };
    let (est, inl) = estimate_motion(&src, &dst, model, &ransac).expect("an estimate");
    let n_in = inl.iter().filter(|&&b| b).count();
    (
        est.corner_error(truth, img.width as f64, img.height as f64),
        n_in,
        src.len(),
    )
}

fn truths(w: f64, h: f64) -> Vec<(&'static str, MotionModel, Transform)> {
    // Rotation 2 degrees and scale 1.02 about the image centre, a little shear, a shift.
    let (c, s) = (
        2f64.to_radians().cos() * 1.02,
        2f64.to_radians().sin() * 1.02,
    );
    let (cx, cy) = (w / 2.0, h / 2.0);
    let affine = Transform::affine([
        [c, -s + 0.01, cx - c * cx + (s - 0.01) * cy + 4.3],
        [s, c, cy - s * cx - c * cy - 2.7],
    ]);
    // A mild perspective change (a camera tilting), composed with a shift.
    let persp = Transform {
        m: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [3e-5, -2e-5, 1.0]],
    };
    let homography = Transform::translation(3.1, 1.7)
        .compose(&persp.compose(&Transform::affine([[0.99, 0.01, 0.0], [-0.01, 1.0, 0.0]])));
    vec![
        ("affine", MotionModel::Affine, affine),
        ("homography", MotionModel::Homography, homography),
    ]
}

#[test]
fn recovers_known_warps_of_real_frames() {
    let Some(data) = common::data_dir() else {
        return;
    };
    let files = [
        "optical_flow/basketball1.png",
        "optical_flow/rubberwhale1.png",
        "video/vtest_frames/000001.jpg",
        "video/vtest_frames/000050.jpg",
    ];
    for f in files {
        let path = data.join(f);
        if !path.exists() {
            common::skip(&format!("{} is missing", path.display()));
            return;
        }
        let img = load(&path);
        for (name, model, truth) in truths(img.width as f64, img.height as f64) {
            let (err, inliers, n) = recover(&img, &truth, model);
            eprintln!("{f} {name}: corner reprojection error {err:.4} px ({inliers}/{n} inliers)");
            assert!(err < 0.1, "{f} {name}: corner error {err} px");
        }
    }
}

#[test]
fn camera_motion_helper_on_a_shifted_frame() {
    let Some(path) = common::data("video/vtest_frames/000001.jpg") else {
        return;
    };
    let img = load(&path);
    let truth = Transform::affine([[1.0, 0.0, 2.5], [0.0, 1.0, -1.25]]);
    let mut warped = GrayImage::new();
    warp_gray(&img, &truth, &mut warped);
    let (mut p0, mut p1) = (Pyramid::new(), Pyramid::new());
    p0.build(&img, 3);
    p1.build(&warped, 3);
    let mut ws = CmcWorkspace::default();
    let people = [kestrel::BBox::new(300.0, 200.0, 360.0, 350.0)];
    let t = estimate_camera_motion(&p0, &p1, &people, &CmcParams::default(), &mut ws).unwrap();
    let err = t.corner_error(&truth, img.width as f64, img.height as f64);
    eprintln!("camera motion (similarity, 1000 corners): corner error {err:.4} px");
    assert!(err < 0.1, "{err}");
    // No corner was taken inside the excluded box.
    assert!(
        ws.src
            .iter()
            .all(|p| !(p.x >= 300.0 && p.x < 360.0 && p.y >= 200.0 && p.y < 350.0))
    );
    // The compensation moves a box by the camera motion.
    let b = warp_box(&t, &kestrel::BBox::new(10.0, 10.0, 50.0, 90.0));
    assert!(
        (b.x1 - 12.5).abs() < 0.05 && (b.y1 - 8.75).abs() < 0.05,
        "{b:?}"
    );
}
