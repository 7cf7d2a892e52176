//! Property tests of design expansion over generated sweeps and factorials:
//! every point of the factor product appears exactly `replicates` times, once
//! per replicate index; levels are the ones written; the order's seed alone
//! fixes a randomised order; and the dry-run estimate adds up.

use engine::cell::Timing;
use engine::design::{Schedule, expand, points};
use engine::plan::parse;
use proptest::prelude::*;

fn levels() -> impl Strategy<Value = Vec<f64>> {
    prop::collection::btree_set(0u32..40, 1..5)
        .prop_map(|s| s.into_iter().map(|v| v as f64 * 0.25).collect())
}

fn yaml_list(v: &[f64]) -> String {
    format!(
        "[{}]",
        v.iter()
            .map(|x| x.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn factorial_expansion_is_complete_and_balanced(
        pre in levels(),
        heat in levels(),
        betas in prop::collection::btree_set(-80i32..=80, 1..4),
        replicates in 1u32..4,
        randomise in any::<bool>(),
        seed in any::<u32>(),
    ) {
        let betas: Vec<f64> = betas.into_iter().filter(|b| *b != 0).map(f64::from).collect();
        prop_assume!(!betas.is_empty());
        let order = if randomise { format!("order: {{randomise: true, seed: {seed}}}") } else { "order: {randomise: false}".into() };
        let text = format!(
            "version: 1\nname: p\nmaterial: M\nspecimen: {{length_mm: 120, l_mm: 60}}\ndesign:\n  factorial:\n    preheat_s: {{values: {}}}\n    heating_s: {{values: {}}}\n    beta_deg: {{values: {}}}\n  replicates: {replicates}\n  {order}\n",
            yaml_list(&pre), yaml_list(&heat), yaml_list(&betas)
        );
        let plan = parse("p.yaml", &text).unwrap();
        let pts = points(&plan);
        prop_assert_eq!(pts.len(), pre.len() * heat.len() * betas.len());
        let cycles = expand(&plan, 7);
        prop_assert_eq!(cycles.len(), pts.len() * replicates as usize);
        for p in &pts {
            prop_assert!(pre.contains(&p.preheat_s) && heat.contains(&p.heating_s) && betas.contains(&p.beta_target_deg));
            let mut reps: Vec<u32> = cycles.iter().filter(|c| c.point == p.point).map(|c| c.replicate).collect();
            reps.sort();
            prop_assert_eq!(reps, (0..replicates).collect::<Vec<_>>());
            prop_assert!(cycles.iter().filter(|c| c.point == p.point).all(|c| c.preheat_s == p.preheat_s && c.heating_s == p.heating_s && c.beta_cmd_deg == p.beta_target_deg));
        }
        // Distinct points are distinct combinations.
        let mut combos: Vec<(u64, u64, u64)> = pts.iter().map(|p| (p.preheat_s.to_bits(), p.heating_s.to_bits(), p.beta_target_deg.to_bits())).collect();
        combos.sort();
        combos.dedup();
        prop_assert_eq!(combos.len(), pts.len());
        // The order's own seed fixes the order, whatever the run's seed.
        prop_assert_eq!(&cycles, &expand(&plan, 12345));
        if !randomise {
            let in_order: Vec<(u32, u32)> = cycles.iter().map(|c| (c.replicate, c.point)).collect();
            let mut sorted = in_order.clone();
            sorted.sort();
            prop_assert_eq!(in_order, sorted);
        }
        let t = Timing::default();
        let e = Schedule::new(&plan, 7).estimate(&plan, &t);
        let want: f64 = cycles.iter().map(|c| t.cycle_s(120.0, c.preheat_s, c.heating_s, c.beta_cmd_deg)).sum();
        prop_assert!((e.cell_time_s - want).abs() < 1e-6);
        prop_assert!((e.tape_mm - 120.0 * cycles.len() as f64).abs() < 1e-9);
    }

    #[test]
    fn ranges_give_exact_levels_within_bounds(from in 0u32..20, n in 0u32..30, step in 1u32..8) {
        let (from, step) = (from as f64 * 0.1, step as f64 * 0.05);
        let to = from + n as f64 * step;
        let text = format!(
            "version: 1\nname: p\nmaterial: M\nspecimen: {{length_mm: 120, l_mm: 60, beta_deg: -45}}\nfixed: {{preheat_s: 1}}\ndesign:\n  sweep: {{heating_s: {{from: {from}, to: {to}, step: {step}}}}}\n"
        );
        let plan = parse("p.yaml", &text).unwrap();
        let pts = points(&plan);
        prop_assert_eq!(pts.len(), n as usize + 1);
        for (i, p) in pts.iter().enumerate() {
            prop_assert!((p.heating_s - (from + i as f64 * step)).abs() < 1e-9);
            prop_assert!(p.heating_s <= to + 1e-9 && p.heating_s >= from - 1e-9);
        }
    }
}
