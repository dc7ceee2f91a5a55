//! `--log-level` / `--log-json`: structured `tracing` logs on stderr.

use tracing_subscriber::EnvFilter;

/// How the program logs.
#[derive(clap::Args, Debug, Clone, PartialEq, Eq)]
pub struct LogArgs {
    /// Level of lookout's own logs (error, warn, info, debug, trace), or a full tracing
    /// filter such as `info,zenoh=debug`.
    #[arg(long, global = true, value_name = "LEVEL", default_value = "info")]
    pub log_level: String,
    /// Log JSON lines instead of text.
    #[arg(long, global = true)]
    pub log_json: bool,
}

/// The logging could not be set up.
#[derive(Debug, thiserror::Error)]
#[error("bad --log-level {level:?}: {cause} (use error, warn, info, debug, trace or a tracing filter)")]
pub struct LogError {
    level: String,
    cause: String,
}

impl LogArgs {
    /// The tracing directives: a bare level applies to every lookout crate (targets starting
    /// with `lookout`), everything else logs warnings; a filter with `=` or `,` is taken as is.
    pub fn directives(&self) -> String {
        let level = self.log_level.trim();
        if level.contains(['=', ',']) {
            level.to_owned()
        } else {
            format!("warn,lookout={level}")
        }
    }

    fn filter(&self) -> Result<EnvFilter, LogError> {
        EnvFilter::try_new(self.directives()).map_err(|err| LogError {
            level: self.log_level.clone(),
            cause: err.to_string(),
        })
    }

    /// Installs the global subscriber (writing to stderr).
    pub fn init(&self) -> Result<(), LogError> {
        let builder = tracing_subscriber::fmt()
            .with_env_filter(self.filter()?)
            .with_writer(std::io::stderr);
        let installed = if self.log_json {
            builder.json().try_init()
        } else {
            builder.try_init()
        };
        installed.map_err(|err| LogError {
            level: self.log_level.clone(),
            cause: err.to_string(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(level: &str) -> LogArgs {
        LogArgs {
            log_level: level.into(),
            log_json: false,
        }
    }

    #[test]
    fn bare_levels_and_full_filters_are_accepted() {
        assert!(args("debug").filter().is_ok());
        assert!(args("info,zenoh=debug").filter().is_ok());
        let err = args("loud").filter().unwrap_err();
        assert!(err.to_string().contains("loud"), "{err}");
    }
}
