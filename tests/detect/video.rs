//! Video frame source through the `ffmpeg` command (Debian package `ffmpeg`; `.ci/run` installs it).

use crate::common;

use kestrel::detect::source::{FrameSource, check_tool};
use kestrel::detect::{Arch, Detector, DetectorOptions, OnnxDetector};

fn ffmpeg() -> bool {
    if check_tool("ffmpeg").is_ok() && check_tool("ffprobe").is_ok() {
        true
    } else {
        common::skip("ffmpeg / ffprobe not on PATH (apt install ffmpeg)");
        false
    }
}

fn mean_abs_diff(a: &image::RgbImage, b: &image::RgbImage) -> f64 {
    let s: u64 = a
        .as_raw()
        .iter()
        .zip(b.as_raw())
        .map(|(x, y)| x.abs_diff(*y) as u64)
        .sum();
    s as f64 / a.as_raw().len() as f64
}

#[test]
fn video_frames_come_in_order_and_match_the_extracted_jpegs() {
    let Some(data) = common::data_dir() else {
        return;
    };
    if !ffmpeg() {
        return;
    }
    for name in ["vtest.avi", "vtest_h264.mp4"] {
        let src = FrameSource::open(&data.join("video").join(name), 2).unwrap();
        assert_eq!(src.frame_size(), Some((768, 576)));
        assert_eq!(src.len_hint(), Some(795));
        // Only the first frames: dropping the source early must end ffmpeg, not hang.
        let frames: Vec<_> = src.take(3).map(|f| f.unwrap()).collect();
        assert_eq!(
            frames.iter().map(|f| f.0).collect::<Vec<_>>(),
            vec![0, 1, 2]
        );
        // video/vtest_frames are JPEGs of the same video: frame 1 is close (JPEG and codec noise only),
        // and frame 1 is closer to 000001.jpg than to 000003.jpg.
        let jpg1 =
            kestrel::io::frames::load_rgb(&data.join("video/vtest_frames/000001.jpg")).unwrap();
        let jpg3 =
            kestrel::io::frames::load_rgb(&data.join("video/vtest_frames/000003.jpg")).unwrap();
        let (d1, d3) = (
            mean_abs_diff(&frames[0].1, &jpg1),
            mean_abs_diff(&frames[0].1, &jpg3),
        );
        eprintln!("{name}: frame 1 vs 000001.jpg {d1:.2}, vs 000003.jpg {d3:.2} mean abs levels");
        assert!(d1 < 6.0 && d1 < d3, "{d1} {d3}");
    }
}

/// The detector on frames from ffmpeg's raw pipe finds exactly what it finds on the same frames written by
/// ffmpeg itself as PNG files and read from a folder: the pipe hands over ffmpeg's RGB pixels unchanged
/// (size, row stride, channel order) and in order.
#[test]
fn detector_on_video_frames_matches_the_same_frames_from_a_folder() {
    let Some(data) = common::data_dir() else {
        return;
    };
    if !ffmpeg() {
        return;
    }
    let video = data.join("video/vtest_h264.mp4");
    let dir = common::temp_dir("detect-video-png");
    let st = std::process::Command::new("ffmpeg")
        .args(["-v", "error", "-nostdin", "-i"])
        .arg(&video)
        .args(["-frames:v", "5", "-pix_fmt", "rgb24"])
        .arg(dir.join("%06d.png"))
        .status()
        .unwrap();
    assert!(st.success());
    let mut det = OnnxDetector::new(
        &data.join("models/yolox_nano.onnx"),
        Arch::Yolox,
        &DetectorOptions {
            classes: Some(vec![0]),
            ..DetectorOptions::default()
        },
    )
    .unwrap();
    let from_video: Vec<_> = FrameSource::video(&video, 4)
        .unwrap()
        .take(5)
        .map(|f| f.unwrap())
        .collect();
    let from_folder: Vec<_> = FrameSource::images(&dir, 4)
        .unwrap()
        .map(|f| f.unwrap())
        .collect();
    assert_eq!(from_folder.len(), 5);
    let mut boxes = 0;
    for ((i, a), (j, b)) in from_video.iter().zip(&from_folder) {
        assert_eq!(i, j);
        assert!(
            a == b,
            "frame {i}: the pipe's pixels differ from ffmpeg's PNG"
        );
        let dets = det.detect(a).unwrap();
        assert_eq!(dets, det.detect(b).unwrap(), "frame {i}");
        boxes += dets.len();
    }
    // Not vacuous: vtest has 4-7 people in each of these frames.
    assert!(boxes >= 20, "{boxes}");
}

#[test]
fn a_video_cut_short_is_an_error_after_its_readable_frames() {
    let Some(video) = common::data("video/vtest_h264.mp4") else {
        return;
    };
    if !ffmpeg() {
        return;
    }
    // The first 200 kB of the 795-frame file: its header survives, most frames do not. ffmpeg decodes
    // what it can and exits 0 with errors on stderr.
    let dir = common::temp_dir("detect-video-cut");
    let cut = dir.join("cut.mp4");
    let bytes = std::fs::read(&video).unwrap();
    std::fs::write(&cut, &bytes[..200_000]).unwrap();
    let items: Vec<_> = FrameSource::open(&cut, 2).unwrap().collect();
    let ok = items.iter().take_while(|i| i.is_ok()).count();
    assert!(ok > 0 && ok < 795, "{ok} frames");
    assert_eq!(items.len(), ok + 1, "one error after the readable frames");
    let e = items[ok].as_ref().unwrap_err().to_string();
    assert!(
        e.contains("cut.mp4") && e.contains(&format!("decoded only {ok} of the 795 frames")),
        "{e}"
    );
}

#[test]
fn bad_video_is_a_clear_error() {
    let dir = common::temp_dir("detect-video-bad");
    let p = dir.join("broken.mp4");
    std::fs::write(&p, b"not a video").unwrap();
    if check_tool("ffprobe").is_err() {
        let e = FrameSource::open(&p, 2).unwrap_err().to_string();
        assert!(e.contains("apt install ffmpeg"), "{e}");
        return;
    }
    let e = FrameSource::open(&p, 2).unwrap_err().to_string();
    assert!(e.contains("broken.mp4"), "{e}");
    let e = FrameSource::open(&dir.join("missing.avi"), 2)
        .unwrap_err()
        .to_string();
    assert!(e.contains("missing.avi"), "{e}");
}
