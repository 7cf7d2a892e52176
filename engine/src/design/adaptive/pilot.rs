//! The pilot: space-filling specimens before the first model fit, their
//! continuation when pilots fail, and the largest gap of one axis.

use super::AdaptiveSearch;

impl AdaptiveSearch {
    pub(super) fn pilot_points(&self) -> Vec<Vec<f64>> {
        let n = self.spec.pilot as usize;
        let r = &self.spec.ranges;
        if self.dims() == 1 {
            (0..n)
                .map(|i| {
                    let t = if n == 1 {
                        0.5
                    } else {
                        i as f64 / (n - 1) as f64
                    };
                    vec![self.snap(0, r[0][0] + t * (r[0][1] - r[0][0]))]
                })
                .collect()
        } else {
            // The box's high-preheat edge carries the cheapest doses (preheat
            // counts fully, heating only by its weight), so it is measured
            // from the start; the low corner shows the threshold.
            let pts = [
                [1.0, 1.0],
                [1.0, 0.0],
                [0.0, 1.0],
                [0.5, 0.5],
                [1.0, 0.5],
                [0.25, 0.25],
                [0.75, 0.25],
                [0.25, 0.75],
                [0.0, 0.0],
            ];
            (0..n)
                .map(|i| {
                    let t = pts[i % pts.len()];
                    vec![
                        self.snap(0, r[0][0] + t[0] * (r[0][1] - r[0][0])),
                        self.snap(1, r[1][0] + t[1] * (r[1][1] - r[1][0])),
                    ]
                })
                .collect()
        }
    }

    pub(super) fn pilot_points_extended(&self, k: usize) -> Vec<f64> {
        let r = &self.spec.ranges;
        // A Halton sequence (bases 2, 3) continues the space filling.
        let halton = |mut i: usize, b: usize| {
            let (mut f, mut x) = (1.0, 0.0);
            while i > 0 {
                f /= b as f64;
                x += f * (i % b) as f64;
                i /= b;
            }
            x
        };
        let t = [halton(k + 1, 2), halton(k + 1, 3)];
        vec![
            self.snap(0, r[0][0] + t[0] * (r[0][1] - r[0][0])),
            self.snap(1, r[1][0] + t[1] * (r[1][1] - r[1][0])),
        ]
    }

    pub(super) fn largest_gap(&self, xs: &[f64], lo: f64, hi: f64) -> f64 {
        let mut pts: Vec<f64> = xs.to_vec();
        pts.push(lo);
        pts.push(hi);
        pts.sort_by(f64::total_cmp);
        let (a, b) = pts
            .windows(2)
            .map(|w| (w[0], w[1]))
            .max_by(|a, b| (a.1 - a.0).total_cmp(&(b.1 - b.0)))
            .unwrap_or((lo, hi));
        self.snap(0, 0.5 * (a + b))
    }
}
