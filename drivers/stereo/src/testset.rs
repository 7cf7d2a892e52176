//! Rendered test sets: specimens over a grid of (α, β) at the standard rig,
//! and randomised sets (`random`) that vary the rig, the look and the scene;
//! their stereo pairs and truth, measured by the real pipeline. The accuracy
//! benchmark, the fast accuracy test and `planrun render` share this; the
//! sets are generated on demand, never stored in the repository. The cases
//! and their truth are plain Rust; measuring and writing them (`files`)
//! needs OpenCV.

use crate::render::Specimen;
use engine::kinematics::Bend;

#[cfg(feature = "opencv")]
mod files;
mod random;
#[cfg(feature = "opencv")]
pub use files::{
    measure_case, standard_pipeline, write_boards, write_png, write_random_set, write_set,
};
pub use random::{FACTORS, Factor, RandomCase, random_case, random_case_with, random_set};

/// The β of the paper's Table 3, degrees.
pub const TABLE3_BETA: [f64; 13] = [
    -70.0, -60.0, -50.0, -40.0, -30.0, -20.0, -10.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0,
];

/// One rendered case: what was bent and the seed of its images.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Case {
    pub specimen: Specimen,
    pub seed: u64,
}

/// The heat-sweep specimen shape (120 mm tape, 30 mm wide) bent at (l, α, β).
pub fn specimen(l_mm: f64, alpha_deg: f64, beta_deg: f64) -> Specimen {
    Specimen::sharp(
        Bend {
            l_mm,
            alpha_deg,
            beta_deg,
        },
        l_mm + 60.0,
        30.0,
    )
}

/// β from -80° to 80° and the paper's Table 3 angles, each at α from -30° to
/// 30° (the paper's α = 10° among them), l near 60 mm; `step` thins the grid.
pub fn grid(step: usize) -> Vec<Case> {
    let mut betas: Vec<f64> = vec![
        -80.0, -75.0, -65.0, -45.0, -15.0, -7.0, -5.0, -3.0, 3.0, 5.0, 7.0, 15.0, 45.0, 65.0, 70.0,
        75.0, 80.0,
    ];
    betas.extend(TABLE3_BETA);
    betas.sort_by(f64::total_cmp);
    let alphas = [-30.0, -15.0, 0.0, 10.0, 20.0, 30.0];
    let mut out = Vec::new();
    let mut k = 0u64;
    for &b in &betas {
        for &a in &alphas {
            k += 1;
            if !(k as usize).is_multiple_of(step.max(1)) {
                continue;
            }
            let l = 55.0 + (k % 11) as f64;
            out.push(Case {
                specimen: specimen(l, a, b),
                seed: 1000 + k,
            });
        }
    }
    out
}
