//! Cell files: which cell to drive and its parameters: the simulated cell
//! (`kind: sim`, its process model) or a cell reached over the network
//! (`kind: remote`: the robot's KukaVarProxy address, the supply unit's CAN
//! interface or socketcand endpoint, the camera, timeouts; the real cell or
//! the cell simulator). Every key has the documented default, so a cell file
//! names only what it changes; unknown keys are refused.

use crate::Error;
use engine::cell::{CellLimits, Tape, Timing};
use engine::error::Issue;
use engine::locate::issue_at;
use schemars::JsonSchema;
use serde::Deserialize;

/// The embedded default simulated cell.
pub const DEFAULT_SIM: &str = include_str!("../../../cells/sim.yaml");

#[derive(Debug, Clone, PartialEq, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(
    title = "planrun cell file",
    description = "A cell for planrun: its limits, timing and, for the simulated cell, its process model."
)]
pub struct CellFile {
    #[schemars(range(min = 1, max = 1))]
    pub version: u32,
    pub name: String,
    pub kind: CellKind,
    #[serde(default)]
    pub limits: CellLimits,
    /// The tape the supply unit is loaded with: what a CAD shape's width
    /// must match (`planrun geometry from-cad`) and exported preforms have.
    #[serde(default)]
    pub tape: Tape,
    #[serde(default)]
    pub timing: Timing,
    #[serde(default)]
    pub process: Process,
    #[serde(default)]
    pub environment: Environment,
    #[serde(default)]
    pub batches: Vec<Batch>,
    #[serde(default)]
    pub measurement: MeasurementConfig,
    #[serde(default)]
    pub faults: Faults,
    /// Where the parts of a `kind: remote` cell are (required for it, refused
    /// for a simulated cell).
    #[serde(default)]
    pub remote: Option<RemoteConfig>,
    /// Wall-clock seconds per simulated second: 0 runs as fast as it can, 1
    /// in real time (demonstrations, and tests that must catch a run
    /// mid-cycle).
    #[serde(default)]
    #[schemars(range(min = 0))]
    pub real_time: f64,
    /// The file's text, kept with every run.
    #[serde(skip)]
    pub source: String,
    #[serde(skip)]
    pub path: String,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum CellKind {
    Sim,
    /// The robot over KukaVarProxy, the supply unit over CAN, the camera:
    /// the real cell, or `planrun cell-sim` standing in for it.
    Remote,
}

impl CellKind {
    pub fn as_str(&self) -> &'static str {
        match self {
            CellKind::Sim => "sim",
            CellKind::Remote => "remote",
        }
    }
}

/// The parts of a remote cell (cells/real.yaml documents every key).
#[derive(Debug, Clone, PartialEq, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RemoteConfig {
    pub robot: RobotConfig,
    pub can: CanConfig,
    pub camera: CameraConfig,
    #[serde(default)]
    pub timeouts: RemoteTimeouts,
}

/// The robot controller, running krl/planrun_bend.src, behind KukaVarProxy.
#[derive(Debug, Clone, PartialEq, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    /// `host:port` of KukaVarProxy (port 7000 on the controller).
    pub address: String,
    /// A REAL variable that holds the cell's clock in seconds; without it the
    /// cell's clock is this computer's (seconds since the cell was opened).
    /// The cell simulator publishes its simulated clock as `PR_CLOCK`.
    #[serde(default)]
    pub clock_var: Option<String>,
}

/// The supply unit's CAN bus: a local SocketCAN interface or a socketcand
/// daemon (exactly one of `socketcan` and `socketcand`).
#[derive(Debug, Clone, PartialEq, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CanConfig {
    /// A local SocketCAN interface, e.g. `can0` (needs planrun built with the
    /// drivers' `socketcan` feature, as the shipped binary is).
    #[serde(default)]
    pub socketcan: Option<String>,
    /// `host:port` of a socketcand daemon (port 29536), or of `planrun cell-sim`.
    #[serde(default)]
    pub socketcand: Option<String>,
    /// The bus socketcand opens for us.
    #[serde(default = "default_bus")]
    pub bus: String,
}

fn default_bus() -> String {
    "can0".into()
}

/// Where the measurement comes from (exactly one).
#[derive(Debug, Clone, PartialEq, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CameraConfig {
    /// `host:port` of the cell simulator's sim camera endpoint.
    #[serde(default)]
    pub sim: Option<String>,
    /// The stereo camera, measured by the stereo pipeline.
    #[serde(default)]
    pub stereo: Option<StereoConfig>,
}

#[derive(Debug, Clone, PartialEq, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct StereoConfig {
    /// The left and right camera devices, e.g. `/dev/video0`, `/dev/video2`.
    #[serde(default)]
    pub devices: Vec<String>,
    /// Or a folder of recorded pairs (`NNNN_left.png`, `NNNN_right.png`),
    /// replayed in order, one per specimen.
    #[serde(default)]
    pub replay: Option<String>,
    /// The stereo calibration file (OpenCV YAML).
    pub calibration: String,
    /// Pairs grabbed per specimen and averaged (1 to 16; devices only, and
    /// 4 for them by default): the specimen stands still, so the mean
    /// divides the sensor noise by about √grabs.
    #[serde(default)]
    pub grabs: Option<u32>,
}

impl StereoConfig {
    /// The pairs to average per specimen: as given, or 1 for a replayed
    /// folder (one pair per specimen) and `DEFAULT_GRABS` for devices.
    pub fn grabs(&self) -> u32 {
        self.grabs.unwrap_or(if self.replay.is_some() {
            1
        } else {
            DEFAULT_GRABS
        })
    }
}

/// How long the remote cell waits, s. A step that takes longer faults.
#[derive(Debug, Clone, PartialEq, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct RemoteTimeouts {
    /// Opening a TCP connection.
    pub connect_s: f64,
    /// One KukaVarProxy or sim-camera reply.
    pub reply_s: f64,
    /// A supply-unit ack, beyond the command's own duration.
    pub ack_s: f64,
    /// A robot motion's completion, beyond its planned duration.
    pub motion_margin_s: f64,
    /// How often the driver sends the supply unit its keep-alive.
    pub keepalive_period_s: f64,
}

impl Default for RemoteTimeouts {
    fn default() -> Self {
        RemoteTimeouts {
            connect_s: 3.0,
            reply_s: 1.0,
            ack_s: 1.0,
            motion_margin_s: 5.0,
            keepalive_period_s: 0.1,
        }
    }
}

/// The process model's parameters (docs/process-model.md, keys under `process:`).
#[derive(Debug, Clone, PartialEq, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct Process {
    pub heating_weight: f64,
    pub e50_s: f64,
    pub e_width_s: f64,
    pub e50_per_c: f64,
    pub ambient_ref_c: f64,
    pub springback_sat: f64,
    pub springback_cold: f64,
    pub springback_decay_s: f64,
    pub springback_angle: f64,
    pub springback_neg_bias: f64,
    pub scatter_deg: f64,
    pub alpha_scatter_deg: f64,
    pub feed_scatter_mm: f64,
    pub overheat_s: f64,
}

impl Default for Process {
    fn default() -> Self {
        Process {
            heating_weight: 0.8,
            e50_s: 2.75,
            e_width_s: 0.18,
            e50_per_c: -0.04,
            ambient_ref_c: 20.0,
            springback_sat: 0.044,
            springback_cold: 0.16,
            springback_decay_s: 0.6,
            springback_angle: 0.3,
            springback_neg_bias: 0.0,
            scatter_deg: 0.6,
            alpha_scatter_deg: 0.2,
            feed_scatter_mm: 0.2,
            overheat_s: 7.0,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct Environment {
    pub ambient_c: f64,
    pub ambient_daily_c: f64,
    pub ambient_walk_c_per_sqrt_h: f64,
    /// Time of day (hours) at which the simulated clock starts.
    pub start_hour: f64,
}

impl Default for Environment {
    fn default() -> Self {
        Environment {
            ambient_c: 20.0,
            ambient_daily_c: 0.0,
            ambient_walk_c_per_sqrt_h: 0.0,
            start_hour: 8.0,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Batch {
    pub after_specimens: u64,
    pub e50_offset_s: f64,
}

/// Deterministic fault injection: the specimens (0-based, in run order) at
/// which a part of the simulated cell fails, for testing fault handling.
#[derive(Debug, Clone, Default, PartialEq, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct Faults {
    /// The robot faults during the bend (the lamp goes off, nothing is measured).
    pub robot_at_specimens: Vec<u64>,
    /// The measurement finds no reliable result.
    pub measurement_at_specimens: Vec<u64>,
    /// Chance that the robot faults during a bend (drawn from a stream of
    /// its own, so the process noise stays that of the fault-free run).
    #[schemars(range(min = 0, max = 1))]
    pub robot_rate: f64,
    /// Chance that a measurement finds no reliable result.
    #[schemars(range(min = 0, max = 1))]
    pub measurement_rate: f64,
    /// The process dies (as in a power cut) after this many pieces are cut.
    pub crash_after_cycles: Option<u64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum MeasurementMode {
    Ideal,
    Stereo,
}

#[derive(Debug, Clone, PartialEq, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct MeasurementConfig {
    pub mode: MeasurementMode,
    pub beta_noise_deg: f64,
    pub alpha_noise_deg: f64,
    pub l_noise_mm: f64,
    /// Stereo mode: pairs rendered per specimen (each with its own sensor
    /// noise) and averaged before measuring, 1 to 16 (default 4).
    pub grabs: u32,
}

impl Default for MeasurementConfig {
    fn default() -> Self {
        MeasurementConfig {
            mode: MeasurementMode::Ideal,
            beta_noise_deg: 0.5,
            alpha_noise_deg: 0.3,
            l_noise_mm: 0.3,
            grabs: DEFAULT_GRABS,
        }
    }
}

/// The most pairs a stereo measurement averages per specimen.
pub const MAX_GRABS: u32 = 16;

/// The pairs a stereo measurement averages per specimen unless told: one
/// pair's sensor noise (sd 2 grey levels) leaves α at |β| = 10° with an sd
/// of 0.21–0.29° even at the information bound (stereo::bound), so that one
/// pair in a few dozen misses 0.5°; four grabs halve it, for about 0.1 s of
/// camera time per specimen.
pub const DEFAULT_GRABS: u32 = 4;

/// The cell files' JSON Schema, generated from these types.
pub fn schema() -> schemars::Schema {
    schemars::schema_for!(CellFile)
}

/// Reads and validates the cell file at `path`; `sim` names the embedded default.
pub fn load_cell(path: &str) -> Result<CellFile, Error> {
    if path == "sim" {
        return parse("<embedded sim cell>", DEFAULT_SIM);
    }
    let text = std::fs::read_to_string(path).map_err(|cause| Error::Read {
        path: path.to_string(),
        cause,
    })?;
    parse(path, &text)
}

/// Parses and validates cell-file `text` read from `file`.
pub fn parse(file: &str, text: &str) -> Result<CellFile, Error> {
    let mut cell: CellFile = engine::yaml::parse_file(file, text)?;
    cell.source = text.to_string();
    cell.path = file.to_string();
    let issues = check(&cell, text);
    if issues.is_empty() {
        Ok(cell)
    } else {
        Err(engine::Error::Invalid {
            file: file.to_string(),
            issues,
        }
        .into())
    }
}

fn check(c: &CellFile, text: &str) -> Vec<Issue> {
    let mut issues = Vec::new();
    let mut bad = |path: &str, msg: String| issues.push(issue_at(text, path, msg));
    if c.version != 1 {
        bad(
            "version",
            format!(
                "cell-file version {} is not supported; this planrun reads version 1",
                c.version
            ),
        );
    }
    check_limits(c, &mut bad);
    for (k, v) in [
        ("width_mm", c.tape.width_mm),
        ("thickness_mm", c.tape.thickness_mm),
    ] {
        if !(v.is_finite() && v > 0.0) {
            bad(&format!("tape.{k}"), format!("must be positive (got {v})"));
        }
    }
    check_timing(c, &mut bad);
    check_process(c, &mut bad);
    check_environment(c, &mut bad);
    check_remote(c, &mut bad);
    check_measurement(c, &mut bad);
    issues
}

/// The limits: a positive lamp limit, ranges with min below max.
fn check_limits(c: &CellFile, bad: &mut impl FnMut(&str, String)) {
    let l = &c.limits;
    if !(l.max_lamp_on_s.is_finite() && l.max_lamp_on_s > 0.0) {
        bad("limits.max_lamp_on_s", "must be greater than zero".into());
    }
    for (k, iv) in [
        ("beta_deg", l.beta_deg),
        ("alpha_deg", l.alpha_deg),
        ("l_mm", l.l_mm),
        ("length_mm", l.length_mm),
    ] {
        if !(iv.min.is_finite() && iv.max.is_finite() && iv.min < iv.max) {
            bad(
                &format!("limits.{k}"),
                format!("min ({}) must be below max ({})", iv.min, iv.max),
            );
        }
    }
}

/// The step times: speeds positive, durations non-negative.
fn check_timing(c: &CellFile, bad: &mut impl FnMut(&str, String)) {
    let t = &c.timing;
    for (k, v, strict) in [
        ("feed_speed_mm_s", t.feed_speed_mm_s, true),
        ("bend_speed_deg_s", t.bend_speed_deg_s, true),
        ("clamp_s", t.clamp_s, false),
        ("grip_s", t.grip_s, false),
        ("release_s", t.release_s, false),
        ("measure_s", t.measure_s, false),
        ("cut_s", t.cut_s, false),
        ("return_s", t.return_s, false),
    ] {
        if !v.is_finite() || v < 0.0 || (strict && v == 0.0) {
            bad(
                &format!("timing.{k}"),
                format!(
                    "must be {} (got {v})",
                    if strict { "positive" } else { "non-negative" }
                ),
            );
        }
    }
}

/// The process model's parameters (docs/process-model.md).
fn check_process(c: &CellFile, bad: &mut impl FnMut(&str, String)) {
    let p = &c.process;
    for (k, v) in [
        ("e_width_s", p.e_width_s),
        ("springback_decay_s", p.springback_decay_s),
        ("overheat_s", p.overheat_s),
    ] {
        if !(v.is_finite() && v > 0.0) {
            bad(
                &format!("process.{k}"),
                format!("must be positive (got {v})"),
            );
        }
    }
    for (k, v) in [
        ("heating_weight", p.heating_weight),
        ("scatter_deg", p.scatter_deg),
        ("alpha_scatter_deg", p.alpha_scatter_deg),
        ("feed_scatter_mm", p.feed_scatter_mm),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            bad(
                &format!("process.{k}"),
                format!("must be non-negative (got {v})"),
            );
        }
    }
    for (k, v) in [
        ("springback_sat", p.springback_sat),
        ("springback_cold", p.springback_cold),
    ] {
        if !(v.is_finite() && (0.0..1.0).contains(&v)) {
            bad(
                &format!("process.{k}"),
                format!("a springback fraction must be in [0, 1) (got {v})"),
            );
        }
    }
    for (k, v) in [
        ("e50_s", p.e50_s),
        ("e50_per_c", p.e50_per_c),
        ("ambient_ref_c", p.ambient_ref_c),
        ("springback_angle", p.springback_angle),
        ("springback_neg_bias", p.springback_neg_bias),
    ] {
        if !v.is_finite() {
            bad(&format!("process.{k}"), "must be a finite number".into());
        }
    }
}

/// The environment, the batches, the injected faults and the real-time factor.
fn check_environment(c: &CellFile, bad: &mut impl FnMut(&str, String)) {
    let e = &c.environment;
    if !(e.ambient_c.is_finite() && e.ambient_daily_c.is_finite() && e.ambient_daily_c >= 0.0) {
        bad(
            "environment",
            "ambient_c must be finite and ambient_daily_c non-negative".into(),
        );
    }
    if !(e.ambient_walk_c_per_sqrt_h.is_finite() && e.ambient_walk_c_per_sqrt_h >= 0.0) {
        bad(
            "environment.ambient_walk_c_per_sqrt_h",
            "must be non-negative".into(),
        );
    }
    if !(0.0..24.0).contains(&e.start_hour) {
        bad(
            "environment.start_hour",
            "must be a time of day in [0, 24)".into(),
        );
    }
    if c.batches
        .windows(2)
        .any(|w| w[1].after_specimens < w[0].after_specimens)
    {
        bad("batches", "must be in order of after_specimens".into());
    }
    for (k, v) in [
        ("robot_rate", c.faults.robot_rate),
        ("measurement_rate", c.faults.measurement_rate),
    ] {
        if !(0.0..=1.0).contains(&v) {
            bad(
                &format!("faults.{k}"),
                format!("a rate must be in [0, 1] (got {v})"),
            );
        }
    }
    if !(c.real_time.is_finite() && c.real_time >= 0.0) {
        bad("real_time", "must be a non-negative factor".into());
    }
}

/// The simulated measurement.
fn check_measurement(c: &CellFile, bad: &mut impl FnMut(&str, String)) {
    // Whether this build has the stereo measurement is the binary's to
    // check (measure::Models::check): the file itself is valid.
    let m = &c.measurement;
    if !(1..=MAX_GRABS).contains(&m.grabs) {
        bad(
            "measurement.grabs",
            format!(
                "pairs per specimen must be 1 to {MAX_GRABS} (got {})",
                m.grabs
            ),
        );
    }
    for (k, v) in [
        ("beta_noise_deg", m.beta_noise_deg),
        ("alpha_noise_deg", m.alpha_noise_deg),
        ("l_noise_mm", m.l_noise_mm),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            bad(
                &format!("measurement.{k}"),
                format!("must be non-negative (got {v})"),
            );
        }
    }
}

fn check_remote(c: &CellFile, bad: &mut impl FnMut(&str, String)) {
    let Some(r) = &c.remote else {
        if c.kind == CellKind::Remote {
            bad(
                "kind",
                "a `kind: remote` cell needs a `remote:` section (robot, can, camera)".into(),
            );
        }
        return;
    };
    if c.kind != CellKind::Remote {
        bad(
            "remote",
            "only a `kind: remote` cell has a `remote:` section".into(),
        );
    } else {
        // The simulated cell's keys would be silently ignored by a remote cell.
        for (k, set) in [
            ("process", c.process != Process::default()),
            ("environment", c.environment != Environment::default()),
            ("batches", !c.batches.is_empty()),
            ("measurement", c.measurement != MeasurementConfig::default()),
            ("faults", c.faults != Faults::default()),
            ("real_time", c.real_time != 0.0),
        ] {
            if set {
                bad(
                    k,
                    format!(
                        "`{k}` is the simulated cell's; a remote cell has none (run `planrun cell-sim --cell FILE` with it)"
                    ),
                );
            }
        }
    }
    check_remote_parts(r, bad);
    let t = &r.timeouts;
    for (k, v) in [
        ("connect_s", t.connect_s),
        ("reply_s", t.reply_s),
        ("ack_s", t.ack_s),
        ("motion_margin_s", t.motion_margin_s),
        ("keepalive_period_s", t.keepalive_period_s),
    ] {
        if !(v.is_finite() && v > 0.0 && v <= 600.0) {
            bad(
                &format!("remote.timeouts.{k}"),
                format!("must be in (0, 600] s (got {v})"),
            );
        }
    }
}

/// Whether `s` is host:port.
fn address(s: &str) -> bool {
    s.rsplit_once(':')
        .is_some_and(|(h, p)| !h.is_empty() && p.parse::<u16>().is_ok())
}

/// A remote cell's robot, CAN bus and camera.
fn check_remote_parts(r: &RemoteConfig, bad: &mut impl FnMut(&str, String)) {
    if !address(&r.robot.address) {
        bad(
            "remote.robot.address",
            format!("`{}` is not host:port", r.robot.address),
        );
    }
    match (&r.can.socketcan, &r.can.socketcand) {
        (Some(_), None) => {}
        (None, Some(a)) if address(a) => {}
        (None, Some(a)) => bad("remote.can.socketcand", format!("`{a}` is not host:port")),
        _ => bad(
            "remote.can",
            "name exactly one of `socketcan` (an interface) and `socketcand` (host:port)".into(),
        ),
    }
    match (&r.camera.sim, &r.camera.stereo) {
        (Some(a), None) if !address(a) => {
            bad("remote.camera.sim", format!("`{a}` is not host:port"))
        }
        (Some(_), None) => {}
        (None, Some(st)) => {
            if !(1..=MAX_GRABS).contains(&st.grabs()) {
                bad(
                    "remote.camera.stereo.grabs",
                    format!(
                        "pairs per specimen must be 1 to {MAX_GRABS} (got {})",
                        st.grabs()
                    ),
                );
            } else if st.grabs() > 1 && st.replay.is_some() {
                bad(
                    "remote.camera.stereo.grabs",
                    "a replayed folder holds one pair per specimen: grabs must be 1".into(),
                );
            }
        }
        _ => bad(
            "remote.camera",
            "name exactly one of `sim` (host:port) and `stereo`".into(),
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_default_matches_process_model_defaults() {
        let c = load_cell("sim").unwrap();
        assert_eq!(c.process, Process::default());
        assert_eq!(c.environment, Environment::default());
        assert_eq!(c.measurement, MeasurementConfig::default());
        assert_eq!(c.limits, CellLimits::default());
        assert_eq!(c.timing, Timing::default());
    }

    #[test]
    fn partial_file_takes_defaults() {
        let c = parse(
            "t.yaml",
            "version: 1\nname: t\nkind: sim\nprocess: {springback_angle: 0.6}\n",
        )
        .unwrap();
        assert_eq!(c.process.springback_angle, 0.6);
        assert_eq!(c.process.e50_s, 2.75);
    }

    #[test]
    fn unknown_key_is_refused_with_position_and_suggestion() {
        let e = parse(
            "t.yaml",
            "version: 1\nname: t\nkind: sim\nprocess:\n  e50: 2.0\n",
        )
        .unwrap_err();
        let Error::CellFile(engine::Error::Syntax { issues, .. }) = e else {
            panic!("{e}")
        };
        assert_eq!(issues[0].line, Some(5));
        assert_eq!(issues[0].suggestion.as_deref(), Some("e50_s"));
    }

    #[test]
    fn remote_cells_name_their_parts() {
        let ok = "version: 1\nname: r\nkind: remote\nremote:\n  robot: {address: \"10.0.0.2:7000\"}\n  can: {socketcand: \"127.0.0.1:29536\"}\n  camera: {sim: \"127.0.0.1:7010\"}\n";
        let c = parse("r.yaml", ok).unwrap();
        let r = c.remote.unwrap();
        assert_eq!(r.can.bus, "can0");
        assert_eq!(r.timeouts, RemoteTimeouts::default());
        let issues = |text: &str| match parse("r.yaml", text).unwrap_err() {
            Error::CellFile(engine::Error::Invalid { issues, .. }) => {
                issues.into_iter().map(|i| i.path).collect::<Vec<_>>()
            }
            e => panic!("{e}"),
        };
        assert_eq!(issues("version: 1\nname: r\nkind: remote\n"), ["kind"]);
        let both = ok.replace("{socketcand:", "{socketcan: can0, socketcand:");
        assert_eq!(issues(&both), ["remote.can"]);
        let port = ok.replace("10.0.0.2:7000", "10.0.0.2");
        assert_eq!(issues(&port), ["remote.robot.address"]);
        let sim = ok.replace("kind: remote", "kind: sim");
        assert_eq!(issues(&sim), ["remote"]);
        let t = format!("{ok}  timeouts: {{ack_s: 0}}\n");
        assert_eq!(issues(&t), ["remote.timeouts.ack_s"]);
        let sim_keys = format!("{ok}process: {{e50_s: 3.0}}\nreal_time: 1\n");
        assert_eq!(issues(&sim_keys), ["process", "real_time"]);
        // Grabs per specimen: devices may average, a replayed folder may not.
        let stereo = |cam: &str| ok.replace("{sim: \"127.0.0.1:7010\"}", cam);
        let devices = stereo("{stereo: {devices: [a, b], calibration: c.yml, grabs: 4}}");
        let c = parse("r.yaml", &devices).unwrap();
        assert_eq!(c.remote.unwrap().camera.stereo.unwrap().grabs(), 4);
        let replay = stereo("{stereo: {replay: d, calibration: c.yml, grabs: 4}}");
        assert_eq!(issues(&replay), ["remote.camera.stereo.grabs"]);
        let none = stereo("{stereo: {devices: [a, b], calibration: c.yml, grabs: 0}}");
        assert_eq!(issues(&none), ["remote.camera.stereo.grabs"]);
        let default_grabs = |cam: &str| {
            parse("r.yaml", &stereo(cam))
                .unwrap()
                .remote
                .unwrap()
                .camera
                .stereo
                .unwrap()
                .grabs()
        };
        assert_eq!(
            default_grabs("{stereo: {replay: d, calibration: c.yml}}"),
            1
        );
        assert_eq!(
            default_grabs("{stereo: {devices: [a, b], calibration: c.yml}}"),
            DEFAULT_GRABS
        );
    }

    #[test]
    fn bad_values_are_refused() {
        let e = parse(
            "t.yaml",
            "version: 1\nname: t\nkind: sim\nprocess:\n  e_width_s: 0\n",
        )
        .unwrap_err();
        let Error::CellFile(engine::Error::Invalid { issues, .. }) = e else {
            panic!("{e}")
        };
        assert_eq!(issues[0].path, "process.e_width_s");
        assert_eq!(issues[0].line, Some(5));
        let e = parse(
            "t.yaml",
            "version: 1\nname: t\nkind: sim\nmeasurement: {mode: ideal, grabs: 17}\n",
        )
        .unwrap_err();
        let Error::CellFile(engine::Error::Invalid { issues, .. }) = e else {
            panic!("{e}")
        };
        assert_eq!(issues[0].path, "measurement.grabs");
    }
}
