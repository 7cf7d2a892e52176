//! Where stereo pairs come from: the `CameraSource` port (grab one
//! synchronised pair, or the mean of several of a still specimen), a source
//! that replays pairs from a folder, and two USB webcams through V4L2 (the
//! paper's first setup), read directly rather than through OpenCV's videoio,
//! which would load FFmpeg and GStreamer into every planrun command.

use crate::Error;
use crate::cvmat::cv;
use opencv::core::{Mat, MatTraitConst};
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

/// Two USB webcams (V4L2 device paths), at one resolution, read as grey.
/// A grab takes both cameras' next frames first and converts them
/// afterwards, so the two frames are as close in time as the cameras allow
/// without a hardware trigger.
pub struct WebcamPair {
    cams: [Webcam; 2],
}

/// One V4L2 camera streaming through memory-mapped buffers. The device is
/// kept open for as long as its stream runs.
struct Webcam {
    name: String,
    stream: v4l::io::mmap::Stream<'static>,
    format: FrameFormat,
    _device: v4l::Device,
}

/// The pixel formats asked of a webcam, in this order: YUYV carries the
/// grey itself (its Y samples); MJPEG is what most webcams send at 1280x720
/// and above at full frame rate.
const FORMATS: [&[u8; 4]; 2] = [b"YUYV", b"MJPG"];

/// How long a grab waits for a frame before it gives up.
const GRAB_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(5);

impl Webcam {
    fn open(dev: &str, width: u32, height: u32) -> Result<Webcam, Error> {
        use v4l::capability::Flags;
        use v4l::video::Capture;
        let err = |m: String| Error::Camera {
            device: dev.into(),
            message: m,
        };
        if !Path::new(dev).exists() {
            return Err(err("no such device (is the camera plugged in?)".into()));
        }
        let device =
            v4l::Device::with_path(dev).map_err(|e| err(format!("cannot open it: {e}")))?;
        let caps = device
            .query_caps()
            .map_err(|e| err(format!("not a V4L2 camera ({e})")))?;
        if !caps
            .capabilities
            .contains(Flags::VIDEO_CAPTURE | Flags::STREAMING)
        {
            return Err(err(format!(
                "{} ({}) is not a V4L2 capture device that streams (a webcam's \
                 second node carries only metadata: try the camera's other /dev/video)",
                caps.card, caps.driver
            )));
        }
        let mut offered = Vec::new();
        let mut chosen = None;
        for fourcc in FORMATS {
            let asked = v4l::Format::new(width, height, v4l::FourCC::new(fourcc));
            let got = device
                .set_format(&asked)
                .map_err(|e| err(format!("cannot set its format: {e}")))?;
            offered.push(format!("{} {}x{}", got.fourcc, got.width, got.height));
            if got.fourcc.repr == *fourcc && (got.width, got.height) == (width, height) {
                chosen = Some(FrameFormat {
                    fourcc: *fourcc,
                    width,
                    height,
                    stride: got.stride,
                });
                break;
            }
        }
        let Some(format) = chosen else {
            return Err(err(format!(
                "delivers neither YUYV nor MJPEG at {width}x{height} (asked, it gave: {}); \
                 choose a size it offers (v4l2-ctl --list-formats-ext)",
                offered.join(", ")
            )));
        };
        let mut stream =
            v4l::io::mmap::Stream::with_buffers(&device, v4l::buffer::Type::VideoCapture, 4)
                .map_err(|e| err(format!("cannot map its buffers: {e}")))?;
        stream.set_timeout(GRAB_TIMEOUT);
        Ok(Webcam {
            name: dev.into(),
            stream,
            format,
            _device: device,
        })
    }

    /// The next complete frame's bytes (frames the driver marks as damaged
    /// are skipped).
    fn next_frame(&mut self) -> Result<Vec<u8>, Error> {
        use v4l::io::traits::CaptureStream;
        for _ in 0..5 {
            let (buf, meta) = self.stream.next().map_err(|e| Error::Camera {
                device: self.name.clone(),
                message: format!("grab failed: {e}"),
            })?;
            if !meta.flags.contains(v4l::buffer::Flags::ERROR) {
                let used = (meta.bytesused as usize).min(buf.len());
                return Ok(buf[..used].to_vec());
            }
        }
        Err(Error::Camera {
            device: self.name.clone(),
            message: "5 damaged frames in a row".into(),
        })
    }
}

impl WebcamPair {
    pub fn open(left: &str, right: &str, width: u32, height: u32) -> Result<WebcamPair, Error> {
        Ok(WebcamPair {
            cams: [
                Webcam::open(left, width, height)?,
                Webcam::open(right, width, height)?,
            ],
        })
    }
}

impl CameraSource for WebcamPair {
    fn grab(&mut self) -> Result<(Mat, Mat), Error> {
        let [l, r] = &mut self.cams;
        let raw = [l.next_frame()?, r.next_frame()?];
        let mut out = Vec::with_capacity(2);
        for (cam, bytes) in self.cams.iter().zip(&raw) {
            let f = &cam.format;
            let grey = frame_to_grey(f, bytes).map_err(|message| Error::Camera {
                device: cam.name.clone(),
                message,
            })?;
            out.push(crate::pipeline::mat_of(f.width, f.height, 1, &grey)?);
        }
        let r = out.pop().expect("two frames");
        let l = out.pop().expect("two frames");
        Ok((l, r))
    }
}

/// How a camera lays out its frames: the V4L2 pixel format, the size, and
/// the bytes per row (for the uncompressed formats).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FrameFormat {
    pub fourcc: [u8; 4],
    pub width: u32,
    pub height: u32,
    pub stride: u32,
}

/// A camera frame's 8-bit grey pixels, row after row. YUYV: its Y samples;
/// MJPEG: the JPEG's luma (Y) plane, the grey of BT.601 that OpenCV's
/// BGR-to-grey conversion approximates; GREY: as it is.
pub fn frame_to_grey(f: &FrameFormat, data: &[u8]) -> Result<Vec<u8>, String> {
    let (w, h) = (f.width as usize, f.height as usize);
    if w == 0 || h == 0 {
        return Err(format!("a frame of {w}x{h}"));
    }
    let rows = |bytes_per_px: usize, take: fn(&[u8]) -> Vec<u8>| {
        let stride = (f.stride as usize).max(w * bytes_per_px);
        if data.len() < stride * (h - 1) + w * bytes_per_px {
            return Err(format!(
                "a {w}x{h} frame of {} bytes is short ({} expected)",
                data.len(),
                stride * h
            ));
        }
        Ok((0..h)
            .flat_map(|y| take(&data[y * stride..y * stride + w * bytes_per_px]))
            .collect())
    };
    match &f.fourcc {
        b"YUYV" => rows(2, |row| row.iter().step_by(2).copied().collect()),
        b"GREY" => rows(1, |row| row.to_vec()),
        b"MJPG" | b"JPEG" => {
            use zune_jpeg::zune_core::{
                bytestream::ZCursor, colorspace::ColorSpace, options::DecoderOptions,
            };
            let opts = DecoderOptions::default().jpeg_set_out_colorspace(ColorSpace::Luma);
            let mut dec = zune_jpeg::JpegDecoder::new_with_options(ZCursor::new(data), opts);
            let px = dec
                .decode()
                .map_err(|e| format!("cannot decode its MJPEG frame: {e}"))?;
            let info = dec.info().ok_or("an MJPEG frame without a header")?;
            if (info.width as usize, info.height as usize) != (w, h) || px.len() != w * h {
                return Err(format!(
                    "an MJPEG frame of {}x{}, not the {w}x{h} set",
                    info.width, info.height
                ));
            }
            Ok(px)
        }
        other => Err(format!(
            "frames in {} cannot be read as grey",
            String::from_utf8_lossy(other)
        )),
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
    fn a_device_that_is_no_camera_is_a_clear_error() {
        let Err(e) = WebcamPair::open("/dev/null", "/dev/null", 1280, 720) else {
            panic!("opened /dev/null as a camera");
        };
        let m = e.to_string();
        assert!(
            m.contains("/dev/null") && m.contains("not a V4L2 camera"),
            "{m}"
        );
    }

    fn format(fourcc: &[u8; 4], width: u32, height: u32, stride: u32) -> FrameFormat {
        FrameFormat {
            fourcc: *fourcc,
            width,
            height,
            stride,
        }
    }

    #[test]
    fn yuyv_frames_give_their_y_samples_row_by_row() {
        // 2x2 pixels, rows padded to 6 bytes: Y0 U Y1 V, then 2 bytes of padding.
        let data = [10, 128, 20, 128, 0, 0, 30, 99, 40, 77, 0, 0];
        let grey = frame_to_grey(&format(b"YUYV", 2, 2, 6), &data).unwrap();
        assert_eq!(grey, [10, 20, 30, 40]);
        // Without padding (stride 0: the driver left it unset).
        let grey = frame_to_grey(&format(b"YUYV", 2, 1, 0), &data[..4]).unwrap();
        assert_eq!(grey, [10, 20]);
        let short = frame_to_grey(&format(b"YUYV", 2, 2, 6), &data[..8]).unwrap_err();
        assert!(short.contains("short"), "{short}");
        let other = frame_to_grey(&format(b"NV12", 2, 2, 2), &data).unwrap_err();
        assert!(other.contains("NV12"), "{other}");
    }

    #[test]
    fn mjpeg_frames_give_their_luma() {
        use ::image::ImageEncoder;
        use ::image::codecs::jpeg::JpegEncoder;
        let (w, h) = (32u32, 16u32);
        // A colour frame of one colour: its grey is BT.601's luma,
        // 0.299 R + 0.587 G + 0.114 B = 124.2 for (200, 100, 50).
        let rgb: Vec<u8> = (0..w * h).flat_map(|_| [200u8, 100, 50]).collect();
        let mut jpeg = Vec::new();
        JpegEncoder::new_with_quality(&mut jpeg, 95)
            .write_image(&rgb, w, h, ::image::ExtendedColorType::Rgb8)
            .unwrap();
        let grey = frame_to_grey(&format(b"MJPG", w, h, 0), &jpeg).unwrap();
        assert_eq!(grey.len(), (w * h) as usize);
        assert!(grey.iter().all(|&g| g.abs_diff(124) <= 1), "{grey:?}");
        // A horizontal ramp keeps its shape.
        let ramp: Vec<u8> = (0..w * h).map(|i| (i % w * 8) as u8).collect();
        let mut jpeg = Vec::new();
        JpegEncoder::new_with_quality(&mut jpeg, 100)
            .write_image(&ramp, w, h, ::image::ExtendedColorType::L8)
            .unwrap();
        let grey = frame_to_grey(&format(b"MJPG", w, h, 0), &jpeg).unwrap();
        let worst = grey.iter().zip(&ramp).map(|(a, b)| a.abs_diff(*b)).max();
        assert!(worst <= Some(3), "{worst:?}");
        // A frame of another size than the one set is refused.
        let e = frame_to_grey(&format(b"MJPG", w, 2 * h, 0), &jpeg).unwrap_err();
        assert!(e.contains("32x16"), "{e}");
        let e = frame_to_grey(&format(b"MJPG", w, h, 0), &jpeg[..20]).unwrap_err();
        assert!(e.contains("MJPEG"), "{e}");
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
