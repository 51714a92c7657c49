//! The libjpeg-exact baseline JPEG decoder: `io::jpeg::decode_rgb`. What it decodes has the size the
//! `image` crate's decoder gives the same bytes.
#![no_main]
use kestrel::io::jpeg::decode_rgb;
use kestrel_fuzz::*;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let out = within(IMAGE, data.len(), || decode_rgb(data));
    if let Ok(Some(img)) = &out {
        assert!(img.width() > 0 && img.height() > 0);
        // The other decoder is the reference here, not the subject: its allocation is not checked.
        let theirs = image::load_from_memory_with_format(data, image::ImageFormat::Jpeg);
        if let Ok(theirs) = theirs {
            assert_eq!(
                (img.width(), img.height()),
                (theirs.width(), theirs.height()),
                "the image crate decodes another size"
            );
        }
    }
    if let Err(e) = &out {
        assert!(e.to_string().starts_with("corrupt JPEG: "), "{e}");
    }
});
