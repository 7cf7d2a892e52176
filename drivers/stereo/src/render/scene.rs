//! What the simulated camera sees: the bent tape (a slab of some thickness
//! whose bend is a finite radius, with fibre texture, cut edges and a glossy
//! face), the supply unit's block and the background (both may be dark and
//! textured), lit by the speckle projector and ambient light. `trace` finds
//! the surface a ray meets, `shade` the grey a pixel integrates.

use super::camera::{Camera, Rig};
use crate::fit::P3;
use engine::kinematics::Bend;
use nalgebra::{Point3, UnitQuaternion};

/// A specimen as the camera sees it: one bend of a straight tape.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Specimen {
    pub bend: Bend,
    /// The tape's length from the clamp edge, mm.
    pub length_mm: f64,
    pub width_mm: f64,
    /// The tape's thickness. Its mid-surface is the supply frame's z = 0
    /// (docs/geometry.md): the camera sees the face at -thickness/2 and the
    /// cut edges.
    pub thickness_mm: f64,
    /// The bend's radius (of the mid-surface): the tape curves over
    /// radius·|β| of its length instead of folding sharply. Its flat sides
    /// stay in the sharp fold's planes, so (l, α, β) remain the truth.
    pub radius_mm: f64,
}

impl Specimen {
    /// A tape of no thickness folded sharply (the rendered accuracy sets).
    pub fn sharp(bend: Bend, length_mm: f64, width_mm: f64) -> Specimen {
        Specimen {
            bend,
            length_mm,
            width_mm,
            thickness_mm: 0.0,
            radius_mm: 0.0,
        }
    }
}

/// Image conditions: the materials, the light and the camera's response.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Conditions {
    /// Sensor noise, grey levels (sd).
    pub noise_sd: f64,
    /// Reflectance of the black tape, of the supply unit, of the background.
    pub tape_albedo: f64,
    pub supply_albedo: f64,
    pub background_albedo: f64,
    /// Light other than the projector's, as a fraction of the projector's.
    pub ambient: f64,
    /// Exposure: set for the black tape, so brighter things saturate.
    pub exposure: f64,
    /// The projected pattern's contrast (1: the projector's; 0: uniform light).
    pub speckle_contrast: f64,
    /// Shifts the pattern's threshold: > 0 gives more and larger bright
    /// dots, < 0 fewer and smaller ones.
    pub speckle_fill: f64,
    /// The tape face's specular reflection of the projector (0: matte) and
    /// its Phong exponent.
    pub specular: f64,
    pub shininess: f64,
    /// The fibres' streaks along the tape: relative albedo variation.
    pub fibre: f64,
    /// The cut edges' albedo relative to the face's.
    pub edge_albedo: f64,
    /// Texture on the supply unit and the background: relative albedo variation.
    pub clutter: f64,
    /// The background plane's height above the tape (z, mm).
    pub background_z_mm: f64,
    /// Optical blur (Gaussian sd, px); 0 for none.
    pub blur_px: f64,
    /// Vignetting: the relative fall-off of light at the image's corners.
    pub vignetting: f64,
    /// The camera's output gamma (grey ∝ irradiance^(1/gamma)); 1 is linear.
    pub gamma: f64,
}

impl Default for Conditions {
    fn default() -> Self {
        Conditions {
            noise_sd: 2.0,
            tape_albedo: 0.22,
            supply_albedo: 0.65,
            background_albedo: 0.9,
            ambient: 0.12,
            exposure: 2.5,
            speckle_contrast: 1.0,
            speckle_fill: 0.0,
            specular: 0.0,
            shininess: 50.0,
            fibre: 0.0,
            edge_albedo: 1.0,
            clutter: 0.0,
            background_z_mm: 200.0,
            blur_px: 0.0,
            vignetting: 0.0,
            gamma: 1.0,
        }
    }
}

fn hash(i: i64, j: i64, seed: u64) -> f64 {
    let mut h = (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (j as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
        ^ seed.wrapping_mul(0x1656_67B1_9E37_79F9);
    h ^= h >> 33;
    h = h.wrapping_mul(0xFF51_AFD7_ED55_8CCD);
    h ^= h >> 33;
    (h >> 11) as f64 / (1u64 << 53) as f64
}

/// Smooth value noise in [0, 1] on a unit lattice.
fn value_noise(u: f64, v: f64, seed: u64) -> f64 {
    let (i, j) = (u.floor(), v.floor());
    let (fu, fv) = (u - i, v - j);
    let s = |t: f64| t * t * (3.0 - 2.0 * t);
    let (su, sv) = (s(fu), s(fv));
    let (i, j) = (i as i64, j as i64);
    let a = hash(i, j, seed) * (1.0 - su) + hash(i + 1, j, seed) * su;
    let b = hash(i, j + 1, seed) * (1.0 - su) + hash(i + 1, j + 1, seed) * su;
    a * (1.0 - sv) + b * sv
}

/// The projected pattern: value noise, contrast-stretched into dots. `cells`
/// is a camera pixel's size in dots: dots finer than a pixel are averaged
/// over it (about cells² of them: the contrast falls as 1/cells, the
/// pattern coarsens to the pixel).
fn speckle(u: f64, v: f64, c: &Conditions, cells: f64) -> f64 {
    let k = cells.max(1.0);
    let n = value_noise(u / k, v / k, 7);
    let p = ((n - 0.5 + c.speckle_fill) * 1.8 + 0.5).clamp(0.0, 1.0);
    0.5 + c.speckle_contrast * (p - 0.5) / k
}

/// A texture's albedo factor at a surface position (mm), 1 ± `amount`.
fn textured(amount: f64, u: f64, v: f64, seed: u64) -> f64 {
    if amount == 0.0 {
        return 1.0;
    }
    1.0 + amount * (2.0 * value_noise(u, v, seed) - 1.0)
}

/// The supply unit's block: behind the clamp edge, around the tape.
const SUPPLY_MIN: [f64; 3] = [-90.0, -50.0, -25.0];
const SUPPLY_MAX: [f64; 3] = [0.0, 50.0, 25.0];

fn hit_box(o: &P3, d: &P3) -> Option<(f64, P3)> {
    let (mut t0, mut t1) = (1e-6, f64::INFINITY);
    let mut normal = P3::zeros();
    for k in 0..3 {
        if d[k].abs() < 1e-12 {
            if o[k] < SUPPLY_MIN[k] || o[k] > SUPPLY_MAX[k] {
                return None;
            }
            continue;
        }
        let (a, b) = ((SUPPLY_MIN[k] - o[k]) / d[k], (SUPPLY_MAX[k] - o[k]) / d[k]);
        let (near, far) = if a < b { (a, b) } else { (b, a) };
        if near > t0 {
            t0 = near;
            normal = P3::zeros();
            normal[k] = 1.0;
        }
        t1 = t1.min(far);
    }
    (t0 <= t1 && t0 > 1e-6).then_some((t0, normal))
}

/// A specimen's geometry, computed once per image.
pub(crate) struct Scene {
    c: P3,
    m: P3,
    /// The bending line's direction.
    d: P3,
    n2: P3,
    /// The free side's rotation, and its inverse: bent points back to the
    /// flat tape.
    bend: UnitQuaternion<f64>,
    unbend: UnitQuaternion<f64>,
    length_mm: f64,
    half_width_mm: f64,
    half_t: f64,
    /// The flat sides end this far from the bending line (the radius's
    /// tangent length).
    h: f64,
    /// How much less far along the tape the free side's material lies than
    /// in a sharp fold (the arc is shorter than its two tangents).
    shift: f64,
    beta: f64,
    radius: f64,
    /// The seen face's arc: its axis point, its radius and the axis's side
    /// (+1 above the tape, for β > 0).
    axis: P3,
    arc_r: f64,
    sense: f64,
    /// The size of a camera pixel on the tape (mm; 0 for no limit): the
    /// textures finer than it are drawn as a camera sees them, averaged
    /// over it (`with_texel`).
    texel_mm: f64,
}

impl Scene {
    pub(crate) fn new(s: &Specimen) -> Scene {
        let b = &s.bend;
        let beta = b.beta_deg.to_radians();
        let half_t = s.thickness_mm.max(0.0) / 2.0;
        // A tape cannot bend tighter than its own thickness.
        let radius = s.radius_mm.max(half_t);
        let h = radius * (beta.abs() / 2.0).tan();
        let sense = if beta >= 0.0 { 1.0 } else { -1.0 };
        let c = b.line_point().coords;
        let m = b.free_direction();
        Scene {
            c,
            m,
            d: b.line_direction().into_inner(),
            n2: b.free_normal(),
            bend: b.rotation(beta),
            unbend: b.rotation(beta).inverse(),
            length_mm: s.length_mm,
            half_width_mm: s.width_mm / 2.0,
            half_t,
            h,
            shift: radius * beta.abs() - 2.0 * h,
            beta,
            radius,
            axis: c - h * m + sense * radius * P3::z(),
            arc_r: radius + sense * half_t,
            sense,
            texel_mm: 0.0,
        }
    }

    /// The scene as seen by cameras whose pixel is `texel_mm` on the tape.
    /// A sensor pixel integrates the light on its area after the lens has
    /// blurred it, so texture finer than a pixel reaches the image only as
    /// its average: weaker and coarser. Point samples of it would alias,
    /// differently in the two cameras, into a texture no camera sees. One
    /// size for the whole scene keeps the texture the same in both cameras.
    pub(crate) fn with_texel(mut self, texel_mm: f64) -> Scene {
        self.texel_mm = texel_mm.max(0.0);
        self
    }

    /// Whether a flat-tape point (x, y in the supply frame) is tape.
    fn on_tape(&self, p: &P3) -> bool {
        p.x >= 0.0 && p.x <= self.length_mm && p.y.abs() <= self.half_width_mm
    }
}

/// What a ray meets first.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Surface {
    FixedSide,
    FreeSide,
    /// The curved tape between the sides, and the tape's cut edges.
    Bend,
    Edge,
    Supply,
    Background,
}

/// A ray's first surface: its distance, albedo and unit normal, whether it
/// is the tape's glossy face, and which surface.
#[derive(Debug, Clone, Copy)]
struct Hit {
    t: f64,
    albedo: f64,
    normal: P3,
    glossy: bool,
    what: Surface,
}

/// The fibre streaks' width across the tape (mm).
const FIBRE_MM: f64 = 0.35;

/// The tape face's albedo at a flat-tape point: its fibres run along x.
/// Streaks finer than a pixel (`texel_mm`) are averaged over it: across
/// n of them the variation falls as 1/√n.
fn face_albedo(c: &Conditions, flat: &P3, texel_mm: f64) -> f64 {
    let width = FIBRE_MM.max(texel_mm);
    let amount = c.fibre * (FIBRE_MM / width).sqrt();
    c.tape_albedo * textured(amount, flat.x / 25.0, flat.y / width, 11)
}

/// A ray's hits with the tape's thickness edges in a side's flat frame (the
/// ray already in it): the long edges y = ±w/2 and the free end.
fn edge_hits(s: &Scene, o: &P3, d: &P3, keep: &dyn Fn(&P3) -> bool) -> Option<(f64, P3)> {
    let mut best: Option<(f64, P3)> = None;
    let mut try_plane = |k: usize, at: f64, normal: P3| {
        if d[k].abs() < 1e-12 {
            return;
        }
        let t = (at - o[k]) / d[k];
        let p = o + d * t;
        let inside = p.z.abs() <= s.half_t
            && (k == 1 || p.y.abs() <= s.half_width_mm)
            && (k == 0 || (p.x >= 0.0 && p.x <= s.length_mm));
        if t > 1e-6 && inside && keep(&p) && best.is_none_or(|(bt, _)| t < bt) {
            best = Some((t, normal));
        }
    };
    try_plane(1, s.half_width_mm, P3::y());
    try_plane(1, -s.half_width_mm, P3::y());
    try_plane(0, s.length_mm, P3::x());
    best
}

/// The seen face's arc along the bending line: distance and normal of a
/// ray's hit, and the flat-tape point it is.
fn arc_hit(s: &Scene, o: &P3, d: &P3) -> Option<(f64, P3, P3)> {
    if s.arc_r <= 1e-9 || s.beta == 0.0 {
        return None;
    }
    let along = s.d;
    let rel = o - s.axis;
    let op = rel - along * rel.dot(&along);
    let dp = d - along * d.dot(&along);
    let (a, b, cc) = (
        dp.dot(&dp),
        2.0 * op.dot(&dp),
        op.dot(&op) - s.arc_r * s.arc_r,
    );
    let disc = b * b - 4.0 * a * cc;
    if a < 1e-12 || disc < 0.0 {
        return None;
    }
    let v0 = -s.sense * P3::z();
    let mut best: Option<(f64, P3, P3)> = None;
    for t in [
        (-b - disc.sqrt()) / (2.0 * a),
        (-b + disc.sqrt()) / (2.0 * a),
    ] {
        if t <= 1e-6 || best.is_some() {
            continue;
        }
        let v = (op + dp * t) / s.arc_r;
        // The angle turned from the fixed side's tangent point, about -d as β.
        let turned = v0.cross(&v).dot(&-along).atan2(v0.dot(&v));
        let frac = turned / s.beta;
        if !(0.0..=1.0).contains(&frac) {
            continue;
        }
        let p = o + d * t;
        let u_flat = -s.h + s.radius * s.beta.abs() * frac;
        let flat = s.c + s.m * u_flat + along * (p - s.c).dot(&along);
        if s.on_tape(&flat) {
            best = Some((t, v, flat));
        }
    }
    best
}

/// The nearest surface along a ray.
fn trace(s: &Scene, c: &Conditions, o: &P3, d: &P3) -> Option<Hit> {
    let (cpt, m) = (s.c, s.m);
    let mut best: Option<Hit> = None;
    let mut take = |t: f64, albedo: f64, normal: P3, glossy: bool, what: Surface| {
        if t > 1e-6 && best.is_none_or(|b| t < b.t) {
            best = Some(Hit {
                t,
                albedo,
                normal,
                glossy,
                what,
            });
        }
    };
    if d.z.abs() > 1e-12 {
        let t = (-s.half_t - o.z) / d.z;
        let p = o + d * t;
        if s.on_tape(&p) && (p - cpt).dot(&m) <= -s.h {
            take(
                t,
                face_albedo(c, &p, s.texel_mm),
                P3::z(),
                true,
                Surface::FixedSide,
            );
        }
    }
    let n2 = s.n2;
    let den = d.dot(&n2);
    if den.abs() > 1e-12 {
        let t = (cpt - n2 * s.half_t - o).dot(&n2) / den;
        let p = o + d * t;
        let flat = cpt + s.unbend * (p - cpt);
        let u = (flat - cpt).dot(&m);
        let material = flat + m * s.shift;
        if s.on_tape(&material) && u > s.h {
            take(
                t,
                face_albedo(c, &material, s.texel_mm),
                n2,
                true,
                Surface::FreeSide,
            );
        }
    }
    if let Some((t, n, flat)) = arc_hit(s, o, d) {
        take(t, face_albedo(c, &flat, s.texel_mm), n, true, Surface::Bend);
    }
    if s.half_t > 0.0 {
        let edge = c.tape_albedo * c.edge_albedo;
        let fixed = |p: &P3| (p - cpt).dot(&m) <= -s.h;
        if let Some((t, n)) = edge_hits(s, o, d, &fixed) {
            take(t, edge, n, false, Surface::Edge);
        }
        // The free side's edges, in its flat frame (its material shifted).
        let (of, df) = (cpt + s.unbend * (o - cpt) + m * s.shift, s.unbend * d);
        let free = |p: &P3| (p - m * s.shift - cpt).dot(&m) > s.h;
        if let Some((t, n)) = edge_hits(s, &of, &df, &free) {
            take(t, edge, s.bend * n, false, Surface::Edge);
        }
    }
    if let Some((t, n)) = hit_box(o, d) {
        let p = o + d * t;
        let texture = textured(c.clutter, p.x / 4.0 + p.z / 4.0, p.y / 4.0, 3);
        take(t, c.supply_albedo * texture, n, false, Surface::Supply);
    }
    if d.z > 1e-12 {
        let t = (c.background_z_mm - o.z) / d.z;
        let p = o + d * t;
        let texture = textured(c.clutter, p.x / 6.0, p.y / 6.0, 5);
        take(
            t,
            c.background_albedo * texture,
            P3::z(),
            false,
            Surface::Background,
        );
    }
    best
}

/// The surface the ray through a pixel position meets first.
pub(crate) fn surface_at(
    s: &Scene,
    c: &Conditions,
    cam: &Camera,
    u: f64,
    v: f64,
) -> Option<Surface> {
    trace(s, c, &cam.center(), &cam.ray(u, v)).map(|h| h.what)
}

/// A camera's noiseless irradiance at a pixel position, in grey levels
/// before the camera's response (not rounded): the mean over 2x2 samples,
/// since a sensor pixel integrates the light on its area, and the speckle
/// must not alias differently in the two cameras.
pub(crate) fn shade(rig: &Rig, s: &Scene, c: &Conditions, cam: &Camera, u: f64, v: f64) -> f64 {
    let proj_inv = rig.projector.inverse();
    let proj_center = rig.projector.translation.vector;
    let o = cam.center();
    let mut grey = 0.0;
    for k in 0..4 {
        let (du, dv) = ((k % 2) as f64 * 0.5 - 0.25, (k / 2) as f64 * 0.5 - 0.25);
        let d = cam.ray(u + du, v + dv);
        if let Some(hit) = trace(s, c, &o, &d) {
            let p = o + d * hit.t;
            let q = proj_inv.transform_point(&Point3::from(p));
            let to_light = proj_center - p;
            let dist = to_light.norm();
            let cos = hit.normal.dot(&to_light).abs() / dist;
            let pattern = if q.z > 0.0 {
                speckle(
                    q.x / q.z / rig.speckle_cell,
                    q.y / q.z / rig.speckle_cell,
                    c,
                    s.texel_mm / (rig.speckle_cell * q.z),
                )
            } else {
                0.0
            };
            let falloff = (520.0 / dist).powi(2);
            let diffuse = hit.albedo * (c.ambient + (1.0 - c.ambient) * pattern * cos * falloff);
            let glint = if hit.glossy && c.specular > 0.0 {
                // Phong: the projector's light mirrored towards this camera.
                let half = (to_light / dist - d).normalize();
                let n_h = hit.normal.dot(&half).abs();
                c.specular * n_h.powf(c.shininess) * pattern * falloff
            } else {
                0.0
            };
            grey += 0.25 * 255.0 * c.exposure * (diffuse + glint);
        }
    }
    grey
}

#[cfg(test)]
mod tests {
    use super::super::render;
    use super::*;

    fn specimen(beta_deg: f64, thickness_mm: f64, radius_mm: f64) -> Specimen {
        Specimen {
            bend: Bend {
                l_mm: 60.0,
                alpha_deg: 10.0,
                beta_deg,
            },
            length_mm: 120.0,
            width_mm: 30.0,
            thickness_mm,
            radius_mm,
        }
    }

    /// The first hit of the ray from the left camera through a supply-frame point.
    fn hit_towards(s: &Specimen, p: P3) -> Hit {
        let rig = Rig::standard();
        let o = rig.left.center();
        let d = (p - o).normalize();
        trace(&Scene::new(s), &Conditions::default(), &o, &d).unwrap()
    }

    #[test]
    fn fibre_streaks_finer_than_a_pixel_reach_it_averaged() {
        let c = Conditions {
            fibre: 0.3,
            ..Conditions::default()
        };
        // The albedo's sd across the tape at a pixel of `texel` mm.
        let sd = |texel: f64| {
            let a: Vec<f64> = (0..4000)
                .map(|i| face_albedo(&c, &P3::new(10.0, -15.0 + i as f64 * 0.0075, 0.0), texel))
                .collect();
            let m = a.iter().sum::<f64>() / a.len() as f64;
            (a.iter().map(|x| (x - m).powi(2)).sum::<f64>() / a.len() as f64).sqrt()
        };
        let (fine, coarse) = (sd(0.0), sd(1.4));
        // Four streaks a pixel: half the variation, as their average has.
        let ratio = coarse / fine;
        assert!(
            (0.35..0.7).contains(&ratio),
            "ratio {ratio} ({fine} → {coarse})"
        );
        // A pixel smaller than a streak sees it as it is.
        assert_eq!(sd(0.2), fine);
    }

    #[test]
    fn the_tape_is_dark_and_textured_and_the_supply_unit_is_not() {
        let rig = Rig::standard();
        let s = Specimen::sharp(
            Bend {
                l_mm: 60.0,
                alpha_deg: 0.0,
                beta_deg: 45.0,
            },
            120.0,
            30.0,
        );
        let c = Conditions::default();
        let img = render(&rig, &rig.left, &s, &c, 1);
        let at = |p: P3| {
            let (u, v) = rig.left.project(&p).unwrap();
            let (u, v) = (u.round() as i64, v.round() as i64);
            let mut vals = Vec::new();
            for dv in -3..=3 {
                for du in -3..=3 {
                    vals.push(
                        img.data[((v + dv) as u32 * img.width + (u + du) as u32) as usize] as f64,
                    );
                }
            }
            let mean = vals.iter().sum::<f64>() / vals.len() as f64;
            let sd =
                (vals.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / vals.len() as f64).sqrt();
            (mean, sd)
        };
        let (tape, tape_sd) = at(P3::new(30.0, 0.0, 0.0));
        let (supply, _) = at(P3::new(-30.0, 0.0, -25.0));
        assert!(tape < 100.0, "{tape}");
        assert!(tape_sd > 10.0, "{tape_sd}");
        assert!(supply > 180.0, "{supply}");
    }

    #[test]
    fn a_bend_of_finite_radius_keeps_its_sides_in_the_sharp_folds_planes() {
        for beta in [40.0, -40.0] {
            let sharp = specimen(beta, 0.0, 0.0);
            let round = specimen(beta, 0.0, 4.0);
            let b = sharp.bend;
            let n2 = b.free_normal();
            // Far from the line both sides are where the sharp fold has them.
            for (u, what) in [(-15.0, Surface::FixedSide), (15.0, Surface::FreeSide)] {
                let flat = b.line_point() + b.free_direction() * u;
                let p = if u > 0.0 { b.apply(&flat) } else { flat };
                let (hs, hr) = (hit_towards(&sharp, p.coords), hit_towards(&round, p.coords));
                assert_eq!((hs.what, hr.what), (what, what));
                assert!((hs.t - hr.t).abs() < 1e-6);
            }
            // On the line the tape has curved away from the fold's edge: the
            // arc lies off both planes, by r(1/cos(β/2) - 1) at its middle.
            let line = b.line_point().coords;
            let hit = hit_towards(&round, line);
            assert_eq!(hit.what, Surface::Bend);
            let o = Rig::standard().left.center();
            let p = o + (line - o).normalize() * hit.t;
            let off = p.z.abs().min((p - line).dot(&n2).abs());
            assert!(off > 0.1, "{beta}: {p:?}");
            // The arc is tangent to the sides: its normal at the fixed
            // tangent point is the fixed side's.
            let tangent =
                line - b.free_direction() * (4.0 * (beta.abs() / 2f64).to_radians().tan() - 0.01);
            let n = hit_towards(&round, tangent).normal;
            assert!(n.cross(&P3::z()).norm() < 0.01, "{n:?}");
        }
    }

    #[test]
    fn a_thick_tapes_face_is_below_its_mid_surface_and_its_edges_show() {
        let s = specimen(-60.0, 1.0, 2.0);
        let hit = hit_towards(&s, P3::new(30.0, 0.0, 0.0));
        assert_eq!(hit.what, Surface::FixedSide);
        let o = Rig::standard().left.center();
        let p = o + (P3::new(30.0, 0.0, 0.0) - o).normalize() * hit.t;
        assert!((p.z + 0.5).abs() < 1e-9, "{p:?}");
        // The free end, bent towards the camera, shows its cut face.
        let rig = Rig::standard();
        let scene = Scene::new(&s);
        let c = Conditions::default();
        let edges = (0..1280)
            .step_by(2)
            .flat_map(|u| (0..720).step_by(2).map(move |v| (u, v)))
            .filter(|&(u, v)| {
                surface_at(&scene, &c, &rig.left, u as f64, v as f64) == Some(Surface::Edge)
            })
            .count();
        assert!(edges > 10, "{edges}");
    }
}
