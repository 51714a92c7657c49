//! MOTChallenge rows (`gt.txt`, raw result / detection rows): `io::mot::parse_rows`.
#![no_main]
use kestrel::io::mot::parse_rows;
use kestrel_fuzz::*;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    match within(TEXT, data.len(), || parse_rows(&text(data)?, path())) {
        Ok(rows) => {
            assert_eq!(
                rows.len(),
                nonblank_lines(as_text(data)),
                "a row was dropped"
            );
            for r in &rows {
                assert!(r.frame >= 1, "frame 0 accepted: {r:?}");
                check_finite(&r.bbox);
                assert!(r.conf.is_finite() && r.visibility.is_finite(), "{r:?}");
                assert!(r.world.iter().all(|v| v.is_finite()), "{r:?}");
            }
        }
        // Every MOT row error is on a line.
        Err(e) => check_error(&e, data, &[]),
    }
});
