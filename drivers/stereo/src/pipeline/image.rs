//! Images in and out of the pipeline: rendered images as OpenCV matrices,
//! reading and writing image files, and the grey copy whose pixels the
//! Rust stages read.

use crate::Error;
use crate::cvmat::cv;
use crate::render::Image;
use opencv::core::{self, Mat, MatTraitConst, MatTraitConstManual};
use opencv::imgproc;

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

/// Reads one image of a pair (8-bit, grey or colour, as the file has it).
pub fn read_image(path: &std::path::Path) -> Result<Mat, Error> {
    let m = opencv::imgcodecs::imread(path, opencv::imgcodecs::IMREAD_UNCHANGED).map_err(cv)?;
    if m.empty() {
        return Err(Error::Images {
            message: format!(
                "cannot read image {} (missing, or not an image)",
                path.display()
            ),
        });
    }
    if m.depth() != core::CV_8U {
        return Err(Error::Images {
            message: format!("image {} is not 8-bit", path.display()),
        });
    }
    Ok(m)
}

/// Writes an image; PNG by the path's extension.
pub fn write_image(path: &std::path::Path, m: &impl core::ToInputArray) -> Result<(), Error> {
    let ok =
        opencv::imgcodecs::imwrite(path, m, &core::Vector::new()).map_err(|e| Error::Images {
            message: format!("cannot write {}: {}", path.display(), e.message),
        })?;
    if !ok {
        return Err(Error::Images {
            message: format!("cannot write {}", path.display()),
        });
    }
    Ok(())
}
