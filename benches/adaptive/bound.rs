//! The information bound behind the adaptive benchmark's table: how well any
//! design of n specimens can know the decision (the compromise optimum, or
//! the fastest heating time within tolerance) on the benchmark's cells.
//!
//! For each drawn cell it linearises the decision around the truth: its
//! gradient c with respect to the process parameters a fit must learn, and
//! the Fisher information M of a design (Σ ∇β ∇βᵀ / σ² over its specimens).
//! The decision's asymptotic variance is cᵀ M⁺ c. It compares the grids with
//! the locally c-optimal design of the same cell (Elfving's design, found by
//! the multiplicative algorithm): an oracle that knows the true cell and
//! puts each specimen where it tells most about the decision. No adaptive
//! search can do better than that oracle asymptotically, so where the
//! oracle's 9 specimens do not match the 26-point grid, no 9-specimen search
//! will either with the same estimator.

use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sim::cellfile::{DEFAULT_SIM, Process, parse};
use sim::process::expected_beta;
use sim::simulate::Stat;

const PREHEAT_S: f64 = 3.0;
const TARGET_DEG: f64 = -45.0;
const RANGE: [f64; 2] = [0.0, 2.5];

/// The decision of an objective.
#[derive(Clone, Copy)]
pub enum Decision {
    /// The shortest heating time with |E β − target| ≤ tolerance.
    Within { tolerance_deg: f64 },
    /// argmin per_deg·|E β − target| + per_s·(preheat + heating).
    Compromise { per_deg: f64, per_s: f64 },
}

/// The process parameters a fit has to learn, by index.
const NAMES: [&str; 5] = [
    "e50_s",
    "springback_sat",
    "springback_cold",
    "springback_decay_s",
    "e_width_s",
];

fn slot(p: &mut Process, i: usize) -> &mut f64 {
    match i {
        0 => &mut p.e50_s,
        1 => &mut p.springback_sat,
        2 => &mut p.springback_cold,
        3 => &mut p.springback_decay_s,
        _ => &mut p.e_width_s,
    }
}

/// |E β| at heating time h.
fn u(p: &Process, h: f64) -> f64 {
    expected_beta(p, PREHEAT_S, h, TARGET_DEG, p.ambient_ref_c, 0.0).abs()
}

fn du_dh(p: &Process, h: f64) -> f64 {
    const E: f64 = 1e-5;
    (u(p, h + E) - u(p, h - E)) / (2.0 * E)
}

/// ∂f/∂θ_i for the unknowns `idx`, by central differences.
fn gradient(p: &Process, idx: &[usize], f: &dyn Fn(&Process) -> f64) -> DVector<f64> {
    DVector::from_iterator(
        idx.len(),
        idx.iter().map(|&i| {
            let step = 1e-6 * slot(&mut p.clone(), i).abs().max(1.0);
            let (mut a, mut b) = (p.clone(), p.clone());
            *slot(&mut a, i) += step;
            *slot(&mut b, i) -= step;
            (f(&a) - f(&b)) / (2.0 * step)
        }),
    )
}

/// The decision at the truth and its gradient, or `None` where it sits on
/// the range's edge or does not exist (no derivative to linearise).
fn decision(p: &Process, d: Decision, idx: &[usize]) -> Option<(f64, DVector<f64>)> {
    const N: usize = 2500;
    let hs: Vec<f64> = (0..=N)
        .map(|i| RANGE[0] + (RANGE[1] - RANGE[0]) * i as f64 / N as f64)
        .collect();
    let target = TARGET_DEG.abs();
    match d {
        Decision::Within { tolerance_deg } => {
            let level = target - tolerance_deg;
            let i = hs.iter().position(|h| u(p, *h) >= level)?;
            if i == 0 {
                return None;
            }
            // Bisection between the grid points that straddle the level.
            let (mut a, mut b) = (hs[i - 1], hs[i]);
            for _ in 0..40 {
                let m = 0.5 * (a + b);
                if u(p, m) >= level { b = m } else { a = m }
            }
            let h = 0.5 * (a + b);
            let slope = du_dh(p, h);
            Some((h, -gradient(p, idx, &|q| u(q, h)) / slope))
        }
        Decision::Compromise { per_deg, per_s } => {
            let cost = |h: f64| per_deg * (target - u(p, h)).abs() + per_s * (PREHEAT_S + h);
            let i = (0..hs.len())
                .min_by(|a, b| cost(hs[*a]).total_cmp(&cost(hs[*b])))
                .unwrap();
            if i == 0 || i == N || u(p, hs[i]) >= target {
                return None;
            }
            // Interior optimum: per_deg·u'(h) = per_s; the implicit function
            // theorem gives dh/dθ = −F_θ / F_h with F = per_deg·u' − per_s.
            let h = hs[i];
            const E: f64 = 1e-4;
            let f_h = per_deg * (du_dh(p, h + E) - du_dh(p, h - E)) / (2.0 * E);
            let f_theta = gradient(p, idx, &|q| per_deg * du_dh(q, h));
            Some((h, -f_theta / f_h))
        }
    }
}

/// Fisher information per unit noise variance of specimens at `hs` with
/// weights `w`.
fn information(p: &Process, idx: &[usize], hs: &[f64], w: &[f64]) -> DMatrix<f64> {
    let k = idx.len();
    let mut m = DMatrix::zeros(k, k);
    for (h, w) in hs.iter().zip(w) {
        let g = gradient(p, idx, &|q| u(q, *h));
        m += *w * &g * g.transpose();
    }
    m
}

fn quadratic(c: &DVector<f64>, m: &DMatrix<f64>) -> f64 {
    let pinv = m.clone().pseudo_inverse(1e-12).expect("pseudo-inverse");
    (c.transpose() * pinv * c)[(0, 0)]
}

/// cᵀ M⁻¹ c per specimen of the locally c-optimal approximate design over
/// candidates at 0.05 s steps.
fn c_optimal(p: &Process, idx: &[usize], c: &DVector<f64>) -> f64 {
    let cands: Vec<f64> = (0..=50).map(|i| RANGE[1] * i as f64 / 50.0).collect();
    let grads: Vec<DVector<f64>> = cands
        .iter()
        .map(|h| gradient(p, idx, &|q| u(q, *h)))
        .collect();
    let k = idx.len();
    let mut w = vec![1.0 / cands.len() as f64; cands.len()];
    let mut value = f64::INFINITY;
    for _ in 0..3000 {
        let mut m = DMatrix::<f64>::identity(k, k) * 1e-10;
        for (g, w) in grads.iter().zip(&w) {
            m += *w * g * g.transpose();
        }
        let Some(mi) = m.try_inverse() else { break };
        let a = &mi * c;
        value = c.dot(&a);
        // Torsney's multiplicative update for c-optimality.
        for (wi, g) in w.iter_mut().zip(&grads) {
            *wi *= g.dot(&a).powi(2) / value;
        }
        let s: f64 = w.iter().sum();
        w.iter_mut().for_each(|x| *x /= s);
    }
    value
}

/// Prints, per objective and per set of unknowns, the median and 90th
/// percentile over the drawn cells of the decision's asymptotic standard
/// deviation for each design, and how many specimens the oracle needs to
/// match the fine grid's.
pub fn print(cells: usize, objectives: &[(&str, Decision)]) {
    let base = parse("<embedded sim cell>", DEFAULT_SIM).expect("embedded cell");
    let mut rng = ChaCha8Rng::seed_from_u64(1000);
    let drawn: Vec<(Process, f64)> = (0..cells)
        .map(|_| {
            let mut p = base.process.clone();
            p.e50_s = rng.random_range(2.3..3.3);
            p.springback_sat = rng.random_range(0.02..0.08);
            p.scatter_deg = rng.random_range(0.3..1.0);
            let sigma2 = p.scatter_deg.powi(2) + base.measurement.beta_noise_deg.powi(2);
            (p, sigma2)
        })
        .collect();
    let grid = |n: usize| -> Vec<f64> {
        (0..n)
            .map(|i| RANGE[0] + (RANGE[1] - RANGE[0]) * i as f64 / (n - 1) as f64)
            .collect()
    };
    let (g26, g6) = (grid(26), grid(6));
    let unknowns: [&[usize]; 2] = [&[0, 1], &[0, 1, 2, 3, 4]];
    println!(
        "\ninformation bound: asymptotic sd of the decision (s) over {cells} drawn cells; \
         oracle = the locally c-optimal design of each cell"
    );
    println!(
        "{:<26} {:<34} {:>5} {:>15} {:>15} {:>15} {:>17}",
        "objective",
        "unknowns",
        "cells",
        "grid 26 med/p90",
        "grid 6 med/p90",
        "oracle 9 med/p90",
        "oracle n = grid 26"
    );
    for (oname, d) in objectives {
        for idx in unknowns {
            let (mut s26, mut s6, mut s9, mut need) = (vec![], vec![], vec![], vec![]);
            for (p, sigma2) in &drawn {
                let Some((_, c)) = decision(p, *d, idx) else {
                    continue;
                };
                let v26 = sigma2 * quadratic(&c, &information(p, idx, &g26, &[1.0; 26]));
                let v6 = sigma2 * quadratic(&c, &information(p, idx, &g6, &[1.0; 6]));
                let per = sigma2 * c_optimal(p, idx, &c);
                s26.push(v26.sqrt());
                s6.push(v6.sqrt());
                s9.push((per / 9.0).sqrt());
                need.push(per / v26);
            }
            let names: Vec<&str> = idx.iter().map(|i| NAMES[*i]).collect();
            let q = |v: &mut Vec<f64>| {
                let st = Stat::of(std::mem::take(v));
                format!("{:.3}/{:.3}", st.median, st.p90)
            };
            println!(
                "{:<26} {:<34} {:>5} {:>15} {:>15} {:>15} {:>17}",
                oname,
                if idx.len() == NAMES.len() {
                    "all five".to_string()
                } else {
                    names.join(", ")
                },
                s26.len(),
                q(&mut s26),
                q(&mut s6),
                q(&mut s9),
                {
                    let st = Stat::of(need);
                    format!("{:.1}/{:.1}", st.median, st.p90)
                }
            );
        }
    }
}
