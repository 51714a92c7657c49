//! PointRCNN detections (AB3DMOT's KITTI files, 15 columns): `io::kitti::parse_kitti_detections`.
#![no_main]
use kestrel::io::kitti::parse_kitti_detections;
use kestrel_fuzz::*;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    match within(TEXT, data.len(), || {
        parse_kitti_detections(&text(data)?, path())
    }) {
        Ok(dets) => {
            assert_eq!(
                dets.len(),
                nonblank_lines(as_text(data)),
                "a row was dropped"
            );
            for d in &dets {
                check_ordered(&d.bbox);
                let v = [d.score, d.rotation_y, d.alpha];
                assert!(
                    v.iter()
                        .chain(&d.dims)
                        .chain(&d.location)
                        .all(|x| x.is_finite())
                );
            }
        }
        Err(e) => check_error(&e, data, &[]),
    }
});
