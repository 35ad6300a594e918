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
    #[error("image {}: more than the {MAX_IMAGE_BYTES} bytes an image file may have", .path.display())]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// Bytes read before it was refused (one past the limit).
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
    decode_within(bytes, path, (MAX_DECODED_SIDE_PX, MAX_DECODED_SIDE_PX))
}

/// Largest width or height [`decode_gray`] decodes, pixels.
pub const MAX_DECODED_SIDE_PX: u32 = 8192;
/// Most memory the decoder may allocate for one image, bytes.
const MAX_DECODE_ALLOC_BYTES: u64 = 256 << 20;

fn reader<'a>(bytes: &'a [u8], path: &Path) -> Result<ImageReader<Cursor<&'a [u8]>>, ImageInputError> {
    if bytes.is_empty() {
        return Err(ImageInputError::Empty { path: path.into() });
    }
    let reader = ImageReader::new(Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| not_image(path, &e.to_string()))?;
    if reader.format().is_none() {
        return Err(not_image(path, "the bytes are not of a known image format"));
    }
    Ok(reader)
}

fn not_image(path: &Path, message: &str) -> ImageInputError {
    ImageInputError::NotAnImage {
        path: path.into(),
        message: crate::robot_file::one_line(message),
    }
}

/// Decodes with the decoder's limits at `max` pixels and a memory bound.
fn decode_within(bytes: &[u8], path: &Path, max: (u32, u32)) -> Result<GrayImage, ImageInputError> {
    let mut reader = reader(bytes, path)?;
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(max.0);
    limits.max_image_height = Some(max.1);
    limits.max_alloc = Some(MAX_DECODE_ALLOC_BYTES);
    reader.limits(limits);
    let img = reader.decode().map_err(|e| not_image(path, &e.to_string()))?;
    Ok(img.to_luma8())
}

/// Decodes `bytes` as grey only if the header says it is `size` pixels (the
/// camera named `camera`): a huge image is refused before a pixel is decoded.
pub fn decode_gray_sized(
    bytes: &[u8],
    path: &Path,
    size: (u32, u32),
    camera: &str,
) -> Result<GrayImage, ImageInputError> {
    let (width, height) = reader(bytes, path)?
        .into_dimensions()
        .map_err(|e| not_image(path, &e.to_string()))?;
    if (width, height) != size {
        return Err(ImageInputError::WrongSize {
            path: path.into(),
            width,
            height,
            camera: camera.into(),
            want_width: size.0,
            want_height: size.1,
        });
    }
    let gray = decode_within(bytes, path, size)?;
    check_size(&gray, path, size, camera)?;
    Ok(gray)
}

/// Reads the image at `path` as grey and checks it is `size` pixels (the
/// camera named `camera`).
pub fn load_gray(path: &Path, size: (u32, u32), camera: &str) -> Result<GrayImage, ImageInputError> {
    let read = |source| ImageInputError::Read {
        path: path.into(),
        source,
    };
    let data = crate::bounded_read::read_max(path, MAX_IMAGE_BYTES).map_err(|source| {
        if source.kind() == std::io::ErrorKind::FileTooLarge {
            ImageInputError::TooLarge {
                path: path.into(),
                bytes: MAX_IMAGE_BYTES + 1,
            }
        } else {
            read(source)
        }
    })?;
    decode_gray_sized(&data, path, size, camera)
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

    fn crc32(bytes: &[u8]) -> u32 {
        let mut c = 0xFFFF_FFFFu32;
        for &b in bytes {
            c ^= u32::from(b);
            for _ in 0..8 {
                c = if c & 1 != 0 { 0xEDB8_8320 ^ (c >> 1) } else { c >> 1 };
            }
        }
        !c
    }

    /// A PNG whose header says `w` x `h` grey pixels, with almost no pixel data.
    pub(super) fn png_header_only(w: u32, h: u32) -> Vec<u8> {
        let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
        let mut chunk = b"IHDR".to_vec();
        chunk.extend_from_slice(&w.to_be_bytes());
        chunk.extend_from_slice(&h.to_be_bytes());
        chunk.extend_from_slice(&[8, 0, 0, 0, 0]);
        out.extend_from_slice(&13u32.to_be_bytes());
        out.extend_from_slice(&chunk);
        out.extend_from_slice(&crc32(&chunk).to_be_bytes());
        let idat = b"IDAT\x78\x9c";
        out.extend_from_slice(&2u32.to_be_bytes());
        out.extend_from_slice(idat);
        out.extend_from_slice(&crc32(idat).to_be_bytes());
        out.extend_from_slice(&0u32.to_be_bytes());
        out.extend_from_slice(b"IEND");
        out.extend_from_slice(&crc32(b"IEND").to_be_bytes());
        out
    }

    #[test]
    fn a_huge_png_is_refused_from_its_header_before_decoding() {
        let png = png_header_only(20_000, 20_000);
        let path = Path::new("huge.png");
        let e = decode_gray_sized(&png, path, (1280, 720), "front")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("huge.png: 20000x20000 pixels, but camera front is 1280x720"),
            "{e}"
        );
        // without a camera size the decoder's own limits refuse it
        let e = decode_gray(&png, path).unwrap_err().to_string();
        assert!(e.contains("huge.png: not a PNG image"), "{e}");
    }
}
