//! Camera images read from files: decoded (PNG), checked against the
//! camera's resolution and turned to grey, with errors that name the file
//! and what is wrong (missing, empty, not an image, wrong size).

use std::io::Cursor;
use std::path::{Path, PathBuf};

use image::{GrayImage, ImageReader};

/// Largest image file read, bytes.
pub const MAX_IMAGE_BYTES: u64 = 64 << 20;

/// Why an image was refused. Every variant names the file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ImageInputError {
    /// The file could not be read.
    #[error("image {}: cannot read it: {source}", .path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file has no bytes.
    #[error("image {}: the file is empty", .path.display())]
    Empty {
        /// The file.
        path: PathBuf,
    },
    /// The file is too large.
    #[error("image {}: {bytes} bytes is more than the {MAX_IMAGE_BYTES} an image file may have", .path.display())]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// Its size.
        bytes: u64,
    },
    /// Not an image this program decodes.
    #[error("image {}: not a PNG image ({message})", .path.display())]
    NotAnImage {
        /// The file.
        path: PathBuf,
        /// The decoder's word.
        message: String,
    },
    /// The image's size is not the camera's.
    #[error("image {}: {width}x{height} pixels, but camera {camera} is {want_width}x{want_height}", .path.display())]
    WrongSize {
        /// The file.
        path: PathBuf,
        /// Its width.
        width: u32,
        /// Its height.
        height: u32,
        /// The camera's name.
        camera: String,
        /// The camera's width.
        want_width: u32,
        /// The camera's height.
        want_height: u32,
    },
}

/// Decodes image `bytes` (named `path` in errors) to grey (Rec. 709 luma for colour).
pub fn decode_gray(bytes: &[u8], path: &Path) -> Result<GrayImage, ImageInputError> {
    if bytes.is_empty() {
        return Err(ImageInputError::Empty { path: path.into() });
    }
    let not_image = |message: String| ImageInputError::NotAnImage {
        path: path.into(),
        message: crate::robot_file::one_line(&message),
    };
    let reader = ImageReader::new(Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| not_image(e.to_string()))?;
    if reader.format().is_none() {
        return Err(not_image("the bytes are not of a known image format".into()));
    }
    let img = reader.decode().map_err(|e| not_image(e.to_string()))?;
    Ok(img.to_luma8())
}

/// Reads the image at `path` as grey and checks it is `size` pixels (the
/// camera named `camera`).
pub fn load_gray(path: &Path, size: (u32, u32), camera: &str) -> Result<GrayImage, ImageInputError> {
    let read = |source| ImageInputError::Read {
        path: path.into(),
        source,
    };
    let bytes = std::fs::metadata(path).map_err(read)?.len();
    if bytes > MAX_IMAGE_BYTES {
        return Err(ImageInputError::TooLarge {
            path: path.into(),
            bytes,
        });
    }
    let data = std::fs::read(path).map_err(read)?;
    let gray = decode_gray(&data, path)?;
    check_size(&gray, path, size, camera)?;
    Ok(gray)
}

/// Checks that `gray` is `size` pixels.
pub fn check_size(gray: &GrayImage, path: &Path, size: (u32, u32), camera: &str) -> Result<(), ImageInputError> {
    if gray.dimensions() != size {
        return Err(ImageInputError::WrongSize {
            path: path.into(),
            width: gray.width(),
            height: gray.height(),
            camera: camera.into(),
            want_width: size.0,
            want_height: size.1,
        });
    }
    Ok(())
}

/// Encodes an image as PNG bytes.
pub fn encode_png(img: &image::DynamicImage) -> Result<Vec<u8>, image::ImageError> {
    let mut out = Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png)?;
    Ok(out.into_inner())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("twinarm-image-input-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn bad_images_are_refused_naming_the_file_and_the_problem() {
        let d = dir("bad");
        let empty = d.join("empty.png");
        std::fs::write(&empty, b"").unwrap();
        let e = load_gray(&empty, (1280, 720), "front").unwrap_err().to_string();
        assert!(e.contains("empty.png: the file is empty"), "{e}");
        let text = d.join("text.png");
        std::fs::write(&text, b"this is not an image at all").unwrap();
        let e = load_gray(&text, (1280, 720), "front").unwrap_err().to_string();
        assert!(e.contains("text.png: not a PNG image"), "{e}");
        let truncated = d.join("truncated.png");
        let png = encode_png(&image::DynamicImage::ImageLuma8(GrayImage::new(40, 30))).unwrap();
        std::fs::write(&truncated, &png[..png.len() / 2]).unwrap();
        let e = load_gray(&truncated, (40, 30), "front").unwrap_err().to_string();
        assert!(e.contains("truncated.png: not a PNG image"), "{e}");
        let small = d.join("small.png");
        std::fs::write(&small, &png).unwrap();
        let e = load_gray(&small, (1280, 720), "front").unwrap_err().to_string();
        assert!(
            e.contains("small.png: 40x30 pixels, but camera front is 1280x720"),
            "{e}"
        );
        assert_eq!(load_gray(&small, (40, 30), "front").unwrap().dimensions(), (40, 30));
        let e = load_gray(&d.join("none.png"), (1, 1), "front").unwrap_err().to_string();
        assert!(e.contains("none.png: cannot read it"), "{e}");
        let _ = std::fs::remove_dir_all(&d);
    }
}
