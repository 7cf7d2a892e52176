//! The model strategy over preheat × heating: the dose surfaces of
//! [`crate::fit::surface`], their bootstrap, and the grid point that most
//! informs both decided times.

use super::model::{reduction, weighted_range};
use super::{AdaptiveSearch, BOOT_2D, Step};
use crate::fit::surface::{self, Data2, Region, Surface};

impl AdaptiveSearch {
    pub(super) fn model_step_2d(&mut self) -> Step {
        let target = self.target_deg().abs();
        let obs: Vec<(f64, f64, f64)> = self
            .obs
            .iter()
            .filter_map(|o| o.u.map(|u| (o.p, o.h, u)))
            .collect();
        let d = Data2::new(&obs);
        if d.points.len() < 5 {
            // Failed pilots: more space-filling points.
            let extra = self.pilot_points_extended(self.obs.len());
            return Step::Probe(extra);
        }
        let top = d.mean.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        if top < 0.1 * target {
            return Step::Done(format!(
                "no bend anywhere in the box (largest |β| {top:.1}°): no threshold in range; widen the ranges"
            ));
        }
        let ens = surface::ensemble(&d, self.model);
        if ens.is_empty() {
            return Step::Fallback("no dose surface could be fitted".into());
        }
        let mut rng = self.rng();
        let boots = surface::bootstrap(
            &ens,
            &d,
            BOOT_2D,
            Some(self.shrunk_noise_2d(&ens, &d)),
            &mut rng,
        );
        if boots.len() < 4 {
            return Step::Fallback("the bootstrap of the surfaces did not converge".into());
        }
        let sigma2 = ens
            .iter()
            .filter_map(|(f, _)| f.surface)
            .map(|s| d.sse(|p, h| s.eval(p, h)) / (d.total().saturating_sub(4).max(1)) as f64)
            .fold(f64::INFINITY, f64::min)
            .max(0.09);
        let grid = self.grid_2d();
        if grid.is_empty() {
            return Step::Done("every candidate overheats a specimen".into());
        }
        let (best, _, _) = surface::decide_on(&self.objective, &boots, &grid, target);
        let decided: Vec<[f64; 2]> = boots
            .iter()
            .map(|(s, _)| grid[surface::decide_on(&self.objective, &[(*s, 1.0)], &grid, target).0])
            .collect();
        let weights: Vec<f64> = boots.iter().map(|b| b.1).collect();
        let wsum: f64 = weights.iter().sum();
        if let Some(r) = self.spec.resolution_s {
            let within: f64 = decided
                .iter()
                .zip(&weights)
                .filter(|(x, _)| {
                    (x[0] - grid[best][0]).abs() <= r + 1e-9
                        && (x[1] - grid[best][1]).abs() <= r + 1e-9
                })
                .map(|(_, w)| w)
                .sum::<f64>()
                / wsum;
            if within >= self.spec.confidence {
                return Step::Done(format!(
                    "decision preheat_s = {}, heating_s = {} known to ±{r} s with confidence {within:.2} (asked {})",
                    grid[best][0], grid[best][1], self.spec.confidence
                ));
            }
        }
        let pick = self.pick_2d(&boots, &grid, &decided, best, sigma2);
        Step::Probe(grid[pick].to_vec())
    }

    /// The candidate grid over the box, without the points at or beyond an
    /// overheated specimen (in both times).
    fn grid_2d(&self) -> Vec<[f64; 2]> {
        let region = Region {
            preheat: self.spec.ranges[0],
            heating: self.spec.ranges[1],
            max_lamp_on_s: f64::INFINITY,
            overheated: self
                .obs
                .iter()
                .filter(|o| o.overheated)
                .map(|o| [o.p, o.h])
                .collect(),
        };
        let ax_p = self.axis(0, 24);
        let ax_h = self.axis(1, 24);
        ax_p.iter()
            .flat_map(|p| ax_h.iter().map(move |h| [*p, *h]))
            .filter(|pt| {
                !region
                    .overheated
                    .iter()
                    .any(|o| pt[0] >= o[0] - 1e-9 && pt[1] >= o[1] - 1e-9)
            })
            .collect()
    }

    /// The grid point whose measurement most reduces the variance of both
    /// decided times, among those where the decision may lie.
    fn pick_2d(
        &self,
        boots: &[(Surface, f64)],
        grid: &[[f64; 2]],
        decided: &[[f64; 2]],
        best: usize,
        sigma2: f64,
    ) -> usize {
        let weights: Vec<f64> = boots.iter().map(|b| b.1).collect();
        let dp: Vec<f64> = decided.iter().map(|x| x[0]).collect();
        let dh: Vec<f64> = decided.iter().map(|x| x[1]).collect();
        // As over one parameter: measure where the decision may lie.
        let (p_lo, p_hi) = weighted_range(&dp, &weights, 0.05, 0.95);
        let (h_lo, h_hi) = weighted_range(&dh, &weights, 0.05, 0.95);
        let margin = 2.0 * self.spec.step_s + 1e-9;
        let near = |pt: &[f64; 2]| {
            pt[0] >= p_lo - margin
                && pt[0] <= p_hi + margin
                && pt[1] >= h_lo - margin
                && pt[1] <= h_hi + margin
        };
        (0..grid.len())
            .filter(|i| near(&grid[*i]))
            .map(|i| {
                let y: Vec<f64> = boots
                    .iter()
                    .map(|(s, _)| s.eval(grid[i][0], grid[i][1]))
                    .collect();
                (i, reduction(&[&dp, &dh], &y, &weights, sigma2))
            })
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(i, s)| if s > 1e-12 { i } else { best })
            .unwrap_or(best)
    }

    pub(super) fn shrunk_noise_2d(&self, ens: &[(surface::SurfaceFit, f64)], d: &Data2) -> f64 {
        let best = ens
            .iter()
            .filter_map(|(f, _)| f.surface)
            .map(|s| d.sse(|p, h| s.eval(p, h)) / (d.total().saturating_sub(4).max(1)) as f64)
            .fold(f64::INFINITY, f64::min);
        self.shrunk_variance(best, d.total(), 4)
    }
}
