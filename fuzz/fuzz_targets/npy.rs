//! DeepSORT's `.npy` detection files: `io::npy::parse_npy_detections`, with any feature width and with
//! the 512 a re-identification model gives.
#![no_main]
use kestrel::io::npy::{NpyOptions, parse_npy_detections};
use kestrel_fuzz::*;
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let path = Path::new("fuzz.npy");
    for feature_dim in [None, Some(512)] {
        let opts = NpyOptions { feature_dim };
        match within(TEXT, data.len(), || parse_npy_detections(data, path, &opts)) {
            Ok(file) => {
                assert!(feature_dim.is_none_or(|d| d == file.feature_dim));
                for (_, dets) in file.dets.iter() {
                    for d in dets {
                        check_finite(&d.bbox);
                        assert!(d.bbox.width() > 0.0 && d.bbox.height() > 0.0, "{d:?}");
                        let e = d
                            .embedding
                            .as_ref()
                            .expect("a detection without its feature");
                        assert_eq!(e.len(), file.feature_dim);
                    }
                }
            }
            // A binary file has no lines: the errors name the file (and the 0-based row where there is one).
            Err(e) => {
                let m = e.to_string();
                assert!(m.starts_with("fuzz.npy: ") && m.len() > 10, "{m}");
            }
        }
    }
});
