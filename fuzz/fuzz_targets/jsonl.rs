//! JSON Lines frame records: `io::jsonl::parse_jsonl`.
#![no_main]
use kestrel::io::jsonl::parse_jsonl;
use kestrel_fuzz::*;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    match within(TEXT, data.len(), || parse_jsonl(&text(data)?, path())) {
        Ok(recs) => {
            assert_eq!(
                recs.len(),
                nonblank_lines(as_text(data)),
                "a line was dropped"
            );
        }
        Err(e) => check_error(&e, data, &[]),
    }
});
