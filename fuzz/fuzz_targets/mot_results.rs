//! Tracker result files: `io::mot::parse_results` (ids >= 0, unique within a frame).
#![no_main]
use kestrel::io::mot::parse_results;
use kestrel_fuzz::*;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    match within(TEXT, data.len(), || parse_results(&text(data)?, path())) {
        Ok(rows) => {
            assert_eq!(
                rows.len(),
                nonblank_lines(as_text(data)),
                "a row was dropped"
            );
            let mut keys: Vec<(u32, i64)> = rows.iter().map(|r| (r.frame, r.id)).collect();
            keys.sort_unstable();
            assert!(
                keys.windows(2).all(|w| w[0] != w[1]),
                "repeated id accepted"
            );
            for r in &rows {
                assert!(r.frame >= 1 && r.id >= 0, "{r:?}");
                check_finite(&r.bbox);
                assert!(r.conf.is_finite(), "{r:?}");
            }
        }
        // The repeated-id error names the second occurrence's line: no whole-file errors.
        Err(e) => check_error(&e, data, &[]),
    }
});
