//! KITTI tracking labels and results (17 / 18 columns): `io::kitti::parse_kitti`.
#![no_main]
use kestrel::io::kitti::parse_kitti;
use kestrel_fuzz::*;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    match within(TEXT, data.len(), || parse_kitti(&text(data)?, path())) {
        Ok(rows) => {
            assert_eq!(
                rows.len(),
                nonblank_lines(as_text(data)),
                "a row was dropped"
            );
            for r in &rows {
                check_ordered(&r.bbox);
                assert!((-1..=3).contains(&r.occluded), "{r:?}");
                assert!(
                    !r.class.is_empty() && r.class.parse::<f64>().is_err(),
                    "{r:?}"
                );
                let v = [r.truncated, r.alpha, r.rotation_y, r.score.unwrap_or(0.0)];
                assert!(
                    v.iter()
                        .chain(&r.dims)
                        .chain(&r.location)
                        .all(|x| x.is_finite())
                );
            }
        }
        Err(e) => check_error(&e, data, &[]),
    }
});
