//! Image frames (PNG, BMP, JPEG via the `image` crate): `io::frames::load_rgb_from_bytes`.
#![no_main]
use kestrel::io::frames::load_rgb_from_bytes;
use kestrel_fuzz::*;
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let out = within(IMAGE, data.len(), || {
        load_rgb_from_bytes(data.to_vec(), Path::new("fuzz.img"))
    });
    match out {
        Ok(img) => assert!(img.width() > 0 && img.height() > 0),
        // Images have no lines: every error names the file.
        Err(e) => {
            let m = e.to_string();
            assert!(m.starts_with("fuzz.img: "), "{m}");
        }
    }
});
