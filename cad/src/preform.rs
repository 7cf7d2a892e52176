//! The preform as the facets of the tape's mid-surface, both ways.
//!
//! Forward ([`Preform::from_bends`]): the flat strip, cut by each bending
//! line, each segment carried into place by its frame (docs/geometry.md:
//! segment k's frame is the previous one moved to where bending line k
//! crosses the middle axis and turned by R_k, exactly as
//! `engine::kinematics::Bend::apply` turns the free side).
//!
//! Inverse ([`bends_of`]): a chain of planar facets (ordered by [`chain`])
//! back to l, α and β. The frame of the first facet comes from its side
//! edges (the tape's axis), its normal (the tape's z) and its start edge
//! (the origin, on the middle axis); each fold edge, in the frame of the
//! facet before it, gives l (where it crosses the middle axis), α (its
//! direction) and β (where the next facet goes). The bends are then checked
//! by building their preform and measuring its distance to the facets.

use crate::{Error, Where};
pub use engine::cell::Tape;
use engine::kinematics::Bend;
use nalgebra::{Isometry3, Point3, Translation3, Unit, UnitQuaternion, Vector3};

/// A planar polygon of the mid-surface: its corners in order, counter-clockwise
/// seen from the side its normal points to, and where it came from.
#[derive(Debug, Clone, PartialEq)]
pub struct Facet {
    pub corners: Vec<Point3<f64>>,
    pub normal: Unit<Vector3<f64>>,
    /// The STEP face (`#id`) or polyline segment it was read from.
    pub id: Option<u64>,
    /// For each edge (corner i to i+1), the STEP edge it was read from.
    pub edge_ids: Vec<Option<u64>>,
}

/// The mid-surface of a preform in the supply frame S: one facet per
/// segment, in production order, and each segment's frame.
#[derive(Debug, Clone)]
pub struct Preform {
    pub facets: Vec<Facet>,
    pub frames: Vec<Isometry3<f64>>,
    pub width_mm: f64,
    /// Along the middle axis: Σ l + tail.
    pub length_mm: f64,
    /// Beyond the last bending line.
    pub tail_mm: f64,
}

/// How closely a CAD shape must match: edges that join, faces that are flat,
/// the preform against the shape.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerance {
    /// Two corners closer than this are one.
    pub join_mm: f64,
    /// A face's corners may be this far from its plane.
    pub planar_mm: f64,
    /// The preform of the bends found may be this far from the CAD shape.
    pub shape_mm: f64,
}

impl Default for Tolerance {
    fn default() -> Self {
        Tolerance {
            join_mm: 0.01,
            planar_mm: 0.01,
            shape_mm: 0.05,
        }
    }
}

/// The frame of each segment: F_0 the supply frame, F_k = F_{k-1} · T(l_k) · R_k.
pub fn frames(bends: &[Bend]) -> Vec<Isometry3<f64>> {
    let mut f = vec![Isometry3::identity()];
    for b in bends {
        let last = *f.last().expect("starts with F_0");
        let turn = Isometry3::from_parts(
            Translation3::new(b.l_mm, 0.0, 0.0),
            b.rotation(b.beta_deg.to_radians()),
        );
        f.push(last * turn);
    }
    f
}

/// Where bending line k meets the tape's two edges in the flat strip: x at
/// y = −w/2 and at y = +w/2.
fn line_ends(s: f64, alpha_deg: f64, w: f64) -> (f64, f64) {
    let t = alpha_deg.to_radians().tan() * w / 2.0;
    (s + t, s - t)
}

impl Preform {
    /// The preform of `bends`, with `tail_mm` after the last one, of a tape
    /// `width_mm` wide. Refused when two bending lines meet within the tape
    /// (the segment between them would have no length on one edge).
    pub fn from_bends(
        file: &str,
        bends: &[Bend],
        tail_mm: f64,
        width_mm: f64,
    ) -> Result<Preform, Error> {
        let frames = frames(bends);
        let w = width_mm;
        // The flat strip's cuts: the start, each bending line, the end.
        let mut s = 0.0;
        let mut cuts = vec![(0.0, 0.0, 0.0)];
        for b in bends {
            s += b.l_mm;
            let (lo, hi) = line_ends(s, b.alpha_deg, w);
            cuts.push((s, lo, hi));
        }
        let length_mm = s + tail_mm;
        cuts.push((length_mm, length_mm, length_mm));
        let mut facets = Vec::with_capacity(bends.len() + 1);
        for k in 0..=bends.len() {
            let (s0, a_lo, a_hi) = cuts[k];
            let (_, b_lo, b_hi) = cuts[k + 1];
            if b_lo - a_lo < 1e-6 || b_hi - a_hi < 1e-6 {
                let what = if k == bends.len() {
                    format!(
                        "the tail ({tail_mm} mm) ends before bending line {k} has crossed the tape"
                    )
                } else {
                    format!(
                        "bending lines {k} and {} meet within the tape's {w} mm width",
                        k + 1
                    )
                };
                return Err(Error::refused(file, Where::Bend(k.max(1)), what));
            }
            let f = frames[k];
            let local = |x: f64, y: f64| f * Point3::new(x - s0, y, 0.0);
            facets.push(Facet {
                corners: vec![
                    local(a_lo, -w / 2.0),
                    local(b_lo, -w / 2.0),
                    local(b_hi, w / 2.0),
                    local(a_hi, w / 2.0),
                ],
                normal: Unit::new_normalize(f * Vector3::z()),
                id: None,
                edge_ids: vec![None; 4],
            });
        }
        Ok(Preform {
            facets,
            frames,
            width_mm,
            length_mm,
            tail_mm,
        })
    }

    /// The end of the tape's middle axis.
    pub fn end(&self) -> Point3<f64> {
        self.frames.last().expect("F_0") * Point3::new(self.tail_mm, 0.0, 0.0)
    }

    /// The preform as a centre line (docs/cad.md): the tape's start, where
    /// each bending line crosses the middle axis, the end; each segment's
    /// normal.
    pub fn centre_line(&self) -> Vec<crate::polyline::Vertex> {
        let last = self.frames.last().expect("F_0") * Vector3::z();
        self.frames
            .iter()
            .map(|f| (f * Point3::origin(), f * Vector3::z()))
            .chain([(self.end(), last)])
            .collect()
    }

    /// The largest distance between these facets and `other`'s, facet by
    /// facet (corners of each to the other's polygon), and the facet where
    /// it is. Both must have the same number of facets.
    pub fn distance(&self, other: &[Facet]) -> (f64, usize) {
        let mut worst = (0.0, 0);
        for (k, (a, b)) in self.facets.iter().zip(other).enumerate() {
            let d = a
                .corners
                .iter()
                .map(|p| to_polygon(p, b))
                .chain(b.corners.iter().map(|p| to_polygon(p, a)))
                .fold(0.0, f64::max);
            if d > worst.0 {
                worst = (d, k);
            }
        }
        worst
    }
}

/// Distance from `p` to the (convex, planar) polygon of `f`.
pub fn to_polygon(p: &Point3<f64>, f: &Facet) -> f64 {
    let n = f.normal.into_inner();
    let c = &f.corners;
    let h = (p - c[0]).dot(&n);
    let q = p - n * h;
    let inside = (0..c.len()).all(|i| {
        let (a, b) = (c[i], c[(i + 1) % c.len()]);
        (b - a).cross(&(q - a)).dot(&n) >= -1e-9
    });
    if inside {
        return h.abs();
    }
    (0..c.len())
        .map(|i| to_segment(p, &c[i], &c[(i + 1) % c.len()]))
        .fold(f64::INFINITY, f64::min)
}

fn to_segment(p: &Point3<f64>, a: &Point3<f64>, b: &Point3<f64>) -> f64 {
    let ab = b - a;
    let t = ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
    (p - (a + ab * t)).norm()
}

/// The facets ordered along the tape, from its start, with the fold edge
/// (corner indices in the facet before it) joining each to the next.
#[derive(Debug, Clone)]
pub struct Chain {
    pub facets: Vec<Facet>,
    /// `folds[k]`: the edges of `facets[k]` and of `facets[k + 1]` that
    /// join them (index i: corners i and i + 1).
    pub folds: Vec<(usize, usize)>,
}

fn id_of(f: &Facet, k: usize) -> u64 {
    f.id.unwrap_or(k as u64)
}

/// The edges (`i` of `a`, `j` of `b`) that lie on one line and overlap:
/// where the two facets join (a fold may be shorter on one side than on
/// the other; that is checked by [`bends_of`]).
fn shared_edge(a: &Facet, b: &Facet, tol: f64) -> Option<(usize, usize)> {
    let (na, nb) = (a.corners.len(), b.corners.len());
    for i in 0..na {
        let (p, q) = (a.corners[i], a.corners[(i + 1) % na]);
        let len = (q - p).norm();
        if len <= tol {
            continue;
        }
        let u = (q - p) / len;
        let off_line = |r: &Point3<f64>| ((r - p) - u * (r - p).dot(&u)).norm();
        for j in 0..nb {
            let (r, s) = (b.corners[j], b.corners[(j + 1) % nb]);
            if off_line(&r) > tol || off_line(&s) > tol {
                continue;
            }
            let (t0, t1) = ((r - p).dot(&u), (s - p).dot(&u));
            let overlap = t0.max(t1).min(len) - t0.min(t1).max(0.0);
            if overlap > tol {
                return Some((i, j));
            }
        }
    }
    None
}

/// Orders `facets` from the tape's start: the end of the chain that is
/// `start` (a facet's id), or else the end listed first. Refused: a facet
/// joined to three or more (a branch), facets that do not all join (a gap),
/// a ring.
pub fn chain(
    file: &str,
    facets: Vec<Facet>,
    start: Option<u64>,
    tol: &Tolerance,
) -> Result<Chain, Error> {
    let n = facets.len();
    if n == 0 {
        return Err(Error::refused(file, Where::File, "no faces"));
    }
    let mut next: Vec<Vec<usize>> = vec![Vec::new(); n];
    for a in 0..n {
        for b in a + 1..n {
            if shared_edge(&facets[a], &facets[b], tol.join_mm).is_some() {
                next[a].push(b);
                next[b].push(a);
            }
        }
    }
    if let Some(a) = (0..n).find(|&a| next[a].len() > 2) {
        let ids: Vec<String> = next[a]
            .iter()
            .map(|&b| format!("#{}", id_of(&facets[b], b)))
            .collect();
        return Err(Error::refused(
            file,
            Where::Entity(id_of(&facets[a], a)),
            format!(
                "a branch: this face joins {} faces ({}); a tape is a chain, each face joined to at most two",
                ids.len(),
                ids.join(", ")
            ),
        ));
    }
    let ends: Vec<usize> = (0..n).filter(|&a| next[a].len() < 2).collect();
    if ends.is_empty() {
        return Err(Error::refused(
            file,
            Where::Entity(id_of(&facets[0], 0)),
            "the faces close into a ring: a tape has a start and an end",
        ));
    }
    let first = match start {
        None => ends[0],
        Some(id) => match (0..n).find(|&a| facets[a].id == Some(id)) {
            Some(a) if ends.contains(&a) => a,
            Some(_) => {
                return Err(Error::refused(
                    file,
                    Where::Entity(id),
                    "the start must be a face at an end of the chain",
                ));
            }
            None => {
                return Err(Error::refused(file, Where::Entity(id), "no such face"));
            }
        },
    };
    let mut order = vec![first];
    let mut seen = vec![false; n];
    seen[first] = true;
    while let Some(&b) = next[*order.last().expect("first")]
        .iter()
        .find(|&&b| !seen[b])
    {
        seen[b] = true;
        order.push(b);
    }
    if order.len() < n {
        let last = *order.last().expect("first");
        let away = (0..n).find(|&a| !seen[a]).expect("a face not reached");
        return Err(Error::refused(
            file,
            Where::Entities(id_of(&facets[last], last), id_of(&facets[away], away)),
            format!(
                "a gap: the chain of {} faces from the start ends at the first, and the second is not joined to it (no shared edge within {} mm)",
                order.len(),
                tol.join_mm
            ),
        ));
    }
    let folds = order
        .windows(2)
        .map(|w| shared_edge(&facets[w[0]], &facets[w[1]], tol.join_mm).expect("joined"))
        .collect();
    let mut facets: Vec<Option<Facet>> = facets.into_iter().map(Some).collect();
    let facets = order
        .iter()
        .map(|&a| facets[a].take().expect("once"))
        .collect();
    Ok(Chain { facets, folds })
}

/// What a chain of facets describes.
#[derive(Debug, Clone)]
pub struct Extracted {
    pub bends: Vec<Bend>,
    /// The largest distance between the facets and the preform of `bends`.
    pub distance_mm: f64,
    /// The preform of `bends` (with the tail and width found), in the frame
    /// of the CAD file.
    pub preform: Preform,
}

fn edge(f: &Facet, i: usize) -> (Point3<f64>, Point3<f64>) {
    let n = f.corners.len();
    (f.corners[i], f.corners[(i + 1) % n])
}

fn edge_where(f: &Facet, i: usize, k: usize) -> Where {
    match f.edge_ids.get(i).copied().flatten() {
        Some(e) => Where::Entity(e),
        None => Where::Entity(id_of(f, k)),
    }
}

/// The frame of the first facet: x along its side edges (towards `fold`,
/// or along its longest edges when it is the only facet), z its normal,
/// origin the middle of its start edge; and the tape's width.
fn first_frame(file: &str, f: &Facet, fold: Option<usize>) -> Result<(Isometry3<f64>, f64), Error> {
    let n = f.corners.len();
    let here = Where::Entity(id_of(f, 0));
    if n != 4 {
        return Err(Error::refused(
            file,
            here,
            format!(
                "the tape's first face has {n} corners: a strip's end is cut square or straight (4 corners)"
            ),
        ));
    }
    // The fold edge i, the sides i-1 and i+1, the start edge i+2; without a
    // fold, the start is the shorter end.
    let i = fold.unwrap_or_else(|| {
        let len = |j: usize| (f.corners[(j + 1) % 4] - f.corners[j]).norm();
        if len(0) < len(1) { 0 } else { 1 }
    });
    let (a0, a1) = edge(f, (i + 3) % 4); // side into the fold's first corner
    let (b0, b1) = edge(f, (i + 1) % 4); // side out of the fold's second corner
    let x1 = (a1 - a0).normalize();
    let x2 = (b0 - b1).normalize();
    let off_deg = x1.dot(&x2).clamp(-1.0, 1.0).acos().to_degrees();
    if off_deg > 0.05 {
        return Err(Error::refused(
            file,
            here,
            format!("the tape's sides are not parallel (off by {off_deg:.3}°)"),
        ));
    }
    let z = f.normal.into_inner();
    let x = (x1 + x2).normalize();
    let x = (x - z * x.dot(&z)).normalize();
    let y = z.cross(&x);
    let width = (b1 - a0).dot(&y).abs();
    let (s0, s1) = edge(f, (i + 2) % 4);
    let origin = Point3::from((s0.coords + s1.coords) / 2.0);
    let rot = UnitQuaternion::from_basis_unchecked(&[x, y, z]);
    Ok((
        Isometry3::from_parts(Translation3::from(origin.coords), rot),
        width,
    ))
}

/// The bends a chain of facets describes, checked against the chain.
pub fn bends_of(file: &str, c: &Chain, tol: &Tolerance) -> Result<Extracted, Error> {
    let facets = &c.facets;
    let first_fold = c.folds.first().map(|f| f.0);
    let (start, width) = first_frame(file, &facets[0], first_fold)?;
    let mut frame = start;
    let mut bends = Vec::new();
    for (k, &(fi, fj)) in c.folds.iter().enumerate() {
        let inv = frame.inverse();
        // Both sides of the fold cross the whole width: the shorter one
        // tells.
        let span = |f: &Facet, i: usize| {
            let (p, q) = edge(f, i);
            let (p, q) = (inv * p, inv * q);
            p.y.max(q.y) - p.y.min(q.y)
        };
        let (sk, si) = if span(&facets[k + 1], fj) < span(&facets[k], fi) {
            (k + 1, fj)
        } else {
            (k, fi)
        };
        let (p, q) = edge(&facets[sk], si);
        let (p, q) = (inv * p, inv * q);
        let at = edge_where(&facets[sk], si, sk);
        let mut d = q - p;
        d.z = 0.0;
        if d.y < 0.0 {
            d = -d;
        }
        let len = d.norm();
        if d.y < 1e-6 * len.max(1.0) {
            return Err(Error::refused(
                file,
                at,
                "the fold edge runs along the tape: a bending line must cross it",
            ));
        }
        let d = d / len;
        let alpha = (-d.x).atan2(d.y);
        // Where the line crosses the middle axis (y = 0).
        let l = p.x - p.y * d.x / d.y;
        let (lo, hi) = (p.y.min(q.y), p.y.max(q.y));
        let gap = (lo + width / 2.0).abs().max((hi - width / 2.0).abs());
        if gap > tol.join_mm.max(1e-6) * 10.0 {
            return Err(Error::refused(
                file,
                at,
                format!(
                    "the fold edge does not cross the whole width: it spans y {lo:.3}..{hi:.3} mm of the tape's ±{:.3} mm",
                    width / 2.0
                ),
            ));
        }
        // Where the next facet goes: away from the line, in the plane of
        // the line's normal.
        let next = &facets[k + 1];
        let g = next
            .corners
            .iter()
            .fold(Vector3::zeros(), |s, p| s + (inv * p).coords)
            / next.corners.len() as f64;
        let dd = Vector3::new(d.x, d.y, 0.0);
        let r = g - Vector3::new(l, 0.0, 0.0);
        let away = r - dd * r.dot(&dd);
        let m = Vector3::new(alpha.cos(), alpha.sin(), 0.0);
        let beta = away.z.atan2(away.dot(&m));
        let bend = Bend {
            l_mm: l,
            alpha_deg: alpha.to_degrees(),
            beta_deg: beta.to_degrees(),
        };
        frame *= Isometry3::from_parts(Translation3::new(l, 0.0, 0.0), bend.rotation(beta));
        bends.push(bend);
    }
    // The tail: from the last bending line to the middle of the end edge.
    let last = facets.last().expect("a facet");
    let fold_in = c.folds.last().map(|f| f.1);
    let inv = frame.inverse();
    let tail = match fold_in {
        Some(i) if last.corners.len() == 4 => {
            let (s0, s1) = edge(last, (i + 2) % 4);
            (inv * Point3::from((s0.coords + s1.coords) / 2.0)).x
        }
        Some(_) => {
            return Err(Error::refused(
                file,
                Where::Entity(id_of(last, c.folds.len())),
                format!(
                    "the tape's last face has {} corners: a strip's end is cut straight (4 corners)",
                    last.corners.len()
                ),
            ));
        }
        // A flat strip: from the start to the far end.
        None => last
            .corners
            .iter()
            .map(|p| (inv * p).x)
            .fold(f64::NEG_INFINITY, f64::max),
    };
    let mut preform = Preform::from_bends(file, &bends, tail, width)?;
    for f in &mut preform.facets {
        for p in &mut f.corners {
            *p = start * *p;
        }
        f.normal = Unit::new_normalize(start * f.normal.into_inner());
    }
    for fr in &mut preform.frames {
        *fr = start * *fr;
    }
    let (distance_mm, k) = preform.distance(facets);
    if distance_mm > tol.shape_mm {
        return Err(Error::refused(
            file,
            Where::Entity(id_of(&facets[k], k)),
            format!(
                "no straight tape folded along straight lines makes this face: the closest preform is {distance_mm:.3} mm from it (tolerance {} mm); is the tape cut to another shape, or twisted?",
                tol.shape_mm
            ),
        ));
    }
    Ok(Extracted {
        bends,
        distance_mm,
        preform,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn b(l: f64, a: f64, be: f64) -> Bend {
        Bend {
            l_mm: l,
            alpha_deg: a,
            beta_deg: be,
        }
    }

    /// The facets a CAD tool would hand over: a preform's, moved somewhere
    /// else, in a shuffled order, with ids.
    fn as_cad(p: &Preform, seed: u64) -> Vec<Facet> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let placed = Isometry3::from_parts(
            Translation3::new(
                rng.random_range(-500.0..500.0),
                rng.random_range(-500.0..500.0),
                rng.random_range(-500.0..500.0),
            ),
            UnitQuaternion::from_euler_angles(
                rng.random_range(-3.0..3.0),
                rng.random_range(-1.5..1.5),
                rng.random_range(-3.0..3.0),
            ),
        );
        let mut fs: Vec<Facet> = p
            .facets
            .iter()
            .enumerate()
            .map(|(k, f)| {
                let rot = rng.random_range(0..4);
                let mut corners: Vec<Point3<f64>> = f.corners.iter().map(|c| placed * c).collect();
                corners.rotate_left(rot);
                Facet {
                    corners,
                    normal: Unit::new_normalize(placed * f.normal.into_inner()),
                    id: Some(100 + k as u64),
                    edge_ids: vec![None; 4],
                }
            })
            .collect();
        // Shuffle all but the first (the start is found as "the end listed
        // first").
        let tail = &mut fs[1..];
        for i in (1..tail.len()).rev() {
            let j = rng.random_range(0..=i);
            tail.swap(i, j);
        }
        fs
    }

    fn round_trip(bends: &[Bend], tail: f64, seed: u64) {
        let p = Preform::from_bends("t", bends, tail, 30.0).unwrap();
        let c = chain("t", as_cad(&p, seed), None, &Tolerance::default()).unwrap();
        let e = bends_of("t", &c, &Tolerance::default()).unwrap();
        assert_eq!(e.bends.len(), bends.len());
        for (got, want) in e.bends.iter().zip(bends) {
            assert!((got.l_mm - want.l_mm).abs() < 1e-6, "{got:?} {want:?}");
            assert!(
                (got.alpha_deg - want.alpha_deg).abs() < 1e-6,
                "{got:?} {want:?}"
            );
            assert!(
                (got.beta_deg - want.beta_deg).abs() < 1e-6,
                "{got:?} {want:?}"
            );
        }
        assert!((e.preform.tail_mm - tail).abs() < 1e-6);
        assert!((e.preform.width_mm - 30.0).abs() < 1e-9);
        assert!(e.distance_mm < 1e-6);
    }

    #[test]
    fn the_forward_model_is_the_kinematics_bend_by_bend() {
        // A point of segment 1 lies where Bend::apply puts the flat point.
        let bend = b(60.0, 20.0, -50.0);
        let p = Preform::from_bends("t", &[bend], 40.0, 30.0).unwrap();
        for c in &p.facets[1].corners {
            // Unfold: the flat point is the one whose image this is.
            let flat = bend.motion(bend.beta_deg.to_radians()).inverse() * c;
            assert!(flat.z.abs() < 1e-9);
            assert!((bend.apply(&flat) - c).norm() < 1e-9);
        }
        // Segment 0 is the flat strip from x = 0.
        assert!(p.facets[0].corners.iter().all(|c| c.z == 0.0));
        assert!((p.length_mm - 100.0).abs() < 1e-12);
    }

    #[test]
    fn bends_come_back_from_their_facets_anywhere_and_in_any_order() {
        round_trip(&[], 80.0, 1);
        round_trip(&[b(60.0, 0.0, -45.0)], 40.0, 2);
        round_trip(
            &[
                b(50.0, 15.0, -60.0),
                b(45.0, -20.0, 30.0),
                b(35.0, 10.0, -30.0),
            ],
            30.0,
            3,
        );
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        for seed in 0..200 {
            let n = rng.random_range(1..=12);
            let bends: Vec<Bend> = (0..n)
                .map(|_| {
                    let sign = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
                    b(
                        rng.random_range(30.0..120.0),
                        rng.random_range(-30.0..30.0),
                        sign * rng.random_range(1.0..90.0),
                    )
                })
                .collect();
            round_trip(&bends, rng.random_range(20.0..60.0), seed);
        }
    }

    #[test]
    fn lines_that_meet_within_the_tape_are_refused() {
        let e = Preform::from_bends(
            "t",
            &[b(50.0, 40.0, 30.0), b(10.0, -40.0, 30.0)],
            40.0,
            30.0,
        )
        .unwrap_err();
        assert!(
            e.to_string().contains("bend 1: bending lines 1 and 2 meet"),
            "{e}"
        );
    }

    #[test]
    fn a_branch_a_gap_and_a_ring_are_refused_with_their_faces() {
        let t = Tolerance::default();
        let p = Preform::from_bends("t", &[b(50.0, 0.0, 30.0), b(50.0, 0.0, 30.0)], 40.0, 30.0)
            .unwrap();
        let mut fs = as_cad(&p, 4);
        // A gap: the middle face missing.
        let mut gap = fs.clone();
        let middle = gap
            .iter()
            .position(|f| f.id == Some(101))
            .expect("the middle face");
        gap.remove(middle);
        let e = chain("t", gap, None, &t).unwrap_err().to_string();
        assert!(e.contains("#100 and #102: a gap"), "{e}");
        // A branch: a fourth face on the middle one's side edge.
        let m = fs.iter().find(|f| f.id == Some(101)).unwrap().clone();
        let (a, c) = (m.corners[0], m.corners[1]);
        let out = m.normal.into_inner() * 20.0;
        fs.push(Facet {
            corners: vec![c, a, a + out, c + out],
            normal: Unit::new_normalize((a - c).cross(&out)),
            id: Some(200),
            edge_ids: vec![None; 4],
        });
        let e = chain("t", fs, None, &t).unwrap_err().to_string();
        assert!(e.contains("a branch"), "{e}");
    }
}
