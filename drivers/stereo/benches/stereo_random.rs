//! The stereo measurement on a randomised set (testset::random): every pair
//! with its own rig, calibration error, look and scene. It prints the
//! figures issue 15 asks for (by group of |β|: share measured, median, 99th
//! percentile and max |β error|, 99th percentile |α error|), the reasons of
//! the pairs declined, and the factor table: the same figures for the pairs
//! with |β| ≥ 10° by thirds of each factor's range, so that a weakness shows
//! where it is.
//!
//!     cargo bench -p planrun-stereo --bench stereo_random -- --pairs 500 --seed 2
//!
//! `--seed` picks the set (seed 1 is the set the pipeline was developed on;
//! report on others); `--cases` prints every pair with its factors;
//! `--vary NAME,NAME` varies only those factors (the others nominal);
//! `--only 3,17` measures only those pairs (and writes their debug images);
//! `--set fibre=0,blur_px=0.5` fixes those factors (to see what one does);
//! `--debug DIR` writes the debug images of the pairs with |β| ≥ 10° that
//! were declined or are off by more than 0.5° to DIR/NNNN; `--grabs N`
//! averages N grabs per pair (1 by default, as `planrun measure` on one
//! pair; a cell takes 4); `--cache DIR` keeps the rendered pairs in DIR and
//! reads them back on the next run, since rendering takes 50 times longer
//! than measuring.

use std::path::Path;
use std::time::Instant;
use stereo::bound::{Bound, Sd, bound_from_image};
use stereo::debug::write_debug;
use stereo::pipeline::{Options, Pipeline, Status, image_to_mat};
use stereo::render::{Noiseless, grab_pair, render_noiseless_pair};
use stereo::testset::{FACTORS, RandomCase, random_case_with};

/// The value after `--name` on the command line.
fn flag<T: std::str::FromStr>(args: &[String], name: &str) -> Option<T> {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .and_then(|s| s.parse().ok())
}

/// One pair's outcome.
struct Row {
    case: RandomCase,
    status: Status,
    reason: String,
    beta_err: Option<f64>,
    alpha_err: Option<f64>,
    /// The stated standard errors of β and α.
    sd: (Option<f64>, Option<f64>),
    /// The clamped side's tilt from the supply frame's plane and its sd.
    tilt: (Option<f64>, Option<f64>),
    /// The cloud's points, and the fixed and free sides'.
    points: [usize; 3],
    /// The information bound's sds for this pair's noise and grabs.
    bound: Option<Sd>,
}

/// A pair is resolvable if even a method that reaches the information
/// bound would keep β's and α's errors within 0.5° at three standard
/// deviations; beyond it, the images do not hold a bend to that accuracy
/// and the measurement should decline.
const RESOLVABLE_SD_DEG: f64 = 0.5 / 3.0;

impl Row {
    fn beta(&self) -> f64 {
        self.case.case.specimen.bend.beta_deg
    }

    fn resolvable(&self) -> bool {
        self.bound
            .is_some_and(|b| b.beta_deg <= RESOLVABLE_SD_DEG && b.alpha_deg <= RESOLVABLE_SD_DEG)
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = flag(&args, "--pairs").unwrap_or(500);
    let seed: u64 = flag(&args, "--seed").unwrap_or(2);
    let show_cases = args.iter().any(|a| a == "--cases");
    let debug_dir: Option<std::path::PathBuf> = flag(&args, "--debug");
    let vary: Option<String> = flag(&args, "--vary");
    let only: Option<Vec<&str>> = vary.as_deref().map(|v| v.split(',').collect());
    let grabs: u32 = flag(&args, "--grabs").unwrap_or(4);
    let noise_seed: u64 = flag(&args, "--noise-seed").unwrap_or(0);
    let cache: Option<std::path::PathBuf> = flag(&args, "--cache");
    if let Some(names) = &only {
        for name in names {
            assert!(
                FACTORS.iter().any(|f| f.name == *name),
                "--vary: no factor {name:?} (the factors: {})",
                FACTORS.map(|f| f.name).join(", ")
            );
        }
    }
    let (mut render_s, mut measure_s) = (0.0, 0.0);
    let mut rows = Vec::with_capacity(n);
    // `--set name=value,name=value`: those factors fixed.
    let set: Vec<(String, f64)> = flag::<String>(&args, "--set")
        .map(|s| {
            s.split(',')
                .filter_map(|kv| {
                    let (k, v) = kv.split_once('=')?;
                    Some((k.to_string(), v.parse().ok()?))
                })
                .collect()
        })
        .unwrap_or_default();
    for (name, _) in &set {
        assert!(
            FACTORS.iter().any(|f| f.name == *name),
            "--set: no factor {name:?}"
        );
    }
    let picked: Option<String> = flag(&args, "--only");
    let picked: Option<Vec<usize>> =
        picked.map(|p| p.split(',').filter_map(|x| x.parse().ok()).collect());
    for i in 0..n {
        if picked.as_ref().is_some_and(|p| !p.contains(&i)) {
            continue;
        }
        let case = random_case_with(i, seed, only.as_deref(), &set);
        let t0 = Instant::now();
        let key = format!(
            "s{seed}_i{i}_{}{}",
            vary.as_deref().unwrap_or("all"),
            // The calibration and the sensor noise are not in the
            // noiseless images.
            set.iter()
                .filter(|(k, _)| k != "calib_error" && k != "noise_sd")
                .map(|(k, v)| format!("_{k}={v}"))
                .collect::<String>()
        );
        let scene = rendered(cache.as_deref(), &key, &case);
        let (l, r) = grab_pair(
            &scene.left,
            &scene.right,
            case.cond.noise_sd,
            case.case.seed.wrapping_add(noise_seed.wrapping_mul(1000)),
            grabs,
        );
        let bound_sd = scene.bound.map(|b| b.sd(case.cond.noise_sd, grabs));
        let t1 = Instant::now();
        let mut pipeline =
            Pipeline::new(case.calibration.clone(), Options::default()).expect("pipeline");
        let (lm, rm) = (image_to_mat(&l).unwrap(), image_to_mat(&r).unwrap());
        let t2 = Instant::now();
        let (m, debug) = pipeline
            .measure(&lm, &rm, debug_dir.is_some())
            .expect("measure");
        measure_s += t2.elapsed().as_secs_f64();
        render_s += (t1 - t0).as_secs_f64();
        let b = case.case.specimen.bend;
        let row = Row {
            status: m.status,
            reason: m.reason.clone(),
            beta_err: m.beta_deg.map(|x| x - b.beta_deg),
            alpha_err: m.alpha_deg.map(|x| x - b.alpha_deg),
            sd: (m.quality.beta_sd_deg, m.quality.alpha_sd_deg),
            tilt: (m.quality.fixed_tilt_deg, m.quality.fixed_tilt_sd_deg),
            points: [
                m.quality.points,
                m.quality.fixed_points,
                m.quality.free_points,
            ],
            bound: bound_sd,
            case,
        };
        let bad = picked.is_some()
            || row.beta().abs() >= 10.0
                && (row.status != Status::Ok || row.beta_err.is_some_and(|e| e.abs() > 0.5));
        if let (Some(dir), Some(d), true) = (&debug_dir, debug, bad) {
            write_debug(&dir.join(format!("{i:04}")), &d, &m).expect("debug images");
        }
        if show_cases {
            print_case(&row);
        }
        rows.push(row);
    }
    println!(
        "\n{n} randomised pairs (seed {seed}), {grabs} grab(s) each; rendering {:.2} s, measuring {:.3} s a pair",
        render_s / n as f64,
        measure_s / n as f64
    );
    let resolvable = rows.iter().filter(|r| r.resolvable()).count();
    println!(
        "resolvable (the information bound's sd of beta and alpha at most {RESOLVABLE_SD_DEG:.3} deg): {resolvable} of {}",
        rows.len()
    );
    println!("\nAll pairs:");
    print_groups(&rows.iter().collect::<Vec<_>>());
    println!("\nResolvable pairs:");
    print_groups(&rows.iter().filter(|r| r.resolvable()).collect::<Vec<_>>());
    println!("\nNot resolvable pairs:");
    print_groups(&rows.iter().filter(|r| !r.resolvable()).collect::<Vec<_>>());
    print_declined(&rows);
    print_calibration(&rows);
    print_factors(&rows);
}

/// A rendered case: the noiseless pair and the information bound of its
/// left image (`None` where the tape leaves too little in view).
struct Rendered {
    left: Noiseless,
    right: Noiseless,
    bound: Option<Bound>,
}

/// A case's noiseless pair and bound from the cache folder, or rendered
/// (and kept there). The file holds the width and height, the bound (NaN
/// for none) and the two images' grey values, all little-endian.
fn rendered(dir: Option<&Path>, key: &str, case: &RandomCase) -> Rendered {
    let path = dir.map(|d| d.join(format!("{key}.bin")));
    if let Some(bytes) = path.as_ref().and_then(|p| std::fs::read(p).ok()) {
        let word = |k: usize| u32::from_le_bytes(bytes[4 * k..4 * k + 4].try_into().unwrap());
        let float = |k: usize| f32::from_le_bytes(bytes[4 * k..4 * k + 4].try_into().unwrap());
        let (width, height) = (word(0), word(1));
        let n = (width * height) as usize;
        if bytes.len() == 4 * (6 + 2 * n) {
            let image = |k: usize| Noiseless {
                width,
                height,
                grey: (0..n).map(|i| float(6 + k * n + i)).collect(),
            };
            let bound = (!float(2).is_nan()).then(|| Bound {
                alpha_deg: float(2) as f64,
                beta_deg: float(3) as f64,
                l_mm: float(4) as f64,
                pixels: word(5) as usize,
            });
            return Rendered {
                left: image(0),
                right: image(1),
                bound,
            };
        }
    }
    let (left, right) = render_noiseless_pair(&case.rig, &case.case.specimen, &case.cond);
    let bound = bound_from_image(&case.rig, &case.case.specimen, &case.cond, &left);
    if let (Some(path), Some(dir)) = (path, dir) {
        let mut bytes = Vec::with_capacity(4 * (6 + 2 * left.grey.len()));
        bytes.extend(left.width.to_le_bytes());
        bytes.extend(left.height.to_le_bytes());
        let b = bound.map_or([f32::NAN; 3], |b| {
            [b.alpha_deg as f32, b.beta_deg as f32, b.l_mm as f32]
        });
        b.iter().for_each(|x| bytes.extend(x.to_le_bytes()));
        bytes.extend((bound.map_or(0, |b| b.pixels) as u32).to_le_bytes());
        for g in left.grey.iter().chain(&right.grey) {
            bytes.extend(g.to_le_bytes());
        }
        std::fs::create_dir_all(dir).expect("cache folder");
        std::fs::write(&path, bytes).expect("cache file");
    }
    Rendered { left, right, bound }
}

fn opt(v: Option<f64>) -> String {
    v.map_or("-".into(), |e| format!("{e:+.3}"))
}

fn print_case(r: &Row) {
    let b = r.case.case.specimen.bend;
    let factors: Vec<String> = FACTORS
        .iter()
        .zip(&r.case.factors)
        .map(|(f, x)| format!("{}={x:.3}", f.name))
        .collect();
    let bound = r.bound.map_or("-".into(), |b| {
        format!("{:.3} {:.3}", b.beta_deg, b.alpha_deg)
    });
    println!(
        "{:04} l {:.2} alpha {:6.1} beta {:6.1} -> {:>14} beta_err {:>7} alpha_err {:>7} sd {:>7} {:>7} bound {bound} pts {:?} tilt {} {} | {} | {}",
        r.case.index,
        b.l_mm,
        b.alpha_deg,
        b.beta_deg,
        r.status.as_str(),
        opt(r.beta_err),
        opt(r.alpha_err),
        opt(r.sd.0),
        opt(r.sd.1),
        r.points,
        opt(r.tilt.0),
        opt(r.tilt.1),
        factors.join(" "),
        r.reason
    );
}

/// The `q` quantile (nearest rank) of some values.
fn quantile(mut v: Vec<f64>, q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let k = ((q * v.len() as f64).ceil() as usize).clamp(1, v.len());
    v[k - 1]
}

/// Pairs, share measured, median / 99th percentile / max |β error|, 99th
/// percentile |α error| of some rows.
fn figures(rows: &[&Row]) -> String {
    let eb: Vec<f64> = rows
        .iter()
        .filter_map(|r| r.beta_err.map(f64::abs))
        .collect();
    let ea: Vec<f64> = rows
        .iter()
        .filter_map(|r| r.alpha_err.map(f64::abs))
        .collect();
    format!(
        "{:>5} {:>6.1}% {:>9.3} {:>9.3} {:>9.3} {:>9.3}",
        rows.len(),
        100.0 * eb.len() as f64 / rows.len().max(1) as f64,
        quantile(eb.clone(), 0.5),
        quantile(eb.clone(), 0.99),
        quantile(eb, 1.0),
        quantile(ea, 0.99),
    )
}

const HEADER: &str = "pairs measured  med|b e|  p99|b e|  max|b e|  p99|a e|";

fn print_groups(rows: &[&Row]) {
    println!("\n{:<20} {HEADER}", "|beta| group");
    for (label, lo, hi) in [
        ("|b| < 3", 0.0, 3.0),
        ("3 <= |b| < 10", 3.0, 10.0),
        ("10 <= |b| < 20", 10.0, 20.0),
        ("20 <= |b| < 60", 20.0, 60.0),
        ("60 <= |b| <= 80", 60.0, 80.1),
        ("|b| >= 10", 10.0, 80.1),
    ] {
        let sel: Vec<&Row> = rows
            .iter()
            .copied()
            .filter(|r| r.beta().abs() >= lo && r.beta().abs() < hi)
            .collect();
        println!("{label:<20} {}", figures(&sel));
    }
    let over: Vec<&Row> = rows
        .iter()
        .copied()
        .filter(|r| r.beta_err.is_some_and(|e| e.abs() > 1.0))
        .collect();
    println!("pairs reported with |beta error| > 1.0 deg: {}", over.len());
    for r in over {
        print_case(r);
    }
}

/// How many pairs each status declined, by |β| ≥ 10° or below.
fn print_declined(rows: &[Row]) {
    println!("\n{:<16} {:>9} {:>9}", "declined", "|b| >= 10", "|b| < 10");
    for status in [
        Status::TooFewPoints,
        Status::NoSplit,
        Status::BetaTooSmall,
        Status::PoorFit,
        Status::Uncertain,
    ] {
        let count = |big: bool| {
            rows.iter()
                .filter(|r| r.status == status && (r.beta().abs() >= 10.0) == big)
                .count()
        };
        println!(
            "{:<16} {:>9} {:>9}",
            status.as_str(),
            count(true),
            count(false)
        );
    }
}

/// How well the stated standard errors hold on the measured |β| ≥ 10°
/// pairs: the median and 95th percentile of |error| / stated sd, which
/// are 0.67 and 1.96 for a normal error whose sd is the stated one.
fn print_calibration(rows: &[Row]) {
    let ratios = |f: &dyn Fn(&Row) -> Option<(f64, f64)>| -> Vec<f64> {
        rows.iter()
            .filter(|r| r.beta().abs() >= 10.0)
            .filter_map(f)
            .map(|(e, sd)| e.abs() / sd.max(1e-9))
            .collect()
    };
    let beta = ratios(&|r| r.beta_err.zip(r.sd.0));
    let alpha = ratios(&|r| r.alpha_err.zip(r.sd.1));
    println!(
        "\n|error| / stated sd, measured pairs with |beta| >= 10 deg (normal: median 0.67, p95 1.96; 95 % intervals):"
    );
    for (name, mut v) in [("beta", beta), ("alpha", alpha)] {
        v.sort_by(f64::total_cmp);
        let at = |q: f64| {
            let [lo, hi] = engine::stats::quantile_interval(&v, q);
            format!("{:.2} ({lo:.2}..{hi:.2})", quantile(v.clone(), q))
        };
        println!(
            "{name:<6} {:>5} pairs  median {}  p95 {}",
            v.len(),
            at(0.5),
            at(0.95)
        );
    }
}

/// The figures of the |β| ≥ 10° pairs by thirds of each factor's range.
fn print_factors(rows: &[Row]) {
    println!(
        "\nBy factor, pairs with |beta| >= 10 deg, each factor's range in thirds:\n{:<18} {:>17} {HEADER}",
        "factor", "range"
    );
    let big: Vec<&Row> = rows.iter().filter(|r| r.beta().abs() >= 10.0).collect();
    for (k, f) in FACTORS.iter().enumerate() {
        for third in 0..3 {
            let w = (f.hi - f.lo) / 3.0;
            let (lo, hi) = (f.lo + w * third as f64, f.lo + w * (third + 1) as f64);
            let sel: Vec<&Row> = big
                .iter()
                .copied()
                .filter(|r| {
                    let x = r.case.factors[k];
                    x >= lo && (x < hi || third == 2)
                })
                .collect();
            let name = if third == 0 { f.name } else { "" };
            println!(
                "{name:<18} {:>17} {}",
                format!("{lo:.3}..{hi:.3}"),
                figures(&sel)
            );
        }
    }
}
