//! The simulated stereo camera: a pure-Rust ray caster that renders what the
//! cell's camera would see of a bent specimen, from its own camera model
//! (pinhole with OpenCV's distortion model, two toed-in cameras below the
//! tape). `camera` has the optics and the rig, `scene` the tape (bent per
//! docs/geometry.md by engine's `kinematics::Bend`, lit by a speckle
//! projector beside the cameras), the supply unit and the background,
//! `board` the checkerboards for testing `planrun camera calibrate`. This
//! module makes images: the camera's response (vignetting, optical blur,
//! gamma) and its sensor noise (`render_mean` averages several grabs of one
//! still specimen). A rig's calibration is exactly what a calibration of its
//! cameras should find, in the docs/geometry.md file format.

mod board;
mod camera;
mod scene;

pub use board::{Board, calibration_boards, calibration_boards_n, render_board};
pub use camera::{Camera, Rig, RigGeometry};
pub use scene::{Conditions, Specimen};
pub(crate) use scene::{Scene, Surface, shade, surface_at};

use super::par;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// An 8-bit grey image, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    pub width: u32,
    pub height: u32,
    pub data: Vec<u8>,
}

/// A camera's noiseless image from a function of the pixel, its rows split
/// over the cores (`par`).
fn noiseless(cam: &Camera, grey_at: impl Fn(u32, u32) -> f64 + Sync) -> Vec<f64> {
    let w = cam.width;
    let grey_at = &grey_at;
    par::ranges(cam.height as usize, |rows| {
        rows.flat_map(|v| (0..w).map(move |u| grey_at(u, v as u32)))
            .collect::<Vec<f64>>()
    })
    .concat()
}

/// The lens and the camera's response to a noiseless irradiance image:
/// vignetting, then optical blur, then the output gamma.
fn respond(cam: &Camera, c: &Conditions, mut grey: Vec<f64>) -> Vec<f64> {
    let (w, h) = (cam.width as usize, cam.height as usize);
    if c.vignetting > 0.0 {
        let corner2 = (w * w + h * h) as f64 / 4.0;
        for (i, g) in grey.iter_mut().enumerate() {
            let (x, y) = ((i % w) as f64 - cam.cx, (i / w) as f64 - cam.cy);
            *g *= 1.0 - c.vignetting * (x * x + y * y) / corner2;
        }
    }
    if c.blur_px > 0.0 {
        grey = blur(&grey, w, h, c.blur_px);
    }
    if c.gamma != 1.0 {
        for g in &mut grey {
            *g = 255.0 * (g.max(0.0) / 255.0).powf(1.0 / c.gamma);
        }
    }
    grey
}

/// A separable Gaussian blur (sd in px), the border replicated.
fn blur(img: &[f64], w: usize, h: usize, sd: f64) -> Vec<f64> {
    let r = (3.0 * sd).ceil() as isize;
    let mut k: Vec<f64> = (-r..=r)
        .map(|i| (-0.5 * (i as f64 / sd).powi(2)).exp())
        .collect();
    let sum: f64 = k.iter().sum();
    k.iter_mut().for_each(|x| *x /= sum);
    let pass = |src: &[f64], along_rows: bool| {
        let (n, len) = if along_rows { (h, w) } else { (w, h) };
        let at = |line: usize, j: usize| {
            if along_rows {
                line * w + j
            } else {
                j * w + line
            }
        };
        let mut out = vec![0.0; src.len()];
        for line in 0..n {
            for j in 0..len {
                let mut acc = 0.0;
                for (t, &kt) in k.iter().enumerate() {
                    let jj = (j as isize + t as isize - r).clamp(0, len as isize - 1) as usize;
                    acc += kt * src[at(line, jj)];
                }
                out[at(line, j)] = acc;
            }
        }
        out
    };
    pass(&pass(img, true), false)
}

/// One grab of a noiseless image: sensor noise, rounded to 8 bits. Each
/// row's noise has its own seed, so the image does not depend on threads.
fn grab(width: u32, grey: &[f64], seed: u64, noise_sd: f64) -> Image {
    let w = width as usize;
    let mut data = vec![0u8; grey.len()];
    for (v, (out, g)) in data.chunks_mut(w).zip(grey.chunks(w)).enumerate() {
        let mut rng =
            ChaCha8Rng::seed_from_u64(seed ^ (v as u64).wrapping_mul(0x2545_F491_4F6C_DD1D));
        for (px, &g) in out.iter_mut().zip(g) {
            let z: f64 = StandardNormal.sample(&mut rng);
            *px = (g + noise_sd * z).round().clamp(0.0, 255.0) as u8;
        }
    }
    Image {
        width,
        height: (grey.len() / w.max(1)) as u32,
        data,
    }
}

/// The noise seed of grab `g` of camera `camera` of the specimen `seed`.
/// Test sets number their cases with consecutive seeds, so a plain seed + g
/// would give case k's grabs 1..4 to case k + 1 as its grabs 0..3, and
/// neighbouring cases' errors would go together. Mixed, no two (seed,
/// camera, grab) share a stream.
pub fn grab_seed(seed: u64, camera: u64, g: u64) -> u64 {
    splitmix64(splitmix64(seed ^ camera.rotate_left(32)).wrapping_add(g))
}

/// SplitMix64's step: a bijection that spreads neighbouring inputs apart.
fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// An image from a function of the pixel (its noiseless grey value), with
/// sensor noise.
fn render_rows(
    cam: &Camera,
    seed: u64,
    noise_sd: f64,
    grey_at: impl Fn(u32, u32) -> f64 + Sync,
) -> Image {
    grab(cam.width, &noiseless(cam, grey_at), seed, noise_sd)
}

/// The scene of a specimen as the rig's cameras see it: its textures
/// limited to the left camera's pixel on the tape's middle.
pub(crate) fn scene_for(rig: &Rig, s: &Specimen) -> Scene {
    let middle = nalgebra::Vector3::new(s.length_mm / 2.0, 0.0, 0.0);
    let texel_mm = (rig.left.center() - middle).norm() / rig.left.fx;
    Scene::new(s).with_texel(texel_mm)
}

fn render_noiseless(rig: &Rig, cam: &Camera, s: &Specimen, c: &Conditions) -> Vec<f64> {
    let scene = scene_for(rig, s);
    let grey = noiseless(cam, |u, v| shade(rig, &scene, c, cam, u as f64, v as f64));
    respond(cam, c, grey)
}

/// Renders one camera's image of a specimen.
pub fn render(rig: &Rig, cam: &Camera, s: &Specimen, c: &Conditions, seed: u64) -> Image {
    grab(
        cam.width,
        &render_noiseless(rig, cam, s, c),
        seed,
        c.noise_sd,
    )
}

/// Renders the left and right images of a specimen.
pub fn render_pair(rig: &Rig, s: &Specimen, c: &Conditions, seed: u64) -> (Image, Image) {
    render_mean(rig, s, c, seed, 1)
}

/// A camera's noiseless image of a scene after the lens and the camera's
/// response, before the sensor's noise and 8-bit rounding: what every grab
/// of a still specimen shares.
#[derive(Debug, Clone, PartialEq)]
pub struct Noiseless {
    pub width: u32,
    pub height: u32,
    pub grey: Vec<f32>,
}

impl Noiseless {
    /// The mean of `grabs` grabs of this image, each with its own sensor
    /// noise (grab g draws with [`grab_seed`]), rounded to 8 bits as a camera
    /// source's mean is.
    pub fn grab_mean(&self, seed: u64, camera: u64, noise_sd: f64, grabs: u32) -> Image {
        let n = grabs.max(1);
        let grey: Vec<f64> = self.grey.iter().map(|&g| g as f64).collect();
        let mut sum = vec![0u32; grey.len()];
        let mut last = None;
        for g in 0..n as u64 {
            let img = grab(self.width, &grey, grab_seed(seed, camera, g), noise_sd);
            for (a, &b) in sum.iter_mut().zip(&img.data) {
                *a += b as u32;
            }
            last = Some(img);
        }
        let mut img = last.expect("at least one grab");
        if n > 1 {
            for (px, &a) in img.data.iter_mut().zip(&sum) {
                *px = ((a + n / 2) / n) as u8;
            }
        }
        img
    }
}

/// The left and right cameras' noiseless images of a specimen. The scene
/// is traced once per camera, however many grabs are drawn from it.
pub fn render_noiseless_pair(rig: &Rig, s: &Specimen, c: &Conditions) -> (Noiseless, Noiseless) {
    let one = |cam: &Camera| Noiseless {
        width: cam.width,
        height: cam.height,
        grey: render_noiseless(rig, cam, s, c)
            .into_iter()
            .map(|g| g as f32)
            .collect(),
    };
    (one(&rig.left), one(&rig.right))
}

/// The mean of `grabs` renderings of one still specimen, each with its own
/// sensor noise, rounded to 8 bits as a camera source's mean is (see
/// `Noiseless::grab_mean`; the right camera's seeds differ from the left's).
pub fn render_mean(
    rig: &Rig,
    s: &Specimen,
    cond: &Conditions,
    seed: u64,
    grabs: u32,
) -> (Image, Image) {
    let (l, r) = render_noiseless_pair(rig, s, cond);
    grab_pair(&l, &r, cond.noise_sd, seed, grabs)
}

/// The mean of `grabs` grabs of a noiseless pair (the seeds as
/// `render_mean` draws them).
pub fn grab_pair(
    l: &Noiseless,
    r: &Noiseless,
    noise_sd: f64,
    seed: u64,
    grabs: u32,
) -> (Image, Image) {
    (
        l.grab_mean(seed, 0, noise_sd, grabs),
        r.grab_mean(seed, 0x5EED, noise_sd, grabs),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The noise of a mean of grabs, as f64 deviations from the flat grey.
    fn noise(img: &Noiseless, seed: u64, camera: u64) -> Vec<f64> {
        img.grab_mean(seed, camera, 8.0, 4)
            .data
            .iter()
            .map(|&p| p as f64 - 128.0)
            .collect()
    }

    fn correlation(a: &[f64], b: &[f64]) -> f64 {
        let dot = |x: &[f64], y: &[f64]| x.iter().zip(y).map(|(p, q)| p * q).sum::<f64>();
        dot(a, b) / (dot(a, a) * dot(b, b)).sqrt()
    }

    #[test]
    fn neighbouring_seeds_and_the_two_cameras_draw_independent_noise() {
        let flat = Noiseless {
            width: 64,
            height: 64,
            grey: vec![128.0; 64 * 64],
        };
        let base = noise(&flat, 1000, 0);
        // 4096 pixels: an independent pair's correlation has an sd of 1/64.
        for (seed, camera) in [(1001, 0), (1003, 0), (1000, 0x5EED), (1001, 0x5EED)] {
            let r = correlation(&base, &noise(&flat, seed, camera));
            assert!(
                r.abs() < 0.08,
                "seed {seed} camera {camera:#x}: correlation {r:.3}"
            );
        }
        // The same seed and camera draw the same noise.
        assert_eq!(base, noise(&flat, 1000, 0));
    }
}
