//! Detector class-name files (`--names`): `detect::classes::ClassNames::parse`.
#![no_main]
use kestrel::detect::classes::ClassNames;
use kestrel_fuzz::*;
use libfuzzer_sys::fuzz_target;

/// The one whole-file error: no name at all.
const WHOLE_FILE: &[&str] = &["the class names file has no names"];

fuzz_target!(|data: &[u8]| {
    // `ClassNames::read` reads with `read_to_string`: non-UTF-8 is an I/O error before parsing.
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    match within(TEXT, data.len(), || ClassNames::parse(text, path())) {
        Ok(names) => {
            assert!(!names.is_empty());
            assert!(names.names().iter().all(|n| !n.is_empty() && n.trim() == n));
        }
        Err(e) => check_error(&e, data, WHOLE_FILE),
    }
});
