//! `planrun params history|rollback FILE`: every version of a
//! parameter-file or offset table with the run and reason that wrote it, and
//! undoing a change.

use crate::output;
use results::rundir;

pub fn params(args: &crate::cli::ParamsArgs) -> anyhow::Result<()> {
    use crate::cli::ParamsCommand;
    match &args.command {
        ParamsCommand::History { file } => {
            let all = results::params::versions(file)?;
            if all.is_empty() {
                anyhow::bail!(results::Error::Format {
                    path: file.display().to_string(),
                    message: "does not exist and has no history".into()
                });
            }
            print!("{}", output::param_versions(&all));
            Ok(())
        }
        ParamsCommand::Rollback { file, to } => {
            let stamp = format!(
                "{}-rollback",
                rundir::stamp(time::OffsetDateTime::now_utc())
            );
            let up = results::params::rollback(file, to.as_deref(), &stamp)?;
            tracing::info!(
                target: "planrun::params",
                file = %up.path.display(),
                to = to.as_deref(),
                previous = up.previous.as_ref().map(|p| p.display().to_string()),
                "{} rolled back",
                up.path.display()
            );
            println!(
                "{} rolled back{}; the replaced version is kept as {}",
                up.path.display(),
                to.as_ref().map(|t| format!(" to {t}")).unwrap_or_default(),
                up.previous
                    .map(|p| p.display().to_string())
                    .unwrap_or_default()
            );
            Ok(())
        }
    }
}
