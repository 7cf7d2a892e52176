//! STEP files (ISO 10303-21): the tape's mid-surface read as planar faces,
//! and a preform written as one.
//!
//! Reading takes every face of the file (`ADVANCED_FACE`, `FACE_SURFACE`)
//! through its bounds, loops, oriented edges, edge curves and vertices, in
//! the file's length unit; the entities are those AP203, AP214 and AP242
//! share, so one reader serves the three. What a tape cannot have is refused
//! with the entity that has it: a curved surface or edge, a hole, a face off
//! its plane.
//!
//! Writing gives AP214 (`AUTOMOTIVE_DESIGN`): a `SHELL_BASED_SURFACE_MODEL`
//! of one `OPEN_SHELL` whose faces share their fold edges and vertices, in
//! millimetres, so a CAD tool reads one connected sheet.

use crate::preform::{Facet, Preform, Tolerance};
use crate::{Error, Where};
use nalgebra::{Point3, Unit, Vector3};
use ruststep::ast::{EntityInstance, Name, Parameter, Record};
use std::collections::HashMap;
use std::fmt::Write;

/// The records of each entity (a complex entity has several).
struct Entities<'a> {
    file: &'a str,
    by_id: HashMap<u64, Vec<Record>>,
}

fn params(r: &Record) -> &[Parameter] {
    match &r.parameter {
        Parameter::List(p) => p,
        _ => &[],
    }
}

impl<'a> Entities<'a> {
    fn parse(file: &'a str, text: &str) -> Result<Entities<'a>, Error> {
        let ex = ruststep::parser::parse(text)
            .map_err(|e| Error::format(file, format!("not a STEP file (ISO 10303-21): {e}")))?;
        let mut by_id = HashMap::new();
        for section in ex.data {
            for e in section.entities {
                match e {
                    EntityInstance::Simple { id, record } => {
                        by_id.insert(id, vec![record]);
                    }
                    EntityInstance::Complex { id, subsuper } => {
                        by_id.insert(id, subsuper.0);
                    }
                }
            }
        }
        Ok(Entities { file, by_id })
    }

    fn broken(&self, id: u64, what: &str) -> Error {
        Error::refused(self.file, Where::Entity(id), format!("not {what}"))
    }

    /// The simple entity `id`: its type and parameters.
    fn get(&self, id: u64) -> Result<(&str, &[Parameter]), Error> {
        match self.by_id.get(&id).map(Vec::as_slice) {
            Some([r]) => Ok((r.name.as_str(), params(r))),
            Some(_) => Err(self.broken(id, "a simple entity")),
            None => Err(Error::format(
                self.file,
                format!("#{id} is referenced but not defined"),
            )),
        }
    }

    /// The simple entity `id`, which must be of type `want`.
    fn typed(&self, id: u64, want: &str) -> Result<&[Parameter], Error> {
        let (name, p) = self.get(id)?;
        if name == want {
            Ok(p)
        } else {
            Err(Error::refused(
                self.file,
                Where::Entity(id),
                format!("is a {name} where a {want} belongs"),
            ))
        }
    }

    fn reference(&self, at: u64, p: Option<&Parameter>) -> Result<u64, Error> {
        match p {
            Some(Parameter::Ref(Name::Entity(id))) => Ok(*id),
            _ => Err(self.broken(at, "a reference where one belongs")),
        }
    }

    fn references(&self, at: u64, p: Option<&Parameter>) -> Result<Vec<u64>, Error> {
        match p {
            Some(Parameter::List(l)) => l.iter().map(|x| self.reference(at, Some(x))).collect(),
            _ => Err(self.broken(at, "a list of references where one belongs")),
        }
    }

    fn reals(&self, at: u64, p: Option<&Parameter>) -> Result<Vec<f64>, Error> {
        match p {
            Some(Parameter::List(l)) => l
                .iter()
                .map(|x| match x {
                    Parameter::Real(v) => Ok(*v),
                    Parameter::Integer(v) => Ok(*v as f64),
                    _ => Err(self.broken(at, "a list of numbers")),
                })
                .collect(),
            _ => Err(self.broken(at, "a list of numbers")),
        }
    }

    fn flag(&self, at: u64, p: Option<&Parameter>) -> Result<bool, Error> {
        match p {
            Some(Parameter::Enumeration(e)) if e == "T" => Ok(true),
            Some(Parameter::Enumeration(e)) if e == "F" => Ok(false),
            _ => Err(self.broken(at, "a .T. or .F. where one belongs")),
        }
    }

    fn point(&self, id: u64, mm: f64) -> Result<Point3<f64>, Error> {
        let p = self.typed(id, "CARTESIAN_POINT")?;
        match self.reals(id, p.get(1))?.as_slice() {
            [x, y, z] => Ok(Point3::new(*x, *y, *z) * mm),
            _ => Err(self.broken(id, "a point in 3-D")),
        }
    }

    fn direction(&self, id: u64) -> Result<Vector3<f64>, Error> {
        let p = self.typed(id, "DIRECTION")?;
        match self.reals(id, p.get(1))?.as_slice() {
            [x, y, z] if (x * x + y * y + z * z) > 0.0 => Ok(Vector3::new(*x, *y, *z).normalize()),
            _ => Err(self.broken(id, "a direction in 3-D")),
        }
    }

    /// Millimetres per length unit of the file: the first `LENGTH_UNIT`
    /// (an SI unit with its prefix, or an inch or foot); mm when it names none.
    fn mm_per_unit(&self) -> f64 {
        let mut ids: Vec<&u64> = self.by_id.keys().collect();
        ids.sort();
        for id in ids {
            let recs = &self.by_id[id];
            if !recs.iter().any(|r| r.name == "LENGTH_UNIT") {
                continue;
            }
            for r in recs {
                match r.name.as_str() {
                    "SI_UNIT" => {
                        let prefix = match params(r).first() {
                            Some(Parameter::Enumeration(p)) => p.as_str(),
                            _ => "",
                        };
                        return match prefix {
                            "MILLI" => 1.0,
                            "CENTI" => 10.0,
                            "DECI" => 100.0,
                            "MICRO" => 1e-3,
                            "KILO" => 1e6,
                            _ => 1000.0,
                        };
                    }
                    "CONVERSION_BASED_UNIT" => {
                        if let Some(Parameter::String(n)) = params(r).first() {
                            match n.to_ascii_uppercase().as_str() {
                                "INCH" => return 25.4,
                                "FOOT" => return 304.8,
                                _ => {}
                            }
                        }
                    }
                    _ => {}
                }
            }
        }
        1.0
    }
}

/// The faces of a STEP file as facets in millimetres, in the file's order.
pub fn read(file: &str, text: &str, tol: &Tolerance) -> Result<Vec<Facet>, Error> {
    let e = Entities::parse(file, text)?;
    let mm = e.mm_per_unit();
    let mut ids: Vec<u64> = e
        .by_id
        .iter()
        .filter(|(_, r)| {
            matches!(r.as_slice(), [r] if r.name == "ADVANCED_FACE" || r.name == "FACE_SURFACE")
        })
        .map(|(id, _)| *id)
        .collect();
    ids.sort();
    if ids.is_empty() {
        return Err(Error::refused(
            file,
            Where::File,
            "no faces (ADVANCED_FACE or FACE_SURFACE): the tape's mid-surface is a sheet of planar faces",
        ));
    }
    ids.iter().map(|&id| face(&e, id, mm, tol)).collect()
}

fn face(e: &Entities, id: u64, mm: f64, tol: &Tolerance) -> Result<Facet, Error> {
    let (_, p) = e.get(id)?;
    let bounds = e.references(id, p.get(1))?;
    let surface = e.reference(id, p.get(2))?;
    let same_sense = e.flag(id, p.get(3))?;
    if bounds.len() != 1 {
        return Err(Error::refused(
            e.file,
            Where::Entity(id),
            format!(
                "the face has {} boundaries: a tape's face has one outline, no holes",
                bounds.len()
            ),
        ));
    }
    let (kind, bp) = e.get(bounds[0])?;
    if kind != "FACE_OUTER_BOUND" && kind != "FACE_BOUND" {
        return Err(e.broken(bounds[0], "a face bound"));
    }
    let lp = e.reference(bounds[0], bp.get(1))?;
    let bound_sense = e.flag(bounds[0], bp.get(2))?;
    let oriented = e.references(lp, e.typed(lp, "EDGE_LOOP")?.get(1))?;
    let mut corners = Vec::new();
    let mut edge_ids = Vec::new();
    for oe in oriented {
        let op = e.typed(oe, "ORIENTED_EDGE")?;
        let ec = e.reference(oe, op.get(3))?;
        let forward = e.flag(oe, op.get(4))?;
        let cp = e.typed(ec, "EDGE_CURVE")?;
        let curve = e.reference(ec, cp.get(3))?;
        let (mut curve_kind, cparams) = e.get(curve)?;
        // OpenCascade writes an edge on a face as a SURFACE_CURVE: its 3-D
        // curve, with the curve in each face's parameters.
        if matches!(
            curve_kind,
            "SURFACE_CURVE" | "SEAM_CURVE" | "INTERSECTION_CURVE"
        ) {
            curve_kind = e.get(e.reference(curve, cparams.get(1))?)?.0;
        }
        if curve_kind != "LINE" && curve_kind != "POLYLINE" {
            return Err(Error::refused(
                e.file,
                Where::Entity(ec),
                format!(
                    "the edge is a {curve_kind}: a tape's edges and its bending lines are straight"
                ),
            ));
        }
        let ends = [e.reference(ec, cp.get(1))?, e.reference(ec, cp.get(2))?];
        let start = if forward { ends[0] } else { ends[1] };
        let vp = e.typed(start, "VERTEX_POINT")?;
        corners.push(e.point(e.reference(start, vp.get(1))?, mm)?);
        edge_ids.push(Some(ec));
    }
    if !bound_sense {
        reverse_loop(&mut corners, &mut edge_ids);
    }
    let normal = surface_normal(e, id, surface, same_sense, &corners, mm, tol)?;
    let (mut corners, mut edge_ids) = simplify(corners, edge_ids, tol.join_mm);
    if corners.len() < 3 {
        return Err(Error::refused(
            e.file,
            Where::Entity(id),
            "the face has no area",
        ));
    }
    // Counter-clockwise about its normal, as the preform's facets are.
    if newell(&corners).dot(&normal) < 0.0 {
        reverse_loop(&mut corners, &mut edge_ids);
    }
    Ok(Facet {
        corners,
        normal: Unit::new_normalize(normal),
        id: Some(id),
        edge_ids,
    })
}

/// The face's normal, checking that it is flat: a `PLANE` (its axis, turned
/// by the face's sense), or a B-spline surface whose control points lie in
/// one plane; and every corner on that plane.
fn surface_normal(
    e: &Entities,
    face: u64,
    surface: u64,
    same_sense: bool,
    corners: &[Point3<f64>],
    mm: f64,
    tol: &Tolerance,
) -> Result<Vector3<f64>, Error> {
    let recs = e.by_id.get(&surface).map(Vec::as_slice).unwrap_or(&[]);
    let name = |r: &Record| r.name.clone();
    let sense = if same_sense { 1.0 } else { -1.0 };
    let (origin, normal) = match recs {
        [r] if r.name == "PLANE" => {
            let ax = e.reference(surface, params(r).get(1))?;
            let ap = e.typed(ax, "AXIS2_PLACEMENT_3D")?;
            let o = e.point(e.reference(ax, ap.get(1))?, mm)?;
            let n = match ap.get(2) {
                Some(Parameter::Ref(Name::Entity(d))) => e.direction(*d)?,
                _ => Vector3::z(),
            };
            (o, n * sense)
        }
        _ => {
            let kinds: Vec<String> = recs.iter().map(name).collect();
            let kind = kinds.join(" ");
            let bspline = recs.iter().find(|r| r.name.starts_with("B_SPLINE_SURFACE"));
            let Some(b) = bspline else {
                return Err(Error::refused(
                    e.file,
                    Where::Entity(face),
                    format!(
                        "the face lies on a {kind} (#{surface}), not a plane: a tape's faces are flat"
                    ),
                ));
            };
            // Its control points: planar within the tolerance, or refused
            // with how far they are from their plane.
            let mut pts = Vec::new();
            if let Some(Parameter::List(rows)) = params(b).get(2) {
                for row in rows {
                    for id in e.references(surface, Some(row))? {
                        pts.push(e.point(id, mm)?);
                    }
                }
            }
            if pts.len() < 3 {
                return Err(e.broken(surface, "a surface with control points"));
            }
            let n = newell(&pts);
            let n = if n.norm() > 0.0 {
                n.normalize()
            } else {
                newell(corners).normalize()
            };
            let c = centroid(&pts);
            let dev = off_plane(&pts, &c, &n);
            if dev > tol.planar_mm {
                return Err(Error::refused(
                    e.file,
                    Where::Entity(face),
                    format!(
                        "the face is not planar: its surface (#{surface}, {kind}) is {dev:.3} mm from a plane (tolerance {} mm)",
                        tol.planar_mm
                    ),
                ));
            }
            let n = if newell(corners).dot(&n) < 0.0 { -n } else { n };
            (c, n * sense)
        }
    };
    let dev = off_plane(corners, &origin, &normal);
    if dev > tol.planar_mm {
        return Err(Error::refused(
            e.file,
            Where::Entity(face),
            format!(
                "the face is not planar: a corner is {dev:.3} mm off its plane (tolerance {} mm)",
                tol.planar_mm
            ),
        ));
    }
    Ok(normal)
}

/// A loop run the other way: edge i ran from corner i to i+1; reversed, it
/// runs between the new corners n-2-i and n-1-i.
fn reverse_loop(corners: &mut [Point3<f64>], edge_ids: &mut [Option<u64>]) {
    corners.reverse();
    edge_ids.reverse();
    edge_ids.rotate_left(1);
}

/// How far the farthest of `points` is from the plane through `origin`
/// normal to `normal` (a unit vector).
fn off_plane(points: &[Point3<f64>], origin: &Point3<f64>, normal: &Vector3<f64>) -> f64 {
    points
        .iter()
        .map(|p| (p - origin).dot(normal).abs())
        .fold(0.0, f64::max)
}

fn centroid(p: &[Point3<f64>]) -> Point3<f64> {
    Point3::from(p.iter().fold(Vector3::zeros(), |s, q| s + q.coords) / p.len() as f64)
}

/// Newell's normal of a polygon (its length: twice the area).
fn newell(p: &[Point3<f64>]) -> Vector3<f64> {
    let mut n = Vector3::zeros();
    for i in 0..p.len() {
        let (a, b) = (p[i], p[(i + 1) % p.len()]);
        n += Vector3::new(
            (a.y - b.y) * (a.z + b.z),
            (a.z - b.z) * (a.x + b.x),
            (a.x - b.x) * (a.y + b.y),
        );
    }
    n
}

/// Drops repeated corners and those in the middle of a straight edge (a
/// CAD tool may split an edge where a neighbour's vertex is); an edge so
/// merged keeps the id of its first part.
fn simplify(
    mut c: Vec<Point3<f64>>,
    mut ids: Vec<Option<u64>>,
    tol: f64,
) -> (Vec<Point3<f64>>, Vec<Option<u64>>) {
    loop {
        let n = c.len();
        if n < 3 {
            return (c, ids);
        }
        let drop = (0..n).find(|&i| {
            let (a, b, d) = (c[(i + n - 1) % n], c[i], c[(i + 1) % n]);
            let ad = d - a;
            (b - a).norm() <= tol
                || ad.norm() <= tol
                || (b - a).cross(&ad).norm() / ad.norm() <= tol * 1e-3
        });
        match drop {
            Some(i) => {
                c.remove(i);
                ids.remove(i);
            }
            None => return (c, ids),
        }
    }
}

/// A real as Part 21 writes it (always with a decimal point).
fn real(x: f64) -> String {
    let s = format!("{x:.10}");
    let s = s.trim_end_matches('0');
    if s == "-0." { "0.".into() } else { s.into() }
}

fn text(s: &str) -> String {
    format!("'{}'", s.replace('\'', "''").replace('\\', "\\\\"))
}

/// Writes entities with consecutive ids.
struct Out {
    data: String,
    next: u64,
}

impl Out {
    fn add(&mut self, entity: String) -> u64 {
        let id = self.next;
        self.next += 1;
        let _ = writeln!(self.data, "#{id}={entity};");
        id
    }

    fn point(&mut self, p: &Point3<f64>) -> u64 {
        self.add(format!(
            "CARTESIAN_POINT('',({},{},{}))",
            real(p.x),
            real(p.y),
            real(p.z)
        ))
    }

    fn direction(&mut self, v: &Vector3<f64>) -> u64 {
        self.add(format!(
            "DIRECTION('',({},{},{}))",
            real(v.x),
            real(v.y),
            real(v.z)
        ))
    }
}

/// The preform's mid-surface as an AP214 STEP file named `name`, written by
/// `program` at `timestamp` (ISO 8601).
pub fn write(name: &str, preform: &Preform, program: &str, timestamp: &str) -> String {
    let mut o = Out {
        data: String::new(),
        next: 1,
    };
    let app = o.add("APPLICATION_CONTEXT('automotive design')".into());
    o.add(format!(
        "APPLICATION_PROTOCOL_DEFINITION('international standard','automotive_design',2000,#{app})"
    ));
    let pctx = o.add(format!("PRODUCT_CONTEXT('',#{app},'mechanical')"));
    let product = o.add(format!(
        "PRODUCT({n},{n},'planrun preform',(#{pctx}))",
        n = text(name)
    ));
    let pdf = o.add(format!("PRODUCT_DEFINITION_FORMATION('','',#{product})"));
    let pdctx = o.add(format!(
        "PRODUCT_DEFINITION_CONTEXT('part definition',#{app},'design')"
    ));
    let pd = o.add(format!("PRODUCT_DEFINITION('design','',#{pdf},#{pdctx})"));
    let pds = o.add(format!("PRODUCT_DEFINITION_SHAPE('','',#{pd})"));
    let mm = o.add("( LENGTH_UNIT() NAMED_UNIT(*) SI_UNIT(.MILLI.,.METRE.) )".into());
    let rad = o.add("( NAMED_UNIT(*) PLANE_ANGLE_UNIT() SI_UNIT($,.RADIAN.) )".into());
    let sr = o.add("( NAMED_UNIT(*) SI_UNIT($,.STERADIAN.) SOLID_ANGLE_UNIT() )".into());
    let unc = o.add(format!(
        "UNCERTAINTY_MEASURE_WITH_UNIT(LENGTH_MEASURE(1.E-06),#{mm},'distance_accuracy_value','confusion accuracy')"
    ));
    let ctx = o.add(format!(
        "( GEOMETRIC_REPRESENTATION_CONTEXT(3) GLOBAL_UNCERTAINTY_ASSIGNED_CONTEXT((#{unc})) GLOBAL_UNIT_ASSIGNED_CONTEXT((#{mm},#{rad},#{sr})) REPRESENTATION_CONTEXT('supply frame','3D') )"
    ));
    let world = {
        let p = o.point(&Point3::origin());
        let z = o.direction(&Vector3::z());
        let x = o.direction(&Vector3::x());
        o.add(format!("AXIS2_PLACEMENT_3D('',#{p},#{z},#{x})"))
    };

    // Corners shared by neighbouring facets are one vertex, their fold one
    // edge: the sheet is sewn.
    let mut vertices: Vec<(Point3<f64>, u64)> = Vec::new();
    let mut vertex = |o: &mut Out, p: &Point3<f64>| -> u64 {
        if let Some((_, id)) = vertices.iter().find(|(q, _)| (q - p).norm() < 1e-9) {
            return *id;
        }
        let pt = o.point(p);
        let id = o.add(format!("VERTEX_POINT('',#{pt})"));
        vertices.push((*p, id));
        id
    };
    let mut edges: HashMap<(u64, u64), u64> = HashMap::new();
    let mut faces = Vec::new();
    for f in &preform.facets {
        let vs: Vec<u64> = f.corners.iter().map(|p| vertex(&mut o, p)).collect();
        let mut oriented = Vec::new();
        for i in 0..vs.len() {
            let j = (i + 1) % vs.len();
            let (a, b) = (vs[i], vs[j]);
            let (key, forward) = if a < b {
                ((a, b), true)
            } else {
                ((b, a), false)
            };
            let ec = match edges.get(&key) {
                Some(ec) => *ec,
                None => {
                    let (pa, pb) = if forward {
                        (f.corners[i], f.corners[j])
                    } else {
                        (f.corners[j], f.corners[i])
                    };
                    let start = o.point(&pa);
                    let dir = o.direction(&(pb - pa).normalize());
                    let vec = o.add(format!("VECTOR('',#{dir},{})", real((pb - pa).norm())));
                    let line = o.add(format!("LINE('',#{start},#{vec})"));
                    let ec = o.add(format!("EDGE_CURVE('',#{},#{},#{line},.T.)", key.0, key.1));
                    edges.insert(key, ec);
                    ec
                }
            };
            oriented.push(o.add(format!(
                "ORIENTED_EDGE('',*,*,#{ec},{})",
                if forward { ".T." } else { ".F." }
            )));
        }
        let list: Vec<String> = oriented.iter().map(|i| format!("#{i}")).collect();
        let lp = o.add(format!("EDGE_LOOP('',({}))", list.join(",")));
        let bound = o.add(format!("FACE_OUTER_BOUND('',#{lp},.T.)"));
        let origin = o.point(&f.corners[0]);
        let z = o.direction(&f.normal.into_inner());
        let x = o.direction(&(f.corners[1] - f.corners[0]).normalize());
        let ax = o.add(format!("AXIS2_PLACEMENT_3D('',#{origin},#{z},#{x})"));
        let plane = o.add(format!("PLANE('',#{ax})"));
        faces.push(o.add(format!("ADVANCED_FACE('',(#{bound}),#{plane},.T.)")));
    }
    let list: Vec<String> = faces.iter().map(|i| format!("#{i}")).collect();
    let shell = o.add(format!("OPEN_SHELL('',({}))", list.join(",")));
    let model = o.add(format!("SHELL_BASED_SURFACE_MODEL('',(#{shell}))"));
    let rep = o.add(format!(
        "MANIFOLD_SURFACE_SHAPE_REPRESENTATION({},(#{world},#{model}),#{ctx})",
        text(name)
    ));
    o.add(format!("SHAPE_DEFINITION_REPRESENTATION(#{pds},#{rep})"));
    format!(
        "ISO-10303-21;\nHEADER;\nFILE_DESCRIPTION(('planrun preform: the tape mid-surface in the supply frame, mm'),'2;1');\nFILE_NAME({},{},(''),(''),{},{},'');\nFILE_SCHEMA(('AUTOMOTIVE_DESIGN {{ 1 0 10303 214 1 1 1 1 }}'));\nENDSEC;\nDATA;\n{}ENDSEC;\nEND-ISO-10303-21;\n",
        text(&format!("{name}.step")),
        text(timestamp),
        text(program),
        text(program),
        o.data
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::preform::{bends_of, chain};
    use engine::kinematics::Bend;

    fn b(l: f64, a: f64, be: f64) -> Bend {
        Bend {
            l_mm: l,
            alpha_deg: a,
            beta_deg: be,
        }
    }

    #[test]
    fn a_written_preform_reads_back_as_its_bends() {
        let bends = [
            b(50.0, 15.0, -60.0),
            b(45.0, -20.0, 30.0),
            b(35.0, 10.0, -30.0),
        ];
        let p = Preform::from_bends("t", &bends, 30.0, 30.0).unwrap();
        let text = write("skewed", &p, "planrun test", "2026-12-19T00:00:00Z");
        let t = Tolerance::default();
        let facets = read("t.step", &text, &t).unwrap();
        assert_eq!(facets.len(), 4);
        let e = bends_of("t", &chain("t", facets, None, &t).unwrap(), &t).unwrap();
        for (got, want) in e.bends.iter().zip(&bends) {
            assert!((got.l_mm - want.l_mm).abs() < 1e-6, "{got:?}");
            assert!((got.alpha_deg - want.alpha_deg).abs() < 1e-6, "{got:?}");
            assert!((got.beta_deg - want.beta_deg).abs() < 1e-6, "{got:?}");
        }
        // The fold edges are shared: 4 faces, 3 folds → 4·4 − 3 edges.
        assert_eq!(text.matches("EDGE_CURVE(").count(), 13);
    }

    #[test]
    fn units_other_than_millimetres_are_scaled() {
        let p = Preform::from_bends("t", &[b(60.0, 0.0, 45.0)], 40.0, 30.0).unwrap();
        let text = write("u", &p, "t", "t");
        // The same numbers in metres are 1000 times as long.
        let metres = text.replace("SI_UNIT(.MILLI.,.METRE.)", "SI_UNIT($,.METRE.)");
        let t = Tolerance::default();
        let f = read("m.step", &metres, &t).unwrap();
        let width = (f[0].corners[3] - f[0].corners[0]).norm();
        assert!((width - 30_000.0).abs() < 1e-6, "{width}");
    }

    #[test]
    fn what_a_tape_cannot_have_is_refused_with_its_entity() {
        let t = Tolerance::default();
        let p = Preform::from_bends("t", &[b(60.0, 0.0, 45.0)], 40.0, 30.0).unwrap();
        let text = write("r", &p, "t", "t");
        // A curved surface.
        let plane = text.lines().find(|l| l.contains("=PLANE(")).unwrap();
        let id: &str = plane.split('=').next().unwrap();
        let curved = text.replace(
            plane,
            &plane
                .replace("PLANE(''", "CYLINDRICAL_SURFACE(''")
                .replace(")", ",5.)"),
        );
        let e = read("c.step", &curved, &t).unwrap_err().to_string();
        assert!(
            e.contains("CYLINDRICAL_SURFACE") && e.contains(&format!("({id})")),
            "{e}"
        );
        // A curved edge.
        let line = text.lines().find(|l| l.contains("=LINE(")).unwrap();
        let circle = text.replace(line, &line.replace("=LINE(", "=CIRCLE("));
        let e = read("e.step", &circle, &t).unwrap_err().to_string();
        assert!(e.contains("the edge is a CIRCLE"), "{e}");
        // Not STEP at all.
        let e = read("x.step", "hello", &t).unwrap_err().to_string();
        assert!(e.contains("not a STEP file"), "{e}");
    }
}
