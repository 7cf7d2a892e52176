//! The preform as an STL file: each segment a slab of the tape's thickness
//! about the mid-surface, for viewers and slicers that show a solid.

use crate::preform::Preform;
use nalgebra::{Point3, Vector3};
use std::fmt::Write;

fn triangle(o: &mut String, a: &Point3<f64>, b: &Point3<f64>, c: &Point3<f64>) {
    let n = (b - a).cross(&(c - a));
    let n = if n.norm() > 0.0 {
        n.normalize()
    } else {
        Vector3::z()
    };
    let _ = writeln!(o, "  facet normal {:e} {:e} {:e}", n.x, n.y, n.z);
    o.push_str("    outer loop\n");
    for p in [a, b, c] {
        let _ = writeln!(o, "      vertex {:e} {:e} {:e}", p.x, p.y, p.z);
    }
    o.push_str("    endloop\n  endfacet\n");
}

/// ASCII STL of the preform's segments as slabs `thickness_mm` thick, in mm.
pub fn write(name: &str, preform: &Preform, thickness_mm: f64) -> String {
    let mut o = format!("solid {name}\n");
    for f in &preform.facets {
        let h = f.normal.into_inner() * (thickness_mm / 2.0);
        let top: Vec<Point3<f64>> = f.corners.iter().map(|p| p + h).collect();
        let bottom: Vec<Point3<f64>> = f.corners.iter().map(|p| p - h).collect();
        let n = top.len();
        for i in 1..n - 1 {
            triangle(&mut o, &top[0], &top[i], &top[i + 1]);
            triangle(&mut o, &bottom[0], &bottom[i + 1], &bottom[i]);
        }
        for i in 0..n {
            let j = (i + 1) % n;
            triangle(&mut o, &bottom[i], &bottom[j], &top[j]);
            triangle(&mut o, &bottom[i], &top[j], &top[i]);
        }
    }
    let _ = writeln!(o, "endsolid {name}");
    o
}

#[cfg(test)]
mod tests {
    use super::*;
    use engine::kinematics::Bend;

    #[test]
    fn each_segment_is_a_closed_slab_of_the_tapes_volume() {
        let bends = [Bend {
            l_mm: 60.0,
            alpha_deg: 10.0,
            beta_deg: -45.0,
        }];
        let p = Preform::from_bends("t", &bends, 40.0, 30.0).unwrap();
        let text = write("t", &p, 0.25);
        // 2 slabs of 4 sides: 2·(2 + 2 + 8) triangles.
        assert_eq!(text.matches("facet normal").count(), 24);
        // The volume by the divergence theorem: length × width × thickness.
        let v: Vec<f64> = text
            .lines()
            .filter_map(|l| l.trim().strip_prefix("vertex "))
            .flat_map(|l| l.split_whitespace().map(|x| x.parse::<f64>().unwrap()))
            .collect();
        let vol: f64 = v
            .chunks(9)
            .map(|t| {
                let a = Vector3::new(t[0], t[1], t[2]);
                let b = Vector3::new(t[3], t[4], t[5]);
                let c = Vector3::new(t[6], t[7], t[8]);
                a.dot(&b.cross(&c)) / 6.0
            })
            .sum();
        assert!((vol - 100.0 * 30.0 * 0.25).abs() < 1e-6, "{vol}");
    }
}
