//! End-to-end tests of the Debian package (scripts/package.sh, packaging/):
//! what it holds (the binary, every shipped cell file, plan, geometry-file
//! and the KRL program, the units, a man page per command, the completions,
//! the DBC), what it declares (the OpenCV libraries, not bundled), that
//! systemd accepts its units, and that the units' `ExecStart`, run as the
//! service manager would, runs the scheduler on the state folder and logs
//! JSON lines naming the run and every cycle's outcome.

use serde_json::Value;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

mod common;
use common::{plan, repo, run_folders, tool_or_skip};

const UNITS: [&str; 3] = [
    "planrun-schedule.service",
    "planrun-schedule-once.service",
    "planrun-schedule.timer",
];

/// The package of the binary under test, built once, and extracted: its
/// files under `root`, its control files under `control`.
struct Package {
    deb: PathBuf,
    root: PathBuf,
    control: PathBuf,
}

fn package() -> Option<&'static Package> {
    static PKG: OnceLock<Option<Package>> = OnceLock::new();
    PKG.get_or_init(|| {
        for tool in ["dpkg-deb", "dpkg-shlibdeps"] {
            if !tool_or_skip("package", tool, true) {
                return None;
            }
        }
        let dir = common::scratch_for("package", "deb");
        let out = Command::new(repo().join("scripts/package.sh"))
            .args(["--quick", "--bin", env!("CARGO_BIN_EXE_planrun"), "--out"])
            .arg(&dir)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "package.sh: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let deb = PathBuf::from(String::from_utf8_lossy(&out.stdout).trim());
        assert!(deb.is_file(), "package.sh printed {}", deb.display());
        let (root, control) = (dir.join("root"), dir.join("control"));
        for (flag, into) in [("-x", &root), ("-e", &control)] {
            let st = Command::new("dpkg-deb")
                .arg(flag)
                .arg(&deb)
                .arg(into)
                .status()
                .unwrap();
            assert!(st.success(), "dpkg-deb {flag}");
        }
        Some(Package { deb, root, control })
    })
    .as_ref()
}

/// Every file under `dir`, relative to it.
fn files_under(dir: &Path) -> BTreeSet<String> {
    let mut all = BTreeSet::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                all.insert(p.strip_prefix(dir).unwrap().display().to_string());
            }
        }
    }
    all
}

/// The control file's field `key`.
fn field(pkg: &Package, key: &str) -> String {
    let out = Command::new("dpkg-deb")
        .args(["-f"])
        .arg(&pkg.deb)
        .arg(key)
        .output()
        .unwrap();
    String::from_utf8_lossy(&out.stdout).trim().to_string()
}

#[test]
fn the_package_holds_the_binary_the_shared_files_units_man_pages_and_completions() {
    let Some(pkg) = package() else { return };
    let has = files_under(&pkg.root);
    let mut want: Vec<String> = vec!["usr/bin/planrun".into()];
    // Every shipped file, as in the repository.
    for (from, to) in [
        ("plans", "usr/share/planrun/plans"),
        ("cells", "usr/share/planrun/cells"),
        ("krl", "usr/share/planrun/krl"),
        ("can", "usr/share/planrun/can"),
        ("schema", "usr/share/planrun/schema"),
    ] {
        let shipped = files_under(&repo().join(from));
        assert!(!shipped.is_empty(), "{from}/ is empty");
        want.extend(shipped.iter().map(|f| format!("{to}/{f}")));
    }
    want.extend(UNITS.map(|u| format!("usr/lib/systemd/system/{u}")));
    want.extend([
        "usr/share/bash-completion/completions/planrun".into(),
        "usr/share/zsh/vendor-completions/_planrun".into(),
        "usr/share/fish/vendor_completions.d/planrun.fish".into(),
        "usr/share/doc/planrun/operating.md".into(),
        "usr/share/doc/planrun/copyright".into(),
    ]);
    // A man page for the command and each of its subcommands (down to
    // `planrun-params-history.1`), as --help lists them.
    want.push("usr/share/man/man1/planrun.1.gz".into());
    let commands = common::subcommands(&[]);
    assert!(commands.len() > 15, "{commands:?}");
    for words in commands {
        want.push(format!(
            "usr/share/man/man1/planrun-{}.1.gz",
            words.join("-")
        ));
    }
    let missing: Vec<&String> = want.iter().filter(|f| !has.contains(*f)).collect();
    assert!(missing.is_empty(), "the package lacks {missing:?}");
    // Nothing of the build (no stray test output, no shared libraries).
    for f in &has {
        assert!(!f.contains(".so"), "the package bundles {f}");
    }
    // The shipped files are the repository's, byte for byte.
    for f in ["plans/heat_sweep.yaml", "cells/real.yaml", "can/supply.dbc"] {
        assert_eq!(
            std::fs::read(repo().join(f)).unwrap(),
            std::fs::read(pkg.root.join("usr/share/planrun").join(f)).unwrap(),
            "{f}"
        );
    }
}

#[test]
fn the_package_declares_opencv_and_keeps_the_state_folder() {
    let Some(pkg) = package() else { return };
    assert_eq!(field(pkg, "Package"), "planrun");
    // The release, and in a clone the commit (time and id): a later commit's
    // package upgrades an earlier one's.
    let version = field(pkg, "Version");
    assert!(
        version.starts_with(env!("CARGO_PKG_VERSION")) && version.ends_with("-1"),
        "{version}"
    );
    if repo().join(".git").exists() {
        let head = std::process::Command::new("git")
            .args(["rev-parse", "--short", "HEAD"])
            .current_dir(repo())
            .output()
            .unwrap();
        let head = String::from_utf8_lossy(&head.stdout).trim().to_string();
        assert!(
            version.contains(&format!(".{head}-1")),
            "{version} names no {head}"
        );
    }
    let depends = field(pkg, "Depends");
    // Linked, so declared by dpkg-shlibdeps with their versions; the
    // OpenCV modules planrun does not link (videoio, imgcodecs) are not.
    for lib in [
        "libopencv-core",
        "libopencv-imgproc",
        "libopencv-calib3d",
        "libc6",
        "adduser",
    ] {
        assert!(depends.contains(lib), "Depends: {depends} lacks {lib}");
    }
    for lib in ["libopencv-videoio", "libopencv-imgcodecs"] {
        assert!(!depends.contains(lib), "Depends: {depends} has {lib}");
    }
    // The maintainer scripts are valid shell, make the user and the state
    // folder, and never delete the state folder (runs, parameter-files).
    for s in ["postinst", "prerm", "postrm"] {
        let path = pkg.control.join(s);
        let st = Command::new("sh").arg("-n").arg(&path).status().unwrap();
        assert!(st.success(), "{s} is not valid sh");
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(!text.contains("rm -"), "{s} deletes something: {text}");
    }
    let postinst = std::fs::read_to_string(pkg.control.join("postinst")).unwrap();
    for want in [
        "adduser --quiet --system",
        "\"$STATE/plans\"",
        "\"$STATE/params\"",
        "\"$STATE/runs\"",
    ] {
        assert!(postinst.contains(want), "postinst lacks {want}");
    }
    // The state folder is made by postinst, not shipped: dpkg would remove
    // a folder it owns, with what is in it, when it empties it.
    assert!(!pkg.root.join("var").exists());
}

/// A unit file's `key=` lines.
fn unit_values(text: &str, key: &str) -> Vec<String> {
    text.lines()
        .filter_map(|l| l.strip_prefix(&format!("{key}=")))
        .map(str::to_string)
        .collect()
}

fn unit(pkg: &Package, name: &str) -> String {
    std::fs::read_to_string(pkg.root.join("usr/lib/systemd/system").join(name)).unwrap()
}

#[test]
fn systemd_accepts_the_units() {
    let Some(pkg) = package() else { return };
    // Where systemd-analyze exists (not in every container).
    if !tool_or_skip("systemd_accepts_the_units", "systemd-analyze", false) {
        return;
    }
    // Verified as installed, but with the binary where it was extracted:
    // systemd-analyze checks that ExecStart's program exists.
    let dir = common::scratch_for("package", "verify");
    let bin = pkg.root.join("usr/bin/planrun");
    let mut files = Vec::new();
    for u in UNITS {
        let text = unit(pkg, u).replace("/usr/bin/planrun", &bin.display().to_string());
        std::fs::write(dir.join(u), text).unwrap();
        files.push(dir.join(u));
    }
    let out = Command::new("systemd-analyze")
        .args(["verify", "--man=no"])
        .args(&files)
        .output()
        .unwrap();
    // systemd-analyze exits 0 on many complaints (an unknown key, a bad
    // value); anything it says is a finding.
    let said =
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success() && said.trim().is_empty(),
        "systemd-analyze verify: {said}"
    );
    // The timer starts the one-pass service.
    let timer = unit(pkg, "planrun-schedule.timer");
    assert_eq!(
        unit_values(&timer, "Unit"),
        ["planrun-schedule-once.service"]
    );
}

#[test]
fn the_units_run_the_scheduler_on_the_state_folder_and_log_json_lines() {
    let Some(pkg) = package() else { return };
    let service = unit(pkg, "planrun-schedule.service");
    let once = unit(pkg, "planrun-schedule-once.service");
    let exec = unit_values(&service, "ExecStart");
    assert_eq!(
        exec,
        ["/usr/bin/planrun schedule /var/lib/planrun/plans --out /var/lib/planrun/runs"]
    );
    assert_eq!(
        unit_values(&once, "ExecStart"),
        [format!("{} --once", exec[0])]
    );
    for u in [&service, &once] {
        assert_eq!(unit_values(u, "WorkingDirectory"), ["/var/lib/planrun"]);
        assert_eq!(unit_values(u, "User"), ["planrun"]);
        // A stopped scheduler exits 130 (interrupted, resumable).
        assert_eq!(unit_values(u, "SuccessExitStatus"), ["130"]);
    }
    assert_eq!(unit_values(&once, "TimeoutStartSec"), ["infinity"]);

    // The one-pass unit's command, run as systemd runs it: the packaged
    // binary, in the state folder, stderr to the journal (JOURNAL_STREAM
    // names the stream's device and inode). The state folder is a scratch
    // one with a plan that never ran, so it is due at once.
    let state = common::scratch_for("package", "state");
    for d in ["plans", "params", "runs"] {
        std::fs::create_dir_all(state.join(d)).unwrap();
    }
    let text = std::fs::read_to_string(plan("heat_sweep.yaml"))
        .unwrap()
        .replace("choose:", "schedule: \"0 2 * * *\"\nchoose:");
    std::fs::write(state.join("plans/heat_sweep.yaml"), text).unwrap();
    let command = unit_values(&once, "ExecStart")[0]
        .replace(
            "/usr/bin/planrun",
            &pkg.root.join("usr/bin/planrun").display().to_string(),
        )
        .replace("/var/lib/planrun", &state.display().to_string());
    let words: Vec<&str> = command.split_whitespace().collect();
    let journal_path = state.join("journal.log");
    let journal = std::fs::File::create(&journal_path).unwrap();
    let stream = {
        use std::os::unix::fs::MetadataExt;
        let m = journal.metadata().unwrap();
        format!("{}:{}", m.dev(), m.ino())
    };
    let out = Command::new(words[0])
        .args(&words[1..])
        .current_dir(&state)
        .env("JOURNAL_STREAM", stream)
        .stderr(journal)
        .output()
        .unwrap();
    let log = std::fs::read_to_string(&journal_path).unwrap();
    assert!(out.status.success(), "{command}: {log}");
    let runs = run_folders(&state);
    assert_eq!(runs.len(), 1, "one run in the state folder's runs/");
    assert!(
        state.join("params/TC960.yaml").is_file(),
        "the choice's parameter-file"
    );
    let run_id = runs[0].file_name().unwrap().to_string_lossy().into_owned();

    // Every line is a JSON object; inside the run, each names it.
    let lines: Vec<Value> = log
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("not JSON ({e}): {l}")))
        .collect();
    let target = |v: &Value| v["target"].as_str().unwrap_or("").to_string();
    let in_run: Vec<&Value> = lines
        .iter()
        .filter(|v| target(v) != "planrun::schedule")
        .collect();
    assert!(!in_run.is_empty());
    for v in &in_run {
        assert_eq!(v["span"]["run_id"], run_id.as_str(), "{v}");
    }
    // Each cycle's outcome, with what was commanded and measured.
    let cycles: Vec<&Value> = lines
        .iter()
        .filter(|v| target(v) == "planrun::cycle")
        .collect();
    let planned = common::journal_cycles(&runs[0]).len();
    assert_eq!(cycles.len(), planned, "one line per cycle");
    for (i, c) in cycles.iter().enumerate() {
        assert_eq!(c["fields"]["cycle"], i as u64);
        assert_eq!(c["fields"]["status"], "ok", "{c}");
        assert!(c["fields"]["beta_measured_deg"].is_f64(), "{c}");
    }
    // Every lamp change, the parameter-file written, the run's end, and the
    // scheduler's decision.
    let count = |t: &str| lines.iter().filter(|v| target(v) == t).count();
    assert!(count("planrun::lamp") >= 3 * planned, "{log}");
    assert_eq!(count("planrun::params"), 1, "{log}");
    assert!(
        lines.iter().any(|v| v["fields"]["message"]
            .as_str()
            .is_some_and(|m| m.contains("never ran"))),
        "{log}"
    );
    let end = lines.iter().rfind(|v| target(v) == "planrun::run").unwrap();
    assert_eq!(end["fields"]["status"], "completed");
    // The manifest names the commit the binary was built from, as
    // --version does.
    let m = common::manifest(&runs[0]);
    let version = common::planrun(&repo(), &["--version"]);
    let commit = m["program_commit"].as_str().unwrap();
    assert!(
        String::from_utf8_lossy(&version.stdout).contains(&format!("(commit {commit})")),
        "{commit}"
    );
}
