//! The process model of docs/process-model.md, as pure functions: the
//! expected achieved β of one bend from the heating times, the commanded angle
//! and the conditions. The simulated cell draws scatter around it; tests and
//! simulations use it as the truth a choice is judged against.

use crate::cellfile::Process;

/// Effective heat dose E = p + w·h, s.
pub fn dose(process: &Process, preheat_s: f64, heating_s: f64) -> f64 {
    preheat_s + process.heating_weight * heating_s
}

/// E50 at ambient `ambient_c` with the batch offset `batch_offset_s`.
pub fn e50(process: &Process, ambient_c: f64, batch_offset_s: f64) -> f64 {
    process.e50_s + process.e50_per_c * (ambient_c - process.ambient_ref_c) + batch_offset_s
}

/// Expected achieved β (degrees) for commanded angle `beta_cmd_deg`.
pub fn expected_beta(
    process: &Process,
    preheat_s: f64,
    heating_s: f64,
    beta_cmd_deg: f64,
    ambient_c: f64,
    batch_offset_s: f64,
) -> f64 {
    let e = dose(process, preheat_s, heating_s);
    let excess = e - e50(process, ambient_c, batch_offset_s);
    let phi = 1.0 / (1.0 + (-excess / process.e_width_s).exp());
    let k = process.springback_sat
        + (process.springback_cold - process.springback_sat)
            * (-excess.max(0.0) / process.springback_decay_s).exp();
    let neg = if beta_cmd_deg < 0.0 {
        process.springback_neg_bias
    } else {
        0.0
    };
    let g = (1.0 + process.springback_angle * (beta_cmd_deg.abs() / 45.0 - 1.0) + neg).max(0.0);
    beta_cmd_deg * phi * (1.0 - k * g)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The formula evaluated by hand at the defaults.
    #[test]
    fn matches_formula_by_hand() {
        let p = Process::default();
        // p = 3, h = 1: E = 3.8, E − E50 = 1.05.
        let phi = 1.0 / (1.0 + (-1.05f64 / 0.18).exp());
        let k = 0.044 + (0.16 - 0.044) * (-1.05f64 / 0.6).exp();
        let want = -45.0 * phi * (1.0 - k * 1.0);
        assert!((expected_beta(&p, 3.0, 1.0, -45.0, 20.0, 0.0) - want).abs() < 1e-12);
        // Angle and sign terms: |b| = 60 with neg_bias 0.1.
        let p2 = Process {
            springback_neg_bias: 0.1,
            ..Process::default()
        };
        let g = 1.0 + 0.3 * (60.0 / 45.0 - 1.0) + 0.1;
        let want = -60.0 * phi * (1.0 - k * g);
        assert!((expected_beta(&p2, 3.0, 1.0, -60.0, 20.0, 0.0) - want).abs() < 1e-12);
        // No neg_bias for positive bends.
        let g = 1.0 + 0.3 * (60.0 / 45.0 - 1.0);
        assert!(
            (expected_beta(&p2, 3.0, 1.0, 60.0, 20.0, 0.0) - 60.0 * phi * (1.0 - k * g)).abs()
                < 1e-12
        );
    }

    /// The source paper's heating-time example (docs/process-model.md).
    #[test]
    fn reproduces_the_papers_heating_curve() {
        let p = Process::default();
        let b = |t: f64| expected_beta(&p, t, 0.0, -45.0, 20.0, 0.0);
        assert!(b(2.0).abs() < 1.0, "{}", b(2.0));
        assert!((b(2.5) + 8.0).abs() < 1.0, "{}", b(2.5));
        assert!((b(3.0) + 32.0).abs() < 1.0, "{}", b(3.0));
        assert!((b(3.5) + 41.0).abs() < 1.0, "{}", b(3.5));
        assert!((b(6.0) + 43.0).abs() < 0.1, "{}", b(6.0));
    }

    #[test]
    fn warmer_ambient_and_batches_shift_the_threshold() {
        let p = Process::default();
        let base = expected_beta(&p, 2.75, 0.0, -45.0, 20.0, 0.0);
        assert!(
            expected_beta(&p, 2.75, 0.0, -45.0, 25.0, 0.0) < base,
            "warmer melts sooner"
        );
        // +0.2 s of batch offset is undone by 0.25 s more heating (w = 0.8).
        let shifted = expected_beta(&p, 2.75, 0.25, -45.0, 20.0, 0.2);
        assert!((shifted - base).abs() < 1e-12);
    }
}
