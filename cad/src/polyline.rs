//! The tape as a centre line with its normal at each vertex, for scripted
//! design tools: vertex 0 is the tape's start on its middle axis, each inner
//! vertex is where a bending line crosses it, the last is the tape's end;
//! the normal at vertex i is that of the segment from vertex i to i+1 (the
//! last vertex's normal is not used). A bending line is where two segments'
//! planes meet.
//!
//! As JSON, `{"points": [[x, y, z], ...], "normals": [[nx, ny, nz], ...]}`;
//! as CSV, one vertex a line, `x,y,z,nx,ny,nz` (a header line, and lines
//! starting with `#`, are skipped). Millimetres.

use crate::preform::{Chain, Facet};
use crate::{Error, Where};
use nalgebra::{Point3, Unit, Vector3};
use serde::Deserialize;

/// A vertex of the centre line and the tape's normal there.
pub type Vertex = (Point3<f64>, Vector3<f64>);

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Json {
    points: Vec<[f64; 3]>,
    normals: Vec<[f64; 3]>,
}

/// The vertices and normals of a polyline file (`.json`, else CSV).
pub fn parse(file: &str, text: &str) -> Result<Vec<Vertex>, Error> {
    let rows: Vec<([f64; 3], [f64; 3])> = if file.ends_with(".json") {
        let j: Json = serde_json::from_str(text)
            .map_err(|e| Error::format(file, format!("not a polyline (JSON): {e}")))?;
        if j.points.len() != j.normals.len() {
            return Err(Error::format(
                file,
                format!(
                    "{} points but {} normals: one normal per vertex",
                    j.points.len(),
                    j.normals.len()
                ),
            ));
        }
        j.points.into_iter().zip(j.normals).collect()
    } else {
        let mut rows = Vec::new();
        for (n, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let cells: Vec<&str> = line.split(',').map(str::trim).collect();
            let nums: Result<Vec<f64>, _> = cells.iter().map(|c| c.parse::<f64>()).collect();
            match nums {
                Ok(v) if v.len() == 6 => rows.push(([v[0], v[1], v[2]], [v[3], v[4], v[5]])),
                Err(_) if rows.is_empty() && cells.len() == 6 => continue, // the header
                _ => {
                    return Err(Error::format(
                        file,
                        format!("line {}: not `x,y,z,nx,ny,nz`: {line}", n + 1),
                    ));
                }
            }
        }
        rows
    };
    rows.into_iter()
        .enumerate()
        .map(|(i, (p, n))| {
            let n = Vector3::from(n);
            if n.norm() < 1e-9 || !n.iter().all(|x| x.is_finite()) {
                return Err(Error::refused(file, Where::Vertex(i), "its normal is zero"));
            }
            Ok((Point3::from(p), n.normalize()))
        })
        .collect()
}

/// The chain of facets a polyline describes, on a tape `width_mm` wide: each
/// segment between its bending lines (or the square start and end). A facet's
/// id is its first vertex.
pub fn chain(file: &str, v: &[(Point3<f64>, Vector3<f64>)], width_mm: f64) -> Result<Chain, Error> {
    if v.len() < 2 {
        return Err(Error::refused(
            file,
            Where::File,
            "a centre line needs at least two vertices (the tape's start and end)",
        ));
    }
    let segs = v.len() - 1;
    let mut axes = Vec::with_capacity(segs);
    for i in 0..segs {
        let x = v[i + 1].0 - v[i].0;
        if x.norm() < 1e-9 {
            return Err(Error::refused(
                file,
                Where::Vertex(i + 1),
                "repeats the vertex before it",
            ));
        }
        let x = x.normalize();
        let n = v[i].1;
        if x.dot(&n).abs() > 1e-6 {
            return Err(Error::refused(
                file,
                Where::Vertex(i),
                format!(
                    "the normal is not normal to the segment to the next vertex (off by {:.4}°)",
                    90.0 - x.dot(&n).abs().acos().to_degrees()
                ),
            ));
        }
        axes.push((x, n.cross(&x)));
    }
    // The bending line at each inner vertex, as (along x, along y) in the
    // segment before it.
    let mut lines = Vec::with_capacity(segs.saturating_sub(1));
    for i in 1..segs {
        let d = v[i - 1].1.cross(&v[i].1);
        if d.norm() < 1e-9 {
            return Err(Error::refused(
                file,
                Where::Vertex(i),
                "no bend: the segments on both sides have the same normal",
            ));
        }
        let (x, y) = axes[i - 1];
        let (a, b) = (d.dot(&x), d.dot(&y));
        if b.abs() < 1e-9 {
            return Err(Error::refused(
                file,
                Where::Vertex(i),
                "the bending line runs along the tape",
            ));
        }
        lines.push((a / b, i));
    }
    let half = width_mm / 2.0;
    // Where a cut at vertex i meets side s (±1) of segment `seg`: along the
    // segment's axis from the vertex, by the cut's slope.
    let corner = |seg: usize, vertex: usize, slope: f64, s: f64| {
        let (x, y) = axes[seg];
        v[vertex].0 + y * (s * half) + x * (s * half * slope)
    };
    let mut facets = Vec::with_capacity(segs);
    for i in 0..segs {
        // The slope of a bending line is the same seen from either segment:
        // the line lies in both planes, and each segment's (x, y) is the
        // other's turned about it.
        let start = if i == 0 { 0.0 } else { lines[i - 1].0 };
        let end = if i + 1 == segs { 0.0 } else { lines[i].0 };
        facets.push(Facet {
            corners: vec![
                corner(i, i, start, -1.0),
                corner(i, i + 1, end, -1.0),
                corner(i, i + 1, end, 1.0),
                corner(i, i, start, 1.0),
            ],
            normal: Unit::new_normalize(v[i].1),
            id: Some(i as u64),
            edge_ids: vec![None; 4],
        });
    }
    Ok(Chain {
        facets,
        folds: vec![(1, 3); segs - 1],
    })
}

/// A refusal about a facet of [`chain`] names its vertex.
pub fn at_vertex(e: Error) -> Error {
    match e {
        Error::Refused {
            file,
            at: Where::Entity(i),
            message,
        } => Error::Refused {
            file,
            at: Where::Vertex(i as usize),
            message,
        },
        e => e,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::preform::{Preform, Tolerance, bends_of};
    use engine::kinematics::Bend;

    #[test]
    fn a_centre_line_with_normals_gives_its_bends() {
        let bends = [
            Bend {
                l_mm: 50.0,
                alpha_deg: 15.0,
                beta_deg: -60.0,
            },
            Bend {
                l_mm: 45.0,
                alpha_deg: -20.0,
                beta_deg: 30.0,
            },
            Bend {
                l_mm: 35.0,
                alpha_deg: 10.0,
                beta_deg: -30.0,
            },
        ];
        let p = Preform::from_bends("t", &bends, 30.0, 30.0).unwrap();
        let v = p.centre_line();
        let csv: String = std::iter::once("x,y,z,nx,ny,nz\n".to_string())
            .chain(
                v.iter()
                    .map(|(q, n)| format!("{},{},{},{},{},{}\n", q.x, q.y, q.z, n.x, n.y, n.z)),
            )
            .collect();
        let read = parse("t.csv", &csv).unwrap();
        let c = chain("t.csv", &read, 30.0).unwrap();
        let e = bends_of("t.csv", &c, &Tolerance::default()).unwrap();
        for (got, want) in e.bends.iter().zip(&bends) {
            assert!((got.l_mm - want.l_mm).abs() < 1e-6, "{got:?}");
            assert!((got.alpha_deg - want.alpha_deg).abs() < 1e-6, "{got:?}");
            assert!((got.beta_deg - want.beta_deg).abs() < 1e-6, "{got:?}");
        }
        assert!((e.preform.tail_mm - 30.0).abs() < 1e-6);
        // The same as JSON.
        let json = serde_json::json!({
            "points": v.iter().map(|(q, _)| [q.x, q.y, q.z]).collect::<Vec<_>>(),
            "normals": v.iter().map(|(_, n)| [n.x, n.y, n.z]).collect::<Vec<_>>(),
        });
        let j = parse("t.json", &json.to_string()).unwrap();
        assert_eq!(j.len(), read.len());
    }

    #[test]
    fn a_centre_line_that_no_fold_makes_is_refused_at_its_vertex() {
        let bends = [Bend {
            l_mm: 50.0,
            alpha_deg: 0.0,
            beta_deg: -60.0,
        }];
        let p = Preform::from_bends("t", &bends, 30.0, 30.0).unwrap();
        let mut v = p.centre_line();
        // The end turned sideways in the segment's plane: not a fold.
        let (x, n) = (v[2].0 - v[1].0, v[1].1);
        v[2].0 = v[1].0 + nalgebra::Rotation3::from_axis_angle(&Unit::new_normalize(n), 0.3) * x;
        let c = chain("t", &v, 30.0).unwrap();
        let e = at_vertex(bends_of("t", &c, &Tolerance::default()).unwrap_err()).to_string();
        // Seen from the segment before, the turned segment's start is no
        // fold across the width.
        assert!(
            e.contains("vertex 1: the fold edge does not cross the whole width"),
            "{e}"
        );
        // Parallel normals: no bend at the vertex.
        let mut flat = p.centre_line();
        flat[1].1 = flat[0].1;
        flat[2].1 = flat[0].1;
        let straight = flat[1].0 + (flat[1].0 - flat[0].0);
        flat[2].0 = straight;
        let e = chain("t", &flat, 30.0).unwrap_err().to_string();
        assert!(e.contains("vertex 1: no bend"), "{e}");
    }
}
