//! `planrun completions SHELL` and the man pages (`planrun man DIR`, which
//! the Debian package's build runs): both generated from the command-line
//! definitions in `cli`, so they never disagree with `--help`.

use crate::cli::Cli;
use anyhow::Context;
use clap::CommandFactory;
use clap_complete::Shell;
use std::path::Path;

/// bash: clap's script completes subcommands and options, but no
/// positional file (a plan, a geometry-file, a folder), and `planrun PLAN`
/// is short for `planrun run PLAN`. Where it offers nothing for a word that
/// is not an option, and for the first word, this adds folders and YAML
/// files.
const BASH_FILES: &str = r#"
_planrun_files() {
    local IFS=$'\n' glob
    glob=$(shopt -p extglob)
    shopt -s extglob
    COMPREPLY+=( $(compgen -d -S / -- "$1") )
    COMPREPLY+=( $(compgen -f -X '!*.@(yaml|yml)' -- "$1") )
    eval "$glob"
    compopt -o nospace -o filenames 2>/dev/null
}
_planrun_with_files() {
    _planrun "$@"
    local cur="${COMP_WORDS[COMP_CWORD]}"
    [[ $cur == -* ]] && return 0
    if [[ ${COMP_CWORD} -eq 1 || ${#COMPREPLY[@]} -eq 0 ]]; then
        _planrun_files "$cur"
    fi
}
complete -F _planrun_with_files -o bashdefault -o default planrun
"#;

pub fn completions(shell: Shell) -> anyhow::Result<()> {
    let mut out = Vec::new();
    clap_complete::generate(shell, &mut Cli::command(), "planrun", &mut out);
    if shell == Shell::Bash {
        out.extend_from_slice(BASH_FILES.as_bytes());
    }
    use std::io::Write;
    std::io::stdout()
        .write_all(&out)
        .context("writing the completion script")?;
    Ok(())
}

/// planrun.1 and planrun-SUBCOMMAND.1 for each (visible) subcommand, and
/// their subcommands (`planrun-params-history.1`).
pub fn man(dir: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let cmd = Cli::command();
    clap_mangen::generate_to(cmd, dir)
        .with_context(|| format!("writing the man pages into {}", dir.display()))?;
    Ok(())
}
