//! `kestrel flow` end to end: points from a CSV or detected corners, followed through a folder of frames.

use crate::common;

use std::process::Command;

fn kestrel() -> Command {
    Command::new(env!("CARGO_BIN_EXE_kestrel"))
}

#[test]
fn flow_from_points_matches_opencv_first_step() {
    let Some(dir) = common::data("reference/opencv_lk") else {
        return;
    };
    let tmp = common::temp_dir("flow_cli_points");
    // OpenCV's corners of frame 1 as start points.
    let reference = std::fs::read_to_string(dir.join("pair_001.csv")).unwrap();
    let refs: Vec<Vec<f64>> = reference
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    let mut pts = String::from("x,y\n");
    for r in &refs {
        pts += &format!("{},{}\n", r[0], r[1]);
    }
    std::fs::write(tmp.join("pts.csv"), pts).unwrap();
    let out = tmp.join("tracks.csv");
    let st = kestrel()
        .args(["flow", "--frames"])
        .arg(dir.join("frames"))
        .arg("--points")
        .arg(tmp.join("pts.csv"))
        .arg("--out")
        .arg(&out)
        .status()
        .unwrap();
    assert!(st.success());
    let text = std::fs::read_to_string(&out).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("frame,point,x,y,status,err"));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    // 11 frames: one row per point for frames 2..=11.
    assert_eq!(rows.len(), refs.len() * 10);
    let mut worst: f64 = 0.0;
    for (r, o) in rows.iter().take(refs.len()).zip(&refs) {
        assert_eq!(r[0], 2.0);
        worst = worst.max((r[2] - o[2]).hypot(r[3] - o[3]));
    }
    assert!(
        worst < 0.05,
        "frame 2 differs from OpenCV by up to {worst} px"
    );
    assert_eq!(rows.last().unwrap()[0], 11.0);
}

#[test]
fn flow_from_corners_and_bad_input() {
    let Some(dir) = common::data("reference/opencv_lk/frames") else {
        return;
    };
    let tmp = common::temp_dir("flow_cli_corners");
    let out = tmp.join("c.csv");
    let st = kestrel()
        .args(["flow", "--corners", "25", "--frames"])
        .arg(&dir)
        .arg("--out")
        .arg(&out)
        .status()
        .unwrap();
    assert!(st.success());
    let text = std::fs::read_to_string(&out).unwrap();
    assert_eq!(text.lines().count(), 1 + 25 * 10);

    std::fs::write(tmp.join("bad.csv"), "x,y\n1,2\n3,oops\n").unwrap();
    let o = kestrel()
        .args(["flow", "--frames"])
        .arg(&dir)
        .arg("--points")
        .arg(tmp.join("bad.csv"))
        .arg("--out")
        .arg(tmp.join("never.csv"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    let msg = String::from_utf8_lossy(&o.stderr);
    assert!(msg.contains("bad.csv:3") && msg.contains("`y`"), "{msg}");
    assert!(!tmp.join("never.csv").exists());
}

#[test]
fn window_and_pyramid_sizes_are_bounded_before_any_allocation() {
    // These used to size buffers from the value given: 100000 px windows were killed for memory, and
    // 1e9 pyramid levels aborted on an 80 GB allocation.
    for (flag, value, needle) in [
        ("--win-size", "100000", "100000 is not in 3..=1001"),
        ("--win-size", "2", "2 is not in 3..=1001"),
        ("--max-level", "1000000000", "is not in 0..=16"),
        ("--epsilon", "nan", "expected a finite number"),
    ] {
        let o = kestrel()
            .args(["flow", "--frames", ".", "--corners", "5", "--out", "x.csv"])
            .args([flag, value])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{flag} {value}");
        assert!(err.contains(needle), "{flag} {value}: {err}");
    }
}

#[test]
fn bench_flow_refuses_frames_of_different_sizes_as_flow_does() {
    let dir = common::temp_dir("flow_cli_mixed");
    image::GrayImage::from_pixel(64, 48, image::Luma([90]))
        .save(dir.join("000001.png"))
        .unwrap();
    image::GrayImage::from_pixel(32, 24, image::Luma([90]))
        .save(dir.join("000002.png"))
        .unwrap();
    let o = kestrel()
        .args(["bench", "flow", "--repeats", "1", "--frames"])
        .arg(&dir)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        err.contains("000002.png: frame is 32x24, but frame 1") && err.contains("is 64x48"),
        "{err}"
    );
}

#[test]
fn start_points_outside_the_frame_are_reported() {
    let dir = common::temp_dir("flow_cli_outside");
    for k in 1..=2 {
        image::GrayImage::from_fn(64, 48, |x, y| image::Luma([((x * 7 + y * 13) % 256) as u8]))
            .save(dir.join(format!("{k:06}.png")))
            .unwrap();
    }
    let points = dir.join("points.csv");
    std::fs::write(&points, "x,y\n10,10\n99999,5\n").unwrap();
    let o = kestrel()
        .args(["flow", "--frames"])
        .arg(&dir)
        .arg("--points")
        .arg(&points)
        .arg("--out")
        .arg(dir.join("flow.csv"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("1 of 2 points lie outside the 64x48 frame"),
        "{err}"
    );
}
