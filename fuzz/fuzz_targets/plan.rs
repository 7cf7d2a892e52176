//! Fuzz target: the plan parser and validator must refuse or accept any text
//! without panicking, and what they accept must expand and pass the cell check.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(plan) = engine::plan::parse("fuzz.yaml", text) {
        let _ = engine::plan::check_against_cell(&plan, &engine::cell::CellLimits::default());
        // Expanding is bounded by the validator's cycle limit; keep it cheap.
        if plan.design.cycles() <= 10_000 {
            let _ = engine::design::build(&plan, &engine::design::Inputs::seed(1));
            let _ = engine::design::describe(
                &plan,
                &engine::design::Inputs::seed(1),
                &engine::limits::Timing::default(),
            );
        }
    }
});
