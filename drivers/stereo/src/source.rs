//! Where stereo pairs come from: the `CameraSource` port (grab one
//! synchronised pair, or the mean of several of a still specimen), a source
//! that replays pairs from a folder, and two USB webcams through OpenCV's
//! VideoCapture (the paper's first setup).

use crate::Error;
use crate::cvmat::cv;
use opencv::core::{Mat, MatTraitConst};
use opencv::prelude::{VideoCaptureTrait, VideoCaptureTraitConst};
use opencv::videoio::{self, VideoCapture};
use std::path::{Path, PathBuf};

/// A stereo camera: each call gives the next left and right image, taken
/// together.
pub trait CameraSource {
    fn grab(&mut self) -> Result<(Mat, Mat), Error>;

    /// The mean of `n` grabs. The specimen stands still while it is
    /// measured, so the mean keeps the scene and divides the sensor noise by
    /// about √n; the plane fits' tilt noise, which limits α at small |β|,
    /// falls with it.
    fn grab_mean(&mut self, n: u32) -> Result<(Mat, Mat), Error> {
        if n <= 1 {
            return self.grab();
        }
        let (mut lefts, mut rights) = (Vec::new(), Vec::new());
        for _ in 0..n {
            let (l, r) = self.grab()?;
            lefts.push(l);
            rights.push(r);
        }
        Ok((mean_frames(&lefts)?, mean_frames(&rights)?))
    }
}

/// The per-pixel mean of frames of one size and type, rounded back to that
/// type.
pub fn mean_frames(frames: &[Mat]) -> Result<Mat, Error> {
    use opencv::core::{CV_64F, add};
    let Some(first) = frames.first() else {
        return Err(Error::Camera {
            device: "camera".into(),
            message: "no frames to average".into(),
        });
    };
    let (size, typ) = (first.size().map_err(cv)?, first.typ());
    let mut sum = Mat::default();
    for (i, f) in frames.iter().enumerate() {
        if f.size().map_err(cv)? != size || f.typ() != typ {
            return Err(Error::Camera {
                device: "camera".into(),
                message: format!("grab {} differs in size or type from the first", i + 1),
            });
        }
        let mut wide = Mat::default();
        f.convert_to(&mut wide, CV_64F, 1.0, 0.0).map_err(cv)?;
        if i == 0 {
            sum = wide;
        } else {
            let mut next = Mat::default();
            add(&sum, &wide, &mut next, &opencv::core::no_array(), -1).map_err(cv)?;
            sum = next;
        }
    }
    let mut out = Mat::default();
    sum.convert_to(&mut out, typ, 1.0 / frames.len() as f64, 0.0)
        .map_err(cv)?;
    Ok(out)
}

/// The stereo pairs of a folder, by the names `pairs::find_pairs` accepts,
/// in natural name order.
pub struct FolderSource {
    dir: PathBuf,
    pairs: Vec<(PathBuf, PathBuf)>,
    next: usize,
}

impl FolderSource {
    pub fn open(dir: &Path) -> Result<FolderSource, Error> {
        let pairs = crate::pairs::find_pairs(dir)?;
        Ok(FolderSource {
            dir: dir.to_path_buf(),
            pairs,
            next: 0,
        })
    }

    pub fn pairs(&self) -> &[(PathBuf, PathBuf)] {
        &self.pairs
    }
}

impl CameraSource for FolderSource {
    fn grab(&mut self) -> Result<(Mat, Mat), Error> {
        let Some((l, r)) = self.pairs.get(self.next) else {
            return Err(Error::Camera {
                device: self.dir.display().to_string(),
                message: format!("all {} pairs replayed", self.pairs.len()),
            });
        };
        self.next += 1;
        Ok((
            super::pipeline::read_image(l)?,
            super::pipeline::read_image(r)?,
        ))
    }
}

/// Two USB webcams (V4L2 device paths), at one resolution. A grab latches
/// both sensors first and decodes afterwards, so the two frames are as close
/// in time as the cameras allow without a hardware trigger.
pub struct WebcamPair {
    names: [String; 2],
    caps: [VideoCapture; 2],
    size: (u32, u32),
}

impl WebcamPair {
    pub fn open(left: &str, right: &str, width: u32, height: u32) -> Result<WebcamPair, Error> {
        let open = |dev: &str| -> Result<VideoCapture, Error> {
            let err = |m: String| Error::Camera {
                device: dev.into(),
                message: m,
            };
            if !Path::new(dev).exists() {
                return Err(err("no such device (is the camera plugged in?)".into()));
            }
            let mut cap =
                VideoCapture::from_file(dev, videoio::CAP_V4L2).map_err(|e| err(e.message))?;
            if !cap.is_opened().map_err(cv)? {
                return Err(err("cannot open it as a V4L2 camera".into()));
            }
            cap.set(videoio::CAP_PROP_FRAME_WIDTH, width as f64)
                .map_err(cv)?;
            cap.set(videoio::CAP_PROP_FRAME_HEIGHT, height as f64)
                .map_err(cv)?;
            Ok(cap)
        };
        Ok(WebcamPair {
            names: [left.into(), right.into()],
            caps: [open(left)?, open(right)?],
            size: (width, height),
        })
    }
}

impl CameraSource for WebcamPair {
    fn grab(&mut self) -> Result<(Mat, Mat), Error> {
        for (cap, name) in self.caps.iter_mut().zip(&self.names) {
            if !cap.grab().map_err(cv)? {
                return Err(Error::Camera {
                    device: name.clone(),
                    message: "grab failed".into(),
                });
            }
        }
        let mut out = [Mat::default(), Mat::default()];
        for ((cap, name), img) in self.caps.iter_mut().zip(&self.names).zip(out.iter_mut()) {
            if !cap.retrieve(img, 0).map_err(cv)? || img.empty() {
                return Err(Error::Camera {
                    device: name.clone(),
                    message: "no frame".into(),
                });
            }
            let (w, h) = (img.cols() as u32, img.rows() as u32);
            if (w, h) != self.size {
                return Err(Error::Camera {
                    device: name.clone(),
                    message: format!(
                        "delivers {w}x{h}, not the {}x{} asked for",
                        self.size.0, self.size.1
                    ),
                });
            }
        }
        let [l, r] = out;
        Ok((l, r))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mean_of_grabs_is_per_pixel_and_checks_sizes() {
        use opencv::core::{CV_8UC1, Scalar};
        use opencv::prelude::MatTraitConstManual;
        let frame = |v: &[u8]| Mat::from_slice(v).unwrap().try_clone().unwrap();
        let m = mean_frames(&[
            frame(&[10, 20, 200]),
            frame(&[20, 30, 250]),
            frame(&[30, 40, 255]),
        ])
        .unwrap();
        assert_eq!(m.typ(), CV_8UC1);
        assert_eq!(m.data_typed::<u8>().unwrap(), &[20, 30, 235]);
        let small = Mat::new_rows_cols_with_default(1, 2, CV_8UC1, Scalar::all(0.0)).unwrap();
        assert!(mean_frames(&[frame(&[1, 2, 3]), small]).is_err());
        assert!(mean_frames(&[]).is_err());

        // A source's grab_mean averages its successive grabs.
        struct Ramp(u8);
        impl CameraSource for Ramp {
            fn grab(&mut self) -> Result<(Mat, Mat), Error> {
                self.0 += 10;
                let f = |v: u8| Mat::from_slice(&[v, v]).unwrap().try_clone().unwrap();
                Ok((f(self.0), f(self.0 + 1)))
            }
        }
        let mut src = Ramp(0);
        let (l, r) = src.grab_mean(3).unwrap();
        assert_eq!(l.data_typed::<u8>().unwrap(), &[20, 20]);
        assert_eq!(r.data_typed::<u8>().unwrap(), &[21, 21]);
        assert_eq!(src.0, 30, "three grabs");
    }

    #[test]
    fn a_missing_webcam_is_a_clear_error() {
        let Err(e) = WebcamPair::open(
            "/dev/video-planrun-none",
            "/dev/video-planrun-none2",
            1280,
            720,
        ) else {
            panic!("opened a camera that does not exist");
        };
        let m = e.to_string();
        assert!(
            m.contains("/dev/video-planrun-none") && m.contains("no such device"),
            "{m}"
        );
    }

    #[test]
    fn a_folder_without_pairs_is_a_clear_error() {
        let d = std::env::temp_dir().join(format!("planrun-nopairs-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        std::fs::write(d.join("0000_left.png"), b"x").unwrap();
        let Err(e) = FolderSource::open(&d) else {
            panic!("opened")
        };
        assert!(e.to_string().contains("0000_right.png"), "{e}");
        std::fs::remove_dir_all(&d).unwrap();
    }
}
