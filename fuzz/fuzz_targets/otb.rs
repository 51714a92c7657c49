//! OTB ground truth / single-object results: `io::otb::parse_otb`.
#![no_main]
use kestrel::io::otb::parse_otb;
use kestrel_fuzz::*;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    match within(TEXT, data.len(), || parse_otb(&text(data)?, path())) {
        Ok(boxes) => {
            // Lines are frames: every non-blank line is a box, blank lines only at the end (or start).
            assert_eq!(
                boxes.len(),
                nonblank_lines(as_text(data)),
                "a line was dropped"
            );
            boxes.iter().for_each(check_ordered);
        }
        Err(e) => check_error(&e, data, &[]),
    }
});
