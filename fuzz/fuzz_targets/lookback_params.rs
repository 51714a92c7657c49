//! Look-back parameters (`kestrel lookback --set KEY=VALUE`, one per input line):
//! `LookbackParams::set`. A refused value leaves the parameters as they were; an accepted one reads
//! back and can be set again to the same.
#![no_main]
use kestrel::lookback::LookbackParams;
use kestrel::trackers::params::split_assignment;
use kestrel_fuzz::*;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let mut p = LookbackParams::default();
    within(TEXT, data.len(), || {
        for line in text.lines() {
            let Ok((key, value)) = split_assignment(line) else {
                continue;
            };
            let before = p.clone();
            match p.set(key, value) {
                Ok(()) => {
                    let v = p.get(key).expect("an accepted key has a value");
                    let mut q = p.clone();
                    q.set(key, &v)
                        .unwrap_or_else(|e| panic!("{key} = {v} (read back) refused: {e}"));
                    assert_eq!(q, p, "{key} = {v} does not set the same");
                }
                Err(e) => {
                    assert_eq!(p, before, "refused `{line}` changed the parameters: {e}");
                    assert!(
                        e.to_string().contains(key),
                        "error does not name `{key}`: {e}"
                    );
                }
            }
        }
    });
});
