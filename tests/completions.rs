//! End-to-end tests of `planrun completions SHELL` and `planrun man DIR`: bash's
//! completion function, driven as bash drives it, completes subcommands,
//! options and plan files (also as the first word, `planrun PLAN`); zsh and
//! fish get their scripts; every subcommand gets its man page.

use std::path::Path;
use std::process::Command;

mod common;
use common::{copy_plans, planrun, tool_or_skip};

/// What bash's completion offers for the words of `line` (the last word is
/// the one being completed; a trailing space starts an empty one), in a
/// folder that has the shipped plans.
fn complete(dir: &Path, script: &Path, line: &str) -> Vec<String> {
    let mut words: Vec<&str> = line.split_whitespace().collect();
    if line.ends_with(' ') {
        words.push("");
    }
    let quoted: Vec<String> = words.iter().map(|w| format!("'{w}'")).collect();
    let cword = words.len() - 1;
    // As bash calls a `complete -F` function: COMP_WORDS, COMP_CWORD, and
    // the command, the word and the word before it as arguments.
    let driver = format!(
        "source '{}'\n\
         f=$(complete -p planrun | sed 's/.*-F \\([^ ]*\\).*/\\1/')\n\
         COMP_WORDS=({})\nCOMP_CWORD={cword}\nCOMP_LINE='{line}'\nCOMP_POINT=${{#COMP_LINE}}\n\
         \"$f\" planrun \"${{COMP_WORDS[COMP_CWORD]}}\" \"${{COMP_WORDS[COMP_CWORD-1]}}\"\n\
         printf '%s\\n' \"${{COMPREPLY[@]}}\"\n",
        script.display(),
        quoted.join(" "),
    );
    let out = Command::new("bash")
        .args(["--norc", "-c", &driver])
        .current_dir(dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{line}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut got: Vec<String> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter(|l| !l.is_empty())
        .map(str::to_string)
        .collect();
    got.sort();
    got.dedup();
    got
}

#[test]
fn bash_completes_subcommands_options_and_plan_files() {
    if !tool_or_skip("bash completion", "bash", true) {
        return;
    }
    let dir = common::scratch_for("completions", "bash");
    copy_plans(&dir);
    std::fs::write(dir.join("plans/notes.txt"), "not a plan").unwrap();
    let out = planrun(&dir, &["completions", "bash"]);
    assert!(out.status.success());
    let script = dir.join("planrun.bash");
    std::fs::write(&script, &out.stdout).unwrap();
    let c = |line: &str| complete(&dir, &script, line);

    // Subcommands.
    assert_eq!(c("planrun sc"), ["schedule", "schema"]);
    assert!(c("planrun ").contains(&"simulate".to_string()));
    assert_eq!(c("planrun params r"), ["rollback"]);
    // Options of a subcommand.
    assert_eq!(c("planrun run --js"), ["--json"]);
    assert_eq!(c("planrun completions b"), ["bash"]);
    // Plan files after a subcommand, and as the first word (`planrun PLAN`);
    // folders, so that a path can be walked; not what is no plan.
    assert_eq!(
        c("planrun show plans/heat"),
        ["plans/heat_sweep.yaml", "plans/heating_curve.yaml"]
    );
    assert_eq!(c("planrun plans/nigh"), ["plans/nightly.yaml"]);
    assert_eq!(c("planrun pla"), ["plans/"]);
    let in_plans = c("planrun validate plans/");
    assert!(
        in_plans.contains(&"plans/geometry/".to_string()),
        "{in_plans:?}"
    );
    assert!(
        !in_plans.iter().any(|f| f.ends_with(".txt")),
        "{in_plans:?}"
    );
    assert_eq!(
        c("planrun bend plans/geometry/zig"),
        ["plans/geometry/zigzag.yaml"]
    );
    assert_eq!(c("planrun schedule pl"), ["plans/"]);
}

#[test]
fn zsh_and_fish_get_their_completion_scripts() {
    let dir = common::scratch_for("completions", "others");
    for (shell, mark) in [("zsh", "#compdef planrun"), ("fish", "complete -c planrun")] {
        let out = planrun(&dir, &["completions", shell]);
        assert!(out.status.success(), "{shell}");
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(text.contains(mark), "{shell}: {text:.200}");
        assert!(text.contains("schedule"), "{shell} names the subcommands");
        // Where the shell is installed, its script parses.
        if tool_or_skip(shell, shell, false) {
            let file = dir.join(format!("planrun.{shell}"));
            std::fs::write(&file, text.as_bytes()).unwrap();
            let st = Command::new(shell).arg("-n").arg(&file).status().unwrap();
            assert!(st.success(), "{shell} -n");
        }
    }
    let bad = planrun(&dir, &["completions", "tcsh"]);
    assert_eq!(bad.status.code(), Some(2), "an unknown shell is bad usage");
}

#[test]
fn man_writes_a_page_for_the_command_and_each_subcommand() {
    let dir = common::scratch_for("completions", "man");
    let out = planrun(&dir, &["man", "man1"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let page = |name: &str| std::fs::read_to_string(dir.join("man1").join(name)).unwrap();
    let top = page("planrun.1");
    assert!(top.contains(".TH planrun 1"), "{top:.300}");
    // The exit codes of --help are in the page.
    assert!(top.contains("130 interrupted"), "{top}");
    for sub in ["run", "schedule", "params-rollback", "camera-calibrate"] {
        let p = page(&format!("planrun-{sub}.1"));
        assert!(p.contains(".SH SYNOPSIS"), "planrun-{sub}.1");
    }
    assert!(page("planrun-run.1").contains("\\-\\-json"));
}
