//! Images in and out of the pipeline: rendered images as OpenCV matrices,
//! reading and writing image files (PNG, JPEG: with the `image` crate, so
//! that planrun does not load OpenCV's imgcodecs and its libraries), and the
//! grey copy whose pixels the Rust stages read.

use crate::Error;
use crate::cvmat::cv;
use crate::render::Image;
use ::image::codecs::jpeg::JpegEncoder;
use ::image::codecs::png::{CompressionType, FilterType, PngEncoder};
use ::image::{DynamicImage, ExtendedColorType, ImageEncoder};
use opencv::core::{self, Mat, MatTraitConst, MatTraitConstManual, MatTraitManual};
use opencv::imgproc;
use std::path::Path;

/// A continuous 8-bit grey image's pixels (`to_grey`'s), for the Rust
/// stages that run in threads.
pub(super) struct Grey<'a> {
    pub(super) px: &'a [u8],
    pub(super) w: usize,
    pub(super) h: usize,
}

impl<'a> Grey<'a> {
    pub(super) fn of(m: &'a Mat) -> Result<Grey<'a>, Error> {
        Ok(Grey {
            px: m.data_typed::<u8>().map_err(cv)?,
            w: m.cols() as usize,
            h: m.rows() as usize,
        })
    }
}

/// A new (continuous) grey copy of an image.
pub(super) fn to_grey(img: &Mat) -> Result<Mat, Error> {
    match img.channels() {
        1 => img.try_clone().map_err(cv),
        3 => {
            let mut g = Mat::default();
            imgproc::cvt_color(img, &mut g, imgproc::COLOR_BGR2GRAY, 0).map_err(cv)?;
            Ok(g)
        }
        n => Err(Error::Images {
            message: format!("an image has {n} channels; grey or colour (3) expected"),
        }),
    }
}

/// A rendered image as an OpenCV matrix.
pub fn image_to_mat(img: &Image) -> Result<Mat, Error> {
    Mat::new_rows_cols_with_data(img.height as i32, img.width as i32, &img.data)
        .map_err(cv)?
        .try_clone()
        .map_err(cv)
}

/// Reads one image of a pair, PNG or JPEG (told by its content), as the
/// matrix OpenCV's `imread(path, IMREAD_UNCHANGED)` gave for the images it
/// accepted: 8-bit grey as one channel, colour as three in OpenCV's BGR order,
/// so that `to_grey` makes the same grey of it. An alpha channel is dropped.
pub fn read_image(path: &Path) -> Result<Mat, Error> {
    let bad = |m: String| Error::Images {
        message: format!("cannot read image {}: {m}", path.display()),
    };
    let img = ::image::ImageReader::open(path)
        .map_err(|e| bad(e.to_string()))?
        .with_guessed_format()
        .map_err(|e| bad(e.to_string()))?
        .decode()
        .map_err(|e| bad(format!("{e} (PNG and JPEG files are read)")))?;
    let (w, h) = (img.width(), img.height());
    match img {
        DynamicImage::ImageLuma8(g) => mat_of(w, h, 1, g.as_raw()),
        DynamicImage::ImageLumaA8(g) => {
            let px: Vec<u8> = g.as_raw().chunks_exact(2).map(|p| p[0]).collect();
            mat_of(w, h, 1, &px)
        }
        DynamicImage::ImageRgb8(c) => mat_of(w, h, 3, &swap_rb(c.as_raw(), 3)),
        DynamicImage::ImageRgba8(c) => mat_of(w, h, 3, &swap_rb(c.as_raw(), 4)),
        other => Err(Error::Images {
            message: format!(
                "image {} is not 8-bit ({:?}); save it as 8-bit grey or colour",
                path.display(),
                other.color()
            ),
        }),
    }
}

/// RGB(A) pixels as BGR (or BGR as RGB: the swap is its own inverse), the
/// alpha channel, if any, dropped.
fn swap_rb(px: &[u8], channels: usize) -> Vec<u8> {
    px.chunks_exact(channels)
        .flat_map(|p| [p[2], p[1], p[0]])
        .collect()
}

/// A `channels`-channel 8-bit matrix of rows of pixels.
pub(crate) fn mat_of(w: u32, h: u32, channels: i32, px: &[u8]) -> Result<Mat, Error> {
    let mut m = Mat::new_rows_cols_with_default(
        h as i32,
        w as i32,
        core::CV_MAKETYPE(core::CV_8U, channels),
        core::Scalar::all(0.0),
    )
    .map_err(cv)?;
    let dst = m.data_bytes_mut().map_err(cv)?;
    if dst.len() != px.len() {
        return Err(Error::Images {
            message: format!(
                "{} bytes of pixels for a {w}x{h} image of {channels} channels",
                px.len()
            ),
        });
    }
    dst.copy_from_slice(px);
    Ok(m)
}

/// Writes an 8-bit grey, BGR or BGRA matrix as PNG, or as JPEG (quality 95,
/// as OpenCV's `imwrite` did) if the path ends in `.jpg` or `.jpeg`.
pub fn write_image(path: &Path, m: &Mat) -> Result<(), Error> {
    let bad = |m: String| Error::Images {
        message: format!("cannot write {}: {m}", path.display()),
    };
    if m.depth() != core::CV_8U {
        return Err(bad("the image is not 8-bit".into()));
    }
    // A region of a larger matrix has gaps between its rows.
    let copy;
    let whole = if m.is_continuous() {
        m
    } else {
        copy = m.try_clone().map_err(cv)?;
        &copy
    };
    let raw = whole.data_bytes().map_err(cv)?;
    let (px, colour) = match m.channels() {
        1 => (raw.to_vec(), ExtendedColorType::L8),
        3 => (swap_rb(raw, 3), ExtendedColorType::Rgb8),
        4 => (
            raw.chunks_exact(4)
                .flat_map(|p| [p[2], p[1], p[0], p[3]])
                .collect(),
            ExtendedColorType::Rgba8,
        ),
        n => return Err(bad(format!("the image has {n} channels"))),
    };
    encode(path, &px, m.cols() as u32, m.rows() as u32, colour)
}

/// Writes pixels as PNG, or as JPEG if the path ends in `.jpg` or `.jpeg`.
pub(crate) fn encode(
    path: &Path,
    px: &[u8],
    w: u32,
    h: u32,
    colour: ExtendedColorType,
) -> Result<(), Error> {
    let bad = |m: String| Error::Images {
        message: format!("cannot write {}: {m}", path.display()),
    };
    let file = std::fs::File::create(path).map_err(|e| bad(e.to_string()))?;
    let out = std::io::BufWriter::new(file);
    let jpeg = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("jpg") || e.eq_ignore_ascii_case("jpeg"));
    if jpeg {
        JpegEncoder::new_with_quality(out, 95).write_image(px, w, h, colour)
    } else {
        PngEncoder::new_with_quality(out, CompressionType::Fast, FilterType::Adaptive)
            .write_image(px, w, h, colour)
    }
    .map_err(|e| bad(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use opencv::imgcodecs;

    fn temp(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("planrun-image-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d.join(name)
    }

    /// A textured test image: a ramp with a pseudo-random pattern on it,
    /// different in each channel.
    fn pattern(w: u32, h: u32, channels: i32) -> Mat {
        let px: Vec<u8> = (0..w * h * channels as u32)
            .map(|i| ((i % (w * channels as u32)) / 3 + (i.wrapping_mul(2654435761) >> 27)) as u8)
            .collect();
        mat_of(w, h, channels, &px).unwrap()
    }

    fn bytes(m: &Mat) -> Vec<u8> {
        m.data_bytes().unwrap().to_vec()
    }

    fn opencv_read(p: &Path) -> Mat {
        imgcodecs::imread(p.to_str().unwrap(), imgcodecs::IMREAD_UNCHANGED).unwrap()
    }

    #[test]
    fn png_files_read_as_opencv_read_them() {
        for channels in [1, 3] {
            let m = pattern(64, 40, channels);
            // Written here and read by OpenCV, and the other way round.
            let ours = temp(&format!("ours{channels}.png"));
            write_image(&ours, &m).unwrap();
            let cv_file = temp(&format!("opencv{channels}.png"));
            assert!(
                imgcodecs::imwrite(cv_file.to_str().unwrap(), &m, &core::Vector::new()).unwrap()
            );
            for p in [&ours, &cv_file] {
                let (a, b) = (read_image(p).unwrap(), opencv_read(p));
                assert_eq!((a.typ(), b.typ()), (m.typ(), m.typ()), "{}", p.display());
                assert_eq!(bytes(&a), bytes(&m), "{}", p.display());
                assert_eq!(bytes(&b), bytes(&m), "{}", p.display());
                assert_eq!(bytes(&to_grey(&a).unwrap()), bytes(&to_grey(&b).unwrap()));
            }
        }
        // With an alpha channel, the colour is kept and the alpha dropped.
        let bgra = pattern(16, 8, 4);
        let p = temp("alpha.png");
        write_image(&p, &bgra).unwrap();
        let m = read_image(&p).unwrap();
        assert_eq!(m.channels(), 3);
        let want: Vec<u8> = bytes(&bgra)
            .chunks_exact(4)
            .flat_map(|c| [c[0], c[1], c[2]])
            .collect();
        assert_eq!(bytes(&m), want);
    }

    #[test]
    fn jpeg_files_read_within_a_grey_level_of_opencv() {
        for channels in [1, 3] {
            let m = pattern(64, 40, channels);
            let p = temp(&format!("opencv{channels}.jpg"));
            assert!(imgcodecs::imwrite(p.to_str().unwrap(), &m, &core::Vector::new()).unwrap());
            let ours = to_grey(&read_image(&p).unwrap()).unwrap();
            let theirs = to_grey(&opencv_read(&p)).unwrap();
            // Two JPEG decoders may round their inverse transforms apart.
            let worst = bytes(&ours)
                .iter()
                .zip(bytes(&theirs))
                .map(|(a, b)| a.abs_diff(b))
                .max();
            assert!(worst <= Some(1), "{channels} channels: {worst:?}");
        }
        // A JPEG written here reads back close to what was written.
        let m = pattern(64, 40, 1);
        let p = temp("ours.jpg");
        write_image(&p, &m).unwrap();
        assert_eq!(
            &std::fs::read(&p).unwrap()[..2],
            &[0xFF, 0xD8],
            "a JPEG file"
        );
        let back = bytes(&read_image(&p).unwrap());
        let mean_err = back
            .iter()
            .zip(bytes(&m))
            .map(|(a, b)| a.abs_diff(b) as f64)
            .sum::<f64>()
            / back.len() as f64;
        assert!(mean_err < 3.0, "{mean_err}");
    }

    #[test]
    fn unreadable_images_name_the_file() {
        let p = temp("not-an-image.png");
        std::fs::write(&p, b"not an image").unwrap();
        let e = read_image(&p).unwrap_err().to_string();
        assert!(e.contains("not-an-image.png"), "{e}");
        let missing = temp("missing.png");
        let e = read_image(&missing).unwrap_err().to_string();
        assert!(e.contains("missing.png"), "{e}");
        // 16-bit images are refused, not scaled silently.
        let p = temp("deep.png");
        ::image::ImageBuffer::<::image::Luma<u16>, _>::from_raw(2, 2, vec![0u16, 1, 2, 65535])
            .unwrap()
            .save(&p)
            .unwrap();
        let e = read_image(&p).unwrap_err().to_string();
        assert!(e.contains("deep.png") && e.contains("not 8-bit"), "{e}");
    }
}
