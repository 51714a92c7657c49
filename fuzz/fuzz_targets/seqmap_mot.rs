//! TrackEval seqmaps: `io::layout::parse_seqmap`.
#![no_main]
use kestrel::io::layout::parse_seqmap;
use kestrel_fuzz::*;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    match within(TEXT, data.len(), || parse_seqmap(&text(data)?, path())) {
        Ok(names) => {
            // A name is the first field: not empty, no separator inside or around it.
            for n in &names {
                assert!(!n.is_empty() && !n.contains(','), "{names:?}");
                assert!(
                    !n.starts_with([' ', '\t']) && !n.ends_with([' ', '\t']),
                    "{names:?}"
                );
            }
            assert!(names.len() <= nonblank_lines(as_text(data)));
        }
        Err(e) => check_error(&e, data, &[]),
    }
});
