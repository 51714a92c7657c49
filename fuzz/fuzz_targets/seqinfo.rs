//! MOTChallenge `seqinfo.ini`: `io::seqinfo::SeqInfo::parse`; what it accepts writes back to the same.
#![no_main]
use kestrel::io::seqinfo::SeqInfo;
use kestrel_fuzz::*;
use libfuzzer_sys::fuzz_target;

/// Whole-file errors: the section or a key is absent (there is no line to name).
const WHOLE_FILE: &[&str] = &["no [Sequence] section", "[Sequence] is missing the key "];

fuzz_target!(|data: &[u8]| {
    match within(TEXT, data.len(), || SeqInfo::parse(&text(data)?, path())) {
        Ok(info) => {
            assert!(info.seq_length >= 1 && info.seq_length <= kestrel::io::MAX_FRAMES);
            assert!(info.frame_rate.is_finite() && info.frame_rate > 0.0);
            assert!(info.im_width >= 1 && info.im_height >= 1);
            let back = SeqInfo::parse(&info.to_ini(), path()).expect("to_ini reads back");
            assert_eq!(back, info, "to_ini does not read back to the same");
        }
        Err(e) => check_error(&e, data, WHOLE_FILE),
    }
});
