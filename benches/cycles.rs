//! Benchmark of the interpreter's overhead per cycle: the 100,000-cycle
//! factorial of benches/factorial_100k.yaml on the simulated cell with ideal
//! measurement, with its results written (journal and parquet table), as
//! `planrun run` does. Run with `cargo bench --bench cycles`; it prints
//! cycles per second for each of a few repetitions and their median.

use engine::design::Schedule;
use engine::interpreter::{NoHooks, RunStatus, run};
use results::{Journal, RunColumns, SyncPolicy, write_cycles};
use sim::{SimCell, load_cell};
use std::time::Instant;

fn main() {
    let path = "benches/factorial_100k.yaml";
    let plan = engine::plan::parse(path, &std::fs::read_to_string(path).unwrap()).unwrap();
    let cell_file = load_cell("sim").unwrap();
    engine::plan::check_against_cell(&plan, &cell_file.limits).unwrap();
    let dir = std::env::temp_dir().join(format!("planrun-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let repetitions = 5;
    let mut rates = Vec::new();
    for rep in 0..repetitions {
        let journal_path = dir.join(format!("journal-{rep}.jsonl"));
        let t0 = Instant::now();
        let mut cell = SimCell::new(cell_file.clone(), rep);
        let mut schedule = Schedule::new(&plan, rep);
        let mut journal = Journal::create(&journal_path, SyncPolicy::Grouped(1000)).unwrap();
        let summary = run(&plan, &mut schedule, &mut cell, &mut journal, &mut NoHooks);
        let cycles = journal.finish().unwrap();
        let t_run = t0.elapsed();
        let columns = RunColumns {
            run_id: format!("bench-{rep}"),
            plan_name: plan.name.clone(),
            plan_hash: plan.source.hash.clone(),
            program_version: env!("CARGO_PKG_VERSION").into(),
            cell: cell_file.name.clone(),
            material: plan.material.clone(),
            tape_batch: None,
            started_at_ms: 0,
        };
        write_cycles(
            &dir.join(format!("cycles-{rep}.parquet")),
            &columns,
            &cycles,
        )
        .unwrap();
        let total = t0.elapsed();
        assert_eq!(summary.status, RunStatus::Completed);
        assert_eq!(cycles.len(), 100_000);
        let rate = cycles.len() as f64 / total.as_secs_f64();
        println!(
            "rep {rep}: {} cycles in {:.3} s ({:.3} s interpreter + journal, {:.3} s parquet): {:.0} cycles/s",
            cycles.len(),
            total.as_secs_f64(),
            t_run.as_secs_f64(),
            (total - t_run).as_secs_f64(),
            rate
        );
        rates.push(rate);
    }
    rates.sort_by(f64::total_cmp);
    println!(
        "median {:.0} cycles/s ({:.2} µs per cycle, results written); target: 100,000 cycles in under 2 s",
        rates[repetitions as usize / 2],
        1e6 / rates[repetitions as usize / 2]
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
