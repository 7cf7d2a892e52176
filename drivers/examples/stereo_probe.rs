use drivers::stereo::render::{Conditions, Rig};
use drivers::stereo::testset;
fn main() {
    let args: Vec<f64> = std::env::args()
        .skip(1)
        .map(|a| a.parse().unwrap())
        .collect();
    let (a, b, noise) = (args[0], args[1], args[2]);
    let rig = Rig::standard();
    let cond = Conditions {
        noise_sd: noise,
        ..Conditions::default()
    };
    let mut p = testset::standard_pipeline(&rig).unwrap();
    for seed in 0..6 {
        let c = testset::Case {
            specimen: testset::specimen(60.0, a, b),
            seed,
        };
        let m = testset::measure_case(&rig, &mut p, &c, &cond).unwrap();
        println!(
            "{seed} {:?} {} {:?} b {:+.3} a {:+.3} l {:+.2} sd {:?}",
            m.status,
            m.reason,
            m.quality.points,
            m.beta_deg.unwrap_or(f64::NAN) - b,
            m.alpha_deg.unwrap_or(f64::NAN) - a,
            m.l_mm.unwrap_or(f64::NAN) - 60.0,
            m.quality.beta_sd_deg
        );
    }
}
