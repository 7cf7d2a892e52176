//! The specimens measured so far: per coordinate, their magnitudes and how
//! many were tried; the noise they show; the cap of the overheated ones.

use super::AdaptiveSearch;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

impl AdaptiveSearch {
    pub(super) fn sign(&self) -> f64 {
        if self.target_deg() < 0.0 { -1.0 } else { 1.0 }
    }

    pub(super) fn measured_1d(&self) -> Vec<(f64, f64)> {
        self.obs
            .iter()
            .filter_map(|o| o.u.map(|u| (self.coord(o)[0], u)))
            .collect()
    }

    pub(super) fn time_1d(&self, x: f64) -> f64 {
        let [p, h] = self.point_of(&[x]);
        p + h
    }

    pub(super) fn rng(&self) -> ChaCha8Rng {
        ChaCha8Rng::seed_from_u64(
            self.seed ^ (self.observed + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15),
        )
    }

    /// The least value of the searched parameter that overheated a specimen.
    pub(super) fn overheat_cap(&self) -> Option<Vec<f64>> {
        self.obs
            .iter()
            .filter(|o| o.overheated)
            .map(|o| self.coord(o))
            .min_by(|a, b| a[0].total_cmp(&b[0]))
    }

    /// Measured magnitudes at coordinate `x` (one parameter).
    pub(super) fn at(&self, x: f64) -> Vec<f64> {
        self.obs
            .iter()
            .filter(|o| (self.coord(o)[0] - x).abs() < 1e-9)
            .filter_map(|o| o.u)
            .collect()
    }

    /// Specimens tried at `x`, measured or not.
    pub(super) fn tried(&self, x: f64) -> usize {
        self.obs
            .iter()
            .filter(|o| (self.coord(o)[0] - x).abs() < 1e-9)
            .count()
    }

    /// The noise of one measurement: pooled from replicates once there are
    /// some, else the plan's assumption.
    pub(super) fn noise(&self) -> f64 {
        let mut groups: Vec<(f64, Vec<f64>)> = Vec::new();
        for (x, u) in self.measured_1d() {
            match groups.iter_mut().find(|g| (g.0 - x).abs() < 1e-9) {
                Some(g) => g.1.push(u),
                None => groups.push((x, vec![u])),
            }
        }
        let (mut ss, mut dof) = (0.0, 0usize);
        for (_, us) in &groups {
            if us.len() > 1 {
                let m = us.iter().sum::<f64>() / us.len() as f64;
                ss += us.iter().map(|u| (u - m).powi(2)).sum::<f64>();
                dof += us.len() - 1;
            }
        }
        if dof >= 3 {
            (ss / dof as f64).sqrt()
        } else {
            self.spec.noise_deg
        }
    }
}
