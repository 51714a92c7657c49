//! MOTChallenge detections: `io::mot::parse_detections`, strict and with `skip_invalid` + `min_score`.
#![no_main]
use kestrel::io::mot::{DetOptions, FrameDets, parse_detections};
use kestrel_fuzz::*;
use libfuzzer_sys::fuzz_target;

/// The one whole-file error: a frame span beyond `io::MAX_FRAMES`.
const WHOLE_FILE: &[&str] = &["frames span "];

fn check_grouping(d: &FrameDets) {
    // Every frame of a short range; the ends of a long one (a file may name frames millions apart).
    let span = u64::from(*d.frames().end()).saturating_sub(u64::from(*d.frames().start()));
    if span > 1 << 12 {
        assert!(!d.get(*d.frames().start()).is_empty() && !d.get(*d.frames().end()).is_empty());
        return;
    }
    let mut n = 0;
    for (f, dets) in d.iter() {
        assert!(d.frames().contains(&f));
        for det in dets {
            check_finite(&det.bbox);
            assert!(det.bbox.width() > 0.0 && det.bbox.height() > 0.0, "{det:?}");
            assert!(det.score.is_finite(), "{det:?}");
        }
        n += dets.len();
    }
    assert_eq!(n, d.len(), "detections outside the frame range");
    if !d.is_empty() {
        assert!(!d.get(*d.frames().start()).is_empty());
        assert!(!d.get(*d.frames().end()).is_empty());
    }
}

fuzz_target!(|data: &[u8]| {
    let strict = within(TEXT, data.len(), || {
        parse_detections(&text(data)?, path(), &DetOptions::default())
    });
    let lenient_opts = DetOptions {
        skip_invalid: true,
        min_score: Some(0.5),
    };
    let lenient = within(TEXT, data.len(), || {
        parse_detections(&text(data)?, path(), &lenient_opts)
    });
    match &strict {
        Ok(d) => {
            assert_eq!(d.len(), nonblank_lines(as_text(data)), "a row was dropped");
            assert_eq!(d.skipped() + d.below_min_score(), 0);
            check_grouping(d);
            assert!(lenient.is_ok(), "strict accepted what lenient refused");
        }
        Err(e) => check_error(e, data, WHOLE_FILE),
    }
    match &lenient {
        Ok(d) => {
            assert_eq!(
                d.len() + d.skipped() + d.below_min_score(),
                nonblank_lines(as_text(data)),
                "a row was neither kept nor counted"
            );
            check_grouping(d);
            // `iter` visits every frame of the range: only short ranges (a 45-byte file naming frames 1
            // and 20000004 took the harness, not the reader, past libFuzzer's timeout).
            let span = u64::from(*d.frames().end()).saturating_sub(u64::from(*d.frames().start()));
            if span <= 1 << 12 {
                for (_, dets) in d.iter() {
                    assert!(dets.iter().all(|x| x.score >= 0.5));
                }
            }
        }
        Err(e) => check_error(e, data, WHOLE_FILE),
    }
});
