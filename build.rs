//! Build script: names the commit the binary is built from, for `planrun
//! --version` and every run's manifest (`PLANRUN_COMMIT`, e.g.
//! `1a349d0c3b2f` or `1a349d0c3b2f-modified`).
//!
//! A build from a source tree without git (a tarball) takes `PLANRUN_COMMIT`
//! from the environment, or says `unknown`: a version must never fail the
//! build.

use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    // `--no-optional-locks`: asking must not rewrite the index, or every
    // build would see a changed index and run this script again.
    let out = Command::new("git")
        .arg("--no-optional-locks")
        .args(args)
        .output()
        .ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn main() {
    println!("cargo:rerun-if-env-changed=PLANRUN_COMMIT");
    let commit = match std::env::var("PLANRUN_COMMIT") {
        Ok(c) if !c.is_empty() => c,
        _ => from_git().unwrap_or_else(|| "unknown".into()),
    };
    println!("cargo:rustc-env=PLANRUN_COMMIT={commit}");
}

fn from_git() -> Option<String> {
    let head = git(&["rev-parse", "--short=12", "HEAD"])?;
    // Run again when HEAD moves (a commit, a checkout), files are staged, or
    // a source the binary is built from changes (it may now be modified).
    for d in [
        "src",
        "engine/src",
        "drivers",
        "results/src",
        "Cargo.toml",
        "Cargo.lock",
    ] {
        println!("cargo:rerun-if-changed={d}");
    }
    if let Some(dir) = git(&["rev-parse", "--git-dir"]) {
        for f in ["HEAD", "index"] {
            println!("cargo:rerun-if-changed={dir}/{f}");
        }
        if let Some(r) = git(&["symbolic-ref", "-q", "HEAD"]) {
            println!("cargo:rerun-if-changed={dir}/{r}");
        }
    }
    let modified =
        git(&["status", "--porcelain", "--untracked-files=no"]).is_some_and(|s| !s.is_empty());
    Some(if modified {
        format!("{head}-modified")
    } else {
        head
    })
}
