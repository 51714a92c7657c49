//! Folders of images: listing them in order and decoding them.
//!
//! Decoding is done by the `image` crate (PNG, JPEG and BMP are enabled). [`load_gray`] uses `image`'s own
//! luma conversion; the optical-flow code converts RGB with OpenCV's BT.601 rounding itself
//! (`flow::rgb_to_gray`) when results must match OpenCV.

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

fn decode(path: &Path) -> Result<image::DynamicImage> {
    let reader = image::ImageReader::open(path)
        .map_err(|e| Error::io(path, e))?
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

/// Decodes an image file as 8-bit gray (`image`'s luma conversion for colour images).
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
        std::fs::remove_dir_all(&d).unwrap();
    }
}
