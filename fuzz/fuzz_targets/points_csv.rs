//! The start points of `kestrel flow --points`: `flow::sequence::parse_points_csv`.
#![no_main]
use kestrel::flow::sequence::parse_points_csv;
use kestrel_fuzz::*;
use libfuzzer_sys::fuzz_target;

/// The one whole-file error: no point at all.
const WHOLE_FILE: &[&str] = &["no points: "];

fuzz_target!(|data: &[u8]| {
    match within(TEXT, data.len(), || parse_points_csv(&text(data)?, path())) {
        Ok(pts) => {
            assert!(!pts.is_empty());
            assert!(pts.len() <= nonblank_lines(as_text(data)));
            assert!(
                pts.iter().all(|p| p.x.is_finite() && p.y.is_finite()),
                "{pts:?}"
            );
        }
        Err(e) => check_error(&e, data, WHOLE_FILE),
    }
});
