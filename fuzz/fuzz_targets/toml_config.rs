//! Tracker `--config FILE.toml`: `Params::apply_toml_str` of SORT, ByteTrack and OC-SORT. What a file
//! sets must also be accepted by `--set` (the two paths check the same ranges).
#![no_main]
use kestrel::trackers::{ByteTrackParams, OcSortParams, Params, SortParams};
use kestrel_fuzz::*;
use libfuzzer_sys::fuzz_target;

/// Whole-file errors: the TOML table holds no positions, so a key or value is named by its name; a
/// syntax error the parser gives no position for.
const WHOLE_FILE: &[&str] = &["unknown parameter `", "parameter `", "not valid TOML: "];

fn check<P: Params + std::fmt::Debug>(text: &str, data: &[u8]) {
    let mut p = P::default();
    match within(TOML, data.len(), || p.apply_toml_str(text, path())) {
        Ok(()) => {
            for d in P::DEFS {
                let v = p.get(d.name).expect("every listed parameter has a value");
                let mut q = p.clone();
                q.set(d.name, &v).unwrap_or_else(|e| {
                    panic!(
                        "--config set {} = {v}, which --set refuses: {e} ({p:?})",
                        d.name
                    )
                });
                assert_eq!(q.get(d.name), Some(v), "{} does not read back", d.name);
            }
        }
        Err(e) => check_error(&e, data, WHOLE_FILE),
    }
}

fuzz_target!(|data: &[u8]| {
    // `apply_toml_file` reads with `read_to_string`: non-UTF-8 is an I/O error before parsing.
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    check::<SortParams>(text, data);
    check::<ByteTrackParams>(text, data);
    check::<OcSortParams>(text, data);
});
