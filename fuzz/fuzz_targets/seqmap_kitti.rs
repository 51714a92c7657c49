//! KITTI evaluation seqmaps: `io::kitti::parse_kitti_seqmap`.
#![no_main]
use kestrel::io::kitti::parse_kitti_seqmap;
use kestrel_fuzz::*;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    match within(TEXT, data.len(), || {
        parse_kitti_seqmap(&text(data)?, path())
    }) {
        Ok(entries) => {
            assert_eq!(
                entries.len(),
                nonblank_lines(as_text(data)),
                "a row was dropped"
            );
            for e in &entries {
                assert!(e.first_frame <= e.last_frame && e.last_frame < kestrel::io::MAX_FRAMES);
                assert_eq!(e.name.len(), 4, "{e:?}");
            }
        }
        Err(e) => check_error(&e, data, &[]),
    }
});
