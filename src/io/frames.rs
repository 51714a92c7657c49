//! Folders of images: listing them in order, and the one frame loader every path of kestrel reads frames
//! with (`kestrel detect`, `track --frames`, `lookback`, `flow`, the demo, the benchmarks and examples).
//!
//! JPEGs are decoded by [`jpeg`](super::jpeg), which reproduces libjpeg-turbo's default output (what
//! OpenCV's `imread` and Pillow return) bit for bit, so the same frames give the same pixels, and so the
//! same boxes and flow, whichever command reads them. What that decoder leaves to others (progressive or
//! arithmetic-coded JPEGs, 12-bit, CMYK) and the other formats (PNG, BMP) are decoded by the `image` crate.
//! [`load_gray`] converts the same RGB with `image`'s luma weights; the optical-flow code converts RGB with
//! OpenCV's BT.601 rounding itself (`flow::rgb_to_gray`) when results must match OpenCV.

use crate::error::{Error, Location, Result};
use std::path::{Path, PathBuf};

/// Image extensions [`list_images`] picks up (compared case-insensitively).
pub const IMAGE_EXTENSIONS: [&str; 4] = ["jpg", "jpeg", "png", "bmp"];

/// The image files (`.jpg`, `.jpeg`, `.png`, `.bmp`, any case) directly in `dir`, sorted by file name
/// (MOTChallenge, KITTI and OTB frames are zero-padded, so name order is frame order). Other files are
/// ignored; an empty folder gives an empty list.
pub fn list_images(dir: &Path) -> Result<Vec<PathBuf>> {
    let entries = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
    let mut out = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|e| Error::io(dir, e))?;
        let path = entry.path();
        let is_image = path
            .extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| IMAGE_EXTENSIONS.iter().any(|x| x.eq_ignore_ascii_case(e)));
        if is_image && path.is_file() {
            out.push(path);
        }
    }
    out.sort_by(|a, b| a.file_name().cmp(&b.file_name()));
    Ok(out)
}

/// Refuses a JPEG file (`bytes` starting with the SOI marker) that holds no end-of-image marker: a file
/// cut short by a partial copy or write. Decoders (libjpeg, and so OpenCV, as well as the `image` crate)
/// fill the missing blocks with gray and only warn, which would hand a tracker a silently damaged frame.
/// Other files pass unchecked.
///
/// ```
/// use std::path::Path;
/// let p = Path::new("f.jpg");
/// assert!(kestrel::io::frames::check_jpeg_complete(&[0xFF, 0xD8, 0xFF, 0xDA, 1, 2, 0xFF, 0xD9], p).is_ok());
/// let e = kestrel::io::frames::check_jpeg_complete(&[0xFF, 0xD8, 0xFF, 0xDA, 1, 2], p).unwrap_err();
/// assert!(e.to_string().contains("truncated JPEG"), "{e}");
/// assert!(kestrel::io::frames::check_jpeg_complete(b"\x89PNG....", p).is_ok());
/// ```
pub fn check_jpeg_complete(bytes: &[u8], path: &Path) -> Result<()> {
    let is_jpeg = bytes.starts_with(&[0xFF, 0xD8]);
    // Searched from the end: a complete file ends with the marker (or has a little padding after it).
    if is_jpeg && !bytes[2..].windows(2).rev().any(|w| w == [0xFF, 0xD9]) {
        return Err(Error::invalid(
            Location::file(path),
            format!(
                "truncated JPEG: no end-of-image marker in its {} bytes (was the file cut short?)",
                bytes.len()
            ),
        ));
    }
    Ok(())
}

/// Reads and decodes an image file (see the module docs for which decoder reads what).
fn decode(path: &Path) -> Result<image::DynamicImage> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    decode_bytes(bytes, path)
}

/// Decodes the bytes of an image file; `path` names it in errors.
fn decode_bytes(bytes: Vec<u8>, path: &Path) -> Result<image::DynamicImage> {
    check_jpeg_complete(&bytes, path)?;
    if bytes.starts_with(&[0xFF, 0xD8]) {
        match super::jpeg::decode_rgb(&bytes) {
            Ok(Some(img)) => return Ok(image::DynamicImage::ImageRgb8(img)),
            // A JPEG variant the exact decoder leaves to `image`: the same bytes, below.
            Ok(None) => {}
            Err(e) => return Err(Error::invalid(Location::file(path), e.to_string())),
        }
    }
    let reader = image::ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| Error::io(path, e))?;
    reader.decode().map_err(|e| match e {
        image::ImageError::IoError(io) => Error::io(path, io),
        other => Error::invalid(
            Location::file(path),
            format!("cannot decode image: {other}"),
        ),
    })
}

/// Decodes an image file as 8-bit RGB.
pub fn load_rgb(path: &Path) -> Result<image::RgbImage> {
    Ok(decode(path)?.into_rgb8())
}

/// [`load_rgb`] on the bytes of an image file already in memory (`path` names it in errors): frames that
/// arrive as encoded bytes, from a camera or a network, decode as the same file would.
pub fn load_rgb_from_bytes(bytes: Vec<u8>, path: &Path) -> Result<image::RgbImage> {
    Ok(decode_bytes(bytes, path)?.into_rgb8())
}

/// Decodes an image file as 8-bit gray: a gray file's own samples; a colour file through the same RGB as
/// [`load_rgb`], with `image`'s luma conversion.
pub fn load_gray(path: &Path) -> Result<image::GrayImage> {
    Ok(decode(path)?.into_luma8())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_sorted_images_and_rejects_garbage() {
        let d = std::env::temp_dir().join(format!("kestrel-frames-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        let img = image::RgbImage::from_pixel(3, 2, image::Rgb([10, 200, 30]));
        img.save(d.join("000002.png")).unwrap();
        img.save(d.join("000001.PNG")).unwrap();
        img.save(d.join("000004.bmp")).unwrap();
        std::fs::write(d.join("notes.txt"), "x").unwrap();
        std::fs::write(d.join("000003.jpg"), "not a jpeg").unwrap();
        let list = list_images(&d).unwrap();
        let names: Vec<_> = list
            .iter()
            .map(|p| p.file_name().unwrap().to_str().unwrap())
            .collect();
        assert_eq!(
            names,
            ["000001.PNG", "000002.png", "000003.jpg", "000004.bmp"]
        );
        assert_eq!(load_rgb(&list[0]).unwrap(), img);
        assert_eq!(load_rgb(&list[3]).unwrap(), img);
        assert_eq!(load_gray(&list[1]).unwrap().dimensions(), (3, 2));
        let e = load_rgb(&list[2]).unwrap_err().to_string();
        assert!(e.contains("000003.jpg: cannot decode image"), "{e}");
        // A real JPEG cut short is refused, not decoded with gray blocks.
        let jpg = d.join("cut.jpg");
        image::RgbImage::from_fn(64, 64, |x, y| {
            image::Rgb([(x * 4) as u8, (y * 4) as u8, 99])
        })
        .save(&jpg)
        .unwrap();
        assert_eq!(load_rgb(&jpg).unwrap().dimensions(), (64, 64));
        let bytes = std::fs::read(&jpg).unwrap();
        std::fs::write(&jpg, &bytes[..bytes.len() / 2]).unwrap();
        let e = load_rgb(&jpg).unwrap_err().to_string();
        assert!(e.contains("cut.jpg: truncated JPEG"), "{e}");
        let e = load_rgb_from_bytes(bytes[..bytes.len() / 2].to_vec(), &jpg)
            .unwrap_err()
            .to_string();
        assert!(e.contains("cut.jpg: truncated JPEG"), "{e}");
        // A JPEG whose markers are out of order is an error of the exact decoder, naming the file.
        let e = load_rgb_from_bytes(vec![0xFF, 0xD8, 0xFF, 0xDA, 0, 2, 0xFF, 0xD9], &jpg)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("cut.jpg: corrupt JPEG: scan before frame header"),
            "{e}"
        );
        std::fs::remove_dir_all(&d).unwrap();
    }
}
