//! The stereo measurement's time per 1280x720 pair, stage by stage (rectify,
//! matching, segmentation and cloud, split and fit): the median over 24
//! rendered pairs of the accuracy grid, after one warm-up pair.
//!
//!     cargo bench -p planrun-drivers --features stereo --bench stereo_timing
//!
//! `-- --threads N` sets OpenCV's thread count first (default: OpenCV's own).

use drivers::simulate::Stat;
use drivers::stereo::pipeline::{Timings, image_to_mat};
use drivers::stereo::render::{Conditions, Rig, render_pair};
use drivers::stereo::testset;

type Stage = fn(&Timings) -> f64;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if let Some(n) = args
        .iter()
        .position(|a| a == "--threads")
        .and_then(|i| args.get(i + 1))
        .and_then(|s| s.parse::<i32>().ok())
    {
        opencv::core::set_num_threads(n).expect("set threads");
    }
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
    for (l, r) in &pairs {
        let (m, _) = pipeline.measure(l, r, false).expect("measure");
        t.push(m.timings);
    }
    let (rect, min_d, num_d) = pipeline.matching_window();
    println!(
        "\n{} pairs 1280x720; matched region {}x{} px at ({}, {}), disparities {}..{}; OpenCV threads {}",
        t.len(),
        rect.width,
        rect.height,
        rect.x,
        rect.y,
        min_d,
        min_d + num_d,
        opencv::core::get_num_threads().unwrap_or(0)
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
