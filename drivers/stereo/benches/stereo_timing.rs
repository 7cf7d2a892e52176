//! The stereo measurement's time per 1280x720 pair, stage by stage (rectify,
//! matching, segmentation and cloud, split and fit): the median over 24
//! rendered pairs of the accuracy grid, each measured in 5 passes (after one
//! warm-up pair), so that a burst of other work on the machine moves the
//! median little.
//!
//!     cargo bench -p planrun-stereo --bench stereo_timing
//!
//! `-- --passes N` sets the passes; `-- --threads N` OpenCV's thread count
//! (default: OpenCV's own; the pipeline's own stages use every core).

use sim::simulate::Stat;
use stereo::pipeline::{Timings, image_to_mat};
use stereo::render::{Conditions, Rig, render_pair};
use stereo::testset;

type Stage = fn(&Timings) -> f64;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let flag = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1))
            .and_then(|s| s.parse::<i32>().ok())
    };
    if let Some(n) = flag("--threads") {
        opencv::core::set_num_threads(n).expect("set threads");
    }
    let passes = flag("--passes").unwrap_or(5).max(1);
    let rig = Rig::standard();
    let cond = Conditions::default();
    let mut pipeline = testset::standard_pipeline(&rig).expect("pipeline");
    let cases: Vec<_> = testset::grid(7).into_iter().take(24).collect();
    let pairs: Vec<_> = cases
        .iter()
        .map(|c| {
            let (l, r) = render_pair(&rig, &c.specimen, &cond, c.seed);
            (image_to_mat(&l).unwrap(), image_to_mat(&r).unwrap())
        })
        .collect();
    pipeline
        .measure(&pairs[0].0, &pairs[0].1, false)
        .expect("warm-up");
    let mut t: Vec<Timings> = Vec::new();
    for _ in 0..passes {
        for (l, r) in &pairs {
            let (m, _) = pipeline.measure(l, r, false).expect("measure");
            t.push(m.timings);
        }
    }
    let (rect, min_d, num_d) = pipeline.matching_window();
    println!(
        "\n{} pairs 1280x720 x {passes} passes; matched region {}x{} px at ({}, {}), disparities {}..{}; OpenCV threads {}, pipeline threads {}",
        pairs.len(),
        rect.width,
        rect.height,
        rect.x,
        rect.y,
        min_d,
        min_d + num_d,
        opencv::core::get_num_threads().unwrap_or(0),
        stereo::par::threads()
    );
    println!("{:<24} {:>10} {:>10}", "stage", "median ms", "max ms");
    let stages: [(&str, Stage); 5] = [
        ("rectify", |t| t.rectify_ms),
        ("matching (SGBM)", |t| t.matching_ms),
        ("segmentation + cloud", |t| t.segmentation_ms),
        ("split + fit", |t| t.fit_ms),
        ("total", |t| t.total_ms()),
    ];
    for (name, f) in stages {
        let v: Vec<f64> = t.iter().map(f).collect();
        let max = v.iter().cloned().fold(0.0, f64::max);
        println!("{:<24} {:>10.2} {:>10.2}", name, Stat::of(v).median, max);
    }
}
