//! The libjpeg-turbo-exact JPEG decoder against OpenCV's decoded pixels (`reference/yolox_vtest/frames_png`),
//! and the frame loader returning exactly those pixels.

use crate::common;

#[test]
fn jpeg_decoder_matches_opencv_pixels_exactly() {
    let Some(data) = common::data_dir() else {
        return;
    };
    for frame in 1..=10 {
        let jpg = data.join(format!("video/vtest_frames/{frame:06}.jpg"));
        let png = data.join(format!("reference/yolox_vtest/frames_png/{frame:06}.png"));
        let ours = kestrel::io::jpeg::decode_rgb(&std::fs::read(&jpg).unwrap())
            .unwrap()
            .expect("baseline JPEG");
        let opencv = image::open(&png).unwrap().to_rgb8();
        assert_eq!(ours.dimensions(), opencv.dimensions());
        let diff = ours
            .as_raw()
            .iter()
            .zip(opencv.as_raw())
            .filter(|(a, b)| a != b)
            .count();
        // What the frame loader returns, and what the `image` crate alone would decode.
        assert_eq!(kestrel::io::frames::load_rgb(&jpg).unwrap(), ours);
        let other = image::load_from_memory(&std::fs::read(&jpg).unwrap())
            .unwrap()
            .to_rgb8();
        let other_diff = other
            .as_raw()
            .iter()
            .zip(opencv.as_raw())
            .filter(|(a, b)| a != b)
            .count();
        eprintln!("frame {frame}: {diff} samples differ (image crate decoder: {other_diff})");
        assert_eq!(diff, 0, "frame {frame}");
    }
}
