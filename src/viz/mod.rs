//! Visualisation: plots, annotated frames and video, HTML reports.
//!
//! - [`plot`]: line plots (one line per mode over the skip) and bar charts, as PNG or SVG.
//! - [`draw`]: boxes, ids in stable per-id colours, trails and text overlays on an [`image::RgbImage`].
//! - [`video`]: an encoder through the `ffmpeg` command line (raw RGB frames on a pipe), PNG frames when
//!   ffmpeg is absent.
//! - [`report`]: a self-contained `report.html` (tables, inlined plots, an animated preview).
//! - [`demo`]: the pages of `kestrel demo` (plots, annotated preview, report) from the result of
//!   [`crate::lookback::demo`].
//!
//! Text in PNG plots and on frames uses an embedded subset of DejaVu Sans (`assets/`, Bitstream Vera
//! licence), so output looks the same on a machine without fonts.

pub mod demo;
pub mod draw;
pub mod plot;
pub mod report;
pub mod video;

use std::sync::Once;

/// The embedded font: DejaVu Sans, subset to ASCII and a few symbols (about 24 KiB).
pub static FONT_TTF: &[u8] = include_bytes!("../../assets/DejaVuSans-subset.ttf");

/// The font family name the embedded font is registered under with plotters.
pub const FONT_FAMILY: &str = "sans-serif";

/// Registers the embedded font with plotters (once per process); every drawing entry point calls it.
pub fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The bytes are a valid TrueType font checked by the tests; a failure here would be a build defect.
        for style in [
            plotters::style::FontStyle::Normal,
            plotters::style::FontStyle::Bold,
        ] {
            if plotters::style::register_font(FONT_FAMILY, style, FONT_TTF).is_err() {
                panic!(
                    "the embedded font assets/DejaVuSans-subset.ttf is not a valid TrueType font"
                );
            }
        }
    });
}

/// Standard base64 (RFC 4648, with padding), for inlining images into HTML.
///
/// ```
/// assert_eq!(kestrel::viz::base64(b"foobar"), "Zm9vYmFy");
/// assert_eq!(kestrel::viz::base64(b"fo"), "Zm8=");
/// ```
pub fn base64(bytes: &[u8]) -> String {
    use base64::Engine as _;
    base64::engine::general_purpose::STANDARD.encode(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_rfc4648_vectors() {
        // RFC 4648 section 10.
        for (input, want) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(input.as_bytes()), want);
        }
        assert_eq!(base64(&[0xff, 0xfe, 0xfd]), "//79");
    }

    #[test]
    fn embedded_font_registers() {
        register_font();
        register_font();
    }
}
