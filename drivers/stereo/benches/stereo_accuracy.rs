//! The stereo measurement's accuracy on rendered pairs (issue 3's table):
//! median and max |β error| and |α error| by group of |β|, and the
//! too-small statuses below 10°.
//!
//!     cargo bench -p planrun-stereo --bench stereo_accuracy
//!
//! `-- --step N` measures every Nth case of the grid; `-- --cases` prints
//! every case; `-- --debug DIR` writes each case's debug images to DIR/NNNN;
//! `-- --seed-offset N` renders every case with other sensor noise (its
//! seed plus N), to tell a method's gain from one noise draw's luck;
//! `-- --noise SD` renders with sensor noise SD grey levels instead of the
//! default 2; `-- --grabs N` measures the mean of N renderings of each
//! specimen, each with its own noise (as `grabs: N` in a cell file; the
//! default is the cell's, 4). `-- --draws K` measures the grid K times, draw
//! d with the seed offset plus 50000·d, and pools them: a median or 95th
//! percentile of |error| / sd from one draw's 141 pairs has a wide sampling
//! interval, K draws narrow it.
//! `-- --bound` adds the information bound (drivers/stereo/src/bound.rs):
//! per group, the α sd that no unbiased method reaches from these images,
//! how many pairs over 0.5° such a method would have on average, and how
//! far the pipeline is from it; `-- --bound-only` prints the bound alone,
//! for 1 to 16 grabs, in seconds.

use sim::simulate::Stat;
use stereo::bound::{Bound, bound};
use stereo::debug::write_debug;
use stereo::pipeline::{Pipeline, Status, image_to_mat};
use stereo::render::{Conditions, Rig, render_mean};
use stereo::testset;

/// α, β, status, β error, α error, l error of one case, and its stated sds
/// of β and α.
type Row = (
    f64,
    f64,
    Status,
    Option<f64>,
    Option<f64>,
    Option<f64>,
    (Option<f64>, Option<f64>),
);

/// The seed offset between two of `--draws`' draws: the second draw is the
/// one documented as `--seed-offset 50000`.
const DRAW_STRIDE: u64 = 50_000;

/// The value after `--name` on the command line.
fn flag<T: std::str::FromStr>(args: &[String], name: &str) -> Option<T> {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .and_then(|s| s.parse().ok())
}

/// The groups of |β| the table reports: label and range.
const GROUPS: [(&str, f64, f64); 5] = [
    ("3 <= |b| < 10", 3.0, 10.0),
    ("10 <= |b| < 20", 10.0, 20.0),
    ("20 <= |b| <= 60", 20.0, 60.0),
    ("60 < |b| <= 70", 60.0, 70.0),
    ("70 < |b| <= 80", 70.0, 80.0),
];

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let step = flag(&args, "--step").unwrap_or(1);
    let show_cases = args.iter().any(|a| a == "--cases");
    let debug_dir: Option<std::path::PathBuf> = flag(&args, "--debug");
    let rig = Rig::standard();
    let mut cond = Conditions::default();
    if let Some(sd) = flag(&args, "--noise") {
        cond.noise_sd = sd;
    }
    let mut pipeline = testset::standard_pipeline(&rig).expect("pipeline");
    let seed_offset: u64 = flag(&args, "--seed-offset").unwrap_or(0);
    let grabs: u32 = flag(&args, "--grabs").unwrap_or(sim::cellfile::DEFAULT_GRABS);
    let draws: u64 = flag(&args, "--draws").unwrap_or(1).max(1);
    // Each draw is the whole grid with its own sensor noise; the specimens
    // repeat, so the pooled figures are over noise, not over more geometry.
    let cases: Vec<testset::Case> = (0..draws)
        .flat_map(|d| {
            let mut g = testset::grid(step);
            for c in &mut g {
                c.seed += seed_offset + DRAW_STRIDE * d;
            }
            g
        })
        .collect();
    let want_bound = args.iter().any(|a| a == "--bound" || a == "--bound-only");
    let bounds: Vec<Option<Bound>> = if want_bound {
        cases
            .iter()
            .map(|c| bound(&rig, &c.specimen, &cond))
            .collect()
    } else {
        Vec::new()
    };
    if args.iter().any(|a| a == "--bound-only") {
        print_bound_only(&cases, &bounds, &cond, &GROUPS);
        return;
    }
    let run = Run {
        rig: &rig,
        cond: &cond,
        grabs,
        debug_dir: debug_dir.as_deref(),
        show_cases,
    };
    let rows = run.measure_all(&mut pipeline, &cases);
    print_groups(&rows, &cond, seed_offset, draws, grabs);
    print_table3(&rows);
    if want_bound {
        print_bound(&rows, &bounds, &cond, grabs, &GROUPS);
    }
    print_not_measured(&rows);
    print_calibration(&rows);
}

/// How the cases are rendered and measured.
struct Run<'a> {
    rig: &'a Rig,
    cond: &'a Conditions,
    grabs: u32,
    debug_dir: Option<&'a std::path::Path>,
    show_cases: bool,
}

impl Run<'_> {
    /// Renders and measures every case (with `--cases`, printing each).
    fn measure_all(&self, pipeline: &mut Pipeline, cases: &[testset::Case]) -> Vec<Row> {
        let (rig, cond, grabs) = (self.rig, self.cond, self.grabs);
        let mut rows: Vec<Row> = Vec::new();
        for (i, c) in cases.iter().enumerate() {
            let b = c.specimen.bend;
            let m = match self.debug_dir {
                None => testset::measure_case(rig, pipeline, c, cond, grabs).expect("measure"),
                Some(dir) => {
                    let (l, r) = render_mean(rig, &c.specimen, cond, c.seed, grabs);
                    let (m, d) = pipeline
                        .measure(&image_to_mat(&l).unwrap(), &image_to_mat(&r).unwrap(), true)
                        .expect("measure");
                    write_debug(&dir.join(format!("{i:04}")), &d.unwrap(), &m)
                        .expect("debug images");
                    m
                }
            };
            let eb = m.beta_deg.map(|x| x - b.beta_deg);
            let ea = m.alpha_deg.map(|x| x - b.alpha_deg);
            let el = m.l_mm.map(|x| x - b.l_mm);
            if self.show_cases {
                println!(
                    "alpha {:6.1} beta {:6.1} l {:5.1} -> {:>15} beta_err {:>8} alpha_err {:>8} l_err {:>8} sd {:>7} {:>7} pts {} / {} rms {:.2?} {:.2?}",
                    b.alpha_deg,
                    b.beta_deg,
                    b.l_mm,
                    m.status.as_str(),
                    eb.map_or("-".into(), |e| format!("{e:+.3}")),
                    ea.map_or("-".into(), |e| format!("{e:+.3}")),
                    el.map_or("-".into(), |e| format!("{e:+.2}")),
                    m.quality
                        .beta_sd_deg
                        .map_or("-".into(), |e| format!("{e:.3}")),
                    m.quality
                        .alpha_sd_deg
                        .map_or("-".into(), |e| format!("{e:.3}")),
                    m.quality.fixed_points,
                    m.quality.free_points,
                    m.quality.fixed_rms_mm,
                    m.quality.free_rms_mm,
                );
            }
            let sd = (m.quality.beta_sd_deg, m.quality.alpha_sd_deg);
            rows.push((b.alpha_deg, b.beta_deg, m.status, eb, ea, el, sd));
        }
        rows
    }
}

/// The error table by group of |β|.
fn print_groups(rows: &[Row], cond: &Conditions, seed_offset: u64, draws: u64, grabs: u32) {
    let offsets = if draws == 1 {
        format!("seed offset {seed_offset}")
    } else {
        format!(
            "{draws} noise draws, seed offsets {seed_offset}..={} by {DRAW_STRIDE}",
            seed_offset + DRAW_STRIDE * (draws - 1)
        )
    };
    println!(
        "\n{} rendered pairs (1280x720, 500 mm, noise sd {} grey levels, {offsets}, mean of {} grab(s)), alpha -30..30 deg",
        rows.len(),
        cond.noise_sd,
        grabs
    );
    println!(
        "{:<18} {:>5} {:>5} {:>10} {:>10} {:>10} {:>10} {:>9} {:>11}",
        "group",
        "pairs",
        "ok",
        "med|b err|",
        "max|b err|",
        "med|a err|",
        "max|a err|",
        "max|l err|",
        "too_small"
    );
    for &(label, lo, hi) in &GROUPS {
        let sel: Vec<_> = rows.iter().filter(|r| in_group(r.1, lo, hi)).collect();
        let eb: Vec<f64> = sel.iter().filter_map(|r| r.3.map(f64::abs)).collect();
        let ea: Vec<f64> = sel.iter().filter_map(|r| r.4.map(f64::abs)).collect();
        let el: Vec<f64> = sel.iter().filter_map(|r| r.5.map(f64::abs)).collect();
        let too_small = sel.iter().filter(|r| r.2 == Status::BetaTooSmall).count();
        let maxb = eb.iter().cloned().fold(f64::NAN, f64::max);
        let maxa = ea.iter().cloned().fold(f64::NAN, f64::max);
        let maxl = el.iter().cloned().fold(f64::NAN, f64::max);
        println!(
            "{:<18} {:>5} {:>5} {:>10.3} {:>10.3} {:>10.3} {:>10.3} {:>9.2} {:>11}",
            label,
            sel.len(),
            eb.len(),
            Stat::of(eb.clone()).median,
            maxb,
            Stat::of(ea.clone()).median,
            maxa,
            maxl,
            too_small
        );
    }
}

/// The errors at the paper's Table 3 angles.
fn print_table3(rows: &[Row]) {
    println!("\nThe paper's Table 3 angles (all alpha):");
    println!(
        "{:>6} {:>5} {:>10} {:>10}",
        "beta", "ok", "med b err", "max|b err|"
    );
    for tb in testset::TABLE3_BETA {
        let sel: Vec<_> = rows.iter().filter(|r| r.1 == tb).collect();
        let e: Vec<f64> = sel.iter().filter_map(|r| r.3).collect();
        let max = e.iter().map(|x| x.abs()).fold(f64::NAN, f64::max);
        println!(
            "{:>6.0} {:>5} {:>+10.3} {:>10.3}",
            tb,
            e.len(),
            Stat::of(e.clone()).median,
            max
        );
    }
}

/// The pairs with a clear bend that were not measured.
fn print_not_measured(rows: &[Row]) {
    let not_ok: Vec<_> = rows
        .iter()
        .filter(|r| r.2 != Status::Ok && r.1.abs() >= 10.0)
        .collect();
    println!("\npairs with |beta| >= 10 not measured: {}", not_ok.len());
    for r in not_ok {
        println!("  alpha {} beta {}: {}", r.0, r.1, r.2.as_str());
    }
}

/// How well the stated standard errors hold on the measured pairs with
/// |β| ≥ 10°, and by group of |β|: the median and 95th percentile of
/// |error| / stated sd (0.67 and 1.96 for a normal error whose sd is the
/// stated one).
fn print_calibration(rows: &[Row]) {
    print_ratios(rows, 10.0, f64::INFINITY, "|beta| >= 10 deg");
    for (lo, hi) in [(10.0, 20.0), (20.0, 60.0), (60.0, 80.0)] {
        print_ratios(rows, lo, hi, &format!("{lo} <= |beta| < {hi} deg"));
    }
}

/// The median and 95th percentile of |error| / stated sd on the measured
/// pairs with lo ≤ |β| < hi (80° included).
fn print_ratios(rows: &[Row], lo: f64, hi: f64, name: &str) {
    let ratios = |pick: &dyn Fn(&Row) -> Option<(f64, f64)>| -> Vec<f64> {
        let mut v: Vec<f64> = rows
            .iter()
            .filter(|r| r.1.abs() >= lo && (r.1.abs() < hi || (hi >= 80.0 && r.1.abs() <= hi)))
            .filter_map(pick)
            .map(|(e, sd)| e.abs() / sd.max(1e-9))
            .collect();
        v.sort_by(f64::total_cmp);
        v
    };
    println!(
        "\n|error| / stated sd, measured pairs with {name} (normal: median 0.67, p95 1.96; 95 % intervals):"
    );
    for (name, v) in [
        ("beta", ratios(&|r| r.3.zip(r.6.0))),
        ("alpha", ratios(&|r| r.4.zip(r.6.1))),
    ] {
        println!("{name:<6} {:>5} pairs  {}", v.len(), z_quantiles(&v));
    }
}

/// The median and 95th percentile (nearest rank) of sorted |error| / sd
/// values, each with its sampling interval.
fn z_quantiles(v: &[f64]) -> String {
    let at = |q: f64| {
        let k = ((q * v.len() as f64).ceil() as usize).clamp(1, v.len().max(1));
        let [lo, hi] = engine::stats::quantile_interval(v, q);
        format!(
            "{:.2} ({lo:.2}..{hi:.2})",
            v.get(k - 1).copied().unwrap_or(f64::NAN)
        )
    };
    format!("median {}  p95 {}", at(0.5), at(0.95))
}

/// |β| in a group, as the table's groups are bounded.
fn in_group(beta: f64, lo: f64, hi: f64) -> bool {
    let a = beta.abs();
    a >= lo && (a < hi || (hi > 20.0 && a <= hi)) && !(lo > 20.0 && a <= lo)
}

/// erfc(x) for x >= 0 (Abramowitz and Stegun 7.1.26, error below 1.5e-7).
fn erfc(x: f64) -> f64 {
    let t = 1.0 / (1.0 + 0.327_591_1 * x);
    let poly = t
        * (0.254_829_592
            + t * (-0.284_496_736
                + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))));
    poly * (-x * x).exp()
}

/// The chance that an unbiased normal error of sd `sd` exceeds `limit`.
fn p_over(sd: f64, limit: f64) -> f64 {
    if sd <= 0.0 {
        return 0.0;
    }
    erfc(limit / (sd * std::f64::consts::SQRT_2))
}

const ALPHA_LIMIT: f64 = 0.5;

/// The bound's table beside the pipeline's errors.
fn print_bound(
    rows: &[Row],
    bounds: &[Option<Bound>],
    cond: &Conditions,
    grabs: u32,
    groups: &[(&str, f64, f64)],
) {
    println!(
        "\nInformation bound on alpha (Cramer-Rao, unknown texture; noise sd {}, {} grab(s)):",
        cond.noise_sd, grabs
    );
    println!(
        "{:<18} {:>5} {:>10} {:>10} {:>10} {:>10} {:>12} {:>12} {:>9}",
        "group",
        "pairs",
        "med sd_a",
        "max sd_a",
        "rms a err",
        "rms/bound",
        "stated/bound",
        "over 0.5 exp",
        "over 0.5"
    );
    let (mut exp_all, mut none_all, mut over_all) = (0.0, 1.0, 0);
    for &(label, lo, hi) in groups {
        let mut sds = Vec::new();
        // The stated sd over the bound's, pair by pair: how far what the
        // pipeline states is from what the images allow.
        let mut stated = Vec::new();
        let (mut err2, mut sd2, mut n, mut over) = (0.0, 0.0, 0usize, 0usize);
        let mut expected = 0.0;
        let mut none = 1.0;
        for (r, b) in rows.iter().zip(bounds) {
            if !in_group(r.1, lo, hi) {
                continue;
            }
            let Some(b) = b else { continue };
            let sd = b.sd(cond.noise_sd, grabs).alpha_deg;
            sds.push(sd);
            let p = p_over(sd, ALPHA_LIMIT);
            expected += p;
            none *= 1.0 - p;
            if let Some(a) = r.6.1 {
                stated.push(a / sd.max(1e-12));
            }
            if let Some(e) = r.4 {
                err2 += e * e;
                sd2 += sd * sd;
                n += 1;
                over += usize::from(e.abs() > ALPHA_LIMIT);
            }
        }
        if lo >= 10.0 {
            exp_all += expected;
            none_all *= none;
            over_all += over;
        }
        let max = sds.iter().cloned().fold(f64::NAN, f64::max);
        println!(
            "{:<18} {:>5} {:>10.3} {:>10.3} {:>10.3} {:>10.2} {:>12.2} {:>12.2} {:>9}",
            label,
            sds.len(),
            Stat::of(sds.clone()).median,
            max,
            (err2 / n.max(1) as f64).sqrt(),
            (err2 / sd2.max(1e-12)).sqrt(),
            Stat::of(stated).median,
            expected,
            over
        );
    }
    println!(
        "|beta| >= 10: pairs over {ALPHA_LIMIT} deg: {over_all}; an efficient unbiased method: {exp_all:.2} expected, none with probability {:.0}%",
        none_all * 100.0
    );
}

/// The bound alone, for several numbers of grabs.
fn print_bound_only(
    cases: &[testset::Case],
    bounds: &[Option<Bound>],
    cond: &Conditions,
    groups: &[(&str, f64, f64)],
) {
    println!(
        "Information bound on alpha (Cramer-Rao, unknown texture), {} specimens, noise sd {}:",
        cases.len(),
        cond.noise_sd
    );
    println!(
        "{:<18} {:>6} {:>10} {:>10} {:>12} {:>10}",
        "group", "grabs", "med sd_a", "max sd_a", "over 0.5 exp", "P(none)"
    );
    for grabs in [1u32, 2, 4, 8, 16] {
        for &(label, lo, hi) in groups.iter().filter(|g| g.1 >= 10.0) {
            let sds: Vec<f64> = cases
                .iter()
                .zip(bounds)
                .filter(|(c, _)| in_group(c.specimen.bend.beta_deg, lo, hi))
                .filter_map(|(_, b)| b.map(|b| b.sd(cond.noise_sd, grabs).alpha_deg))
                .collect();
            let expected: f64 = sds.iter().map(|&s| p_over(s, ALPHA_LIMIT)).sum();
            let none: f64 = sds.iter().map(|&s| 1.0 - p_over(s, ALPHA_LIMIT)).product();
            println!(
                "{:<18} {:>6} {:>10.3} {:>10.3} {:>12.3} {:>9.1}%",
                label,
                grabs,
                Stat::of(sds.clone()).median,
                sds.iter().cloned().fold(f64::NAN, f64::max),
                expected,
                none * 100.0
            );
        }
    }
    let missing = bounds.iter().filter(|b| b.is_none()).count();
    if missing > 0 {
        println!("{missing} specimens without a bound (too little of the tape in view)");
    }
}
