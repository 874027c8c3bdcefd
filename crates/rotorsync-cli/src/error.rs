//! Errors of the binary and their exit codes.

use std::fmt;

/// A failed command.
#[derive(Debug)]
pub enum CliError {
    /// Bad input (file, field, reason): exit code 2.
    Input(String),
    /// The simulation diverged: exit code 3 (outputs written up to there).
    Diverged(String),
    /// Anything else (IO): exit code 1.
    Other(String),
}

impl CliError {
    /// Process exit code.
    pub fn exit_code(&self) -> i32 {
        match self {
            CliError::Input(_) => 2,
            CliError::Diverged(_) => 3,
            CliError::Other(_) => 1,
        }
    }
}

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CliError::Input(m) | CliError::Diverged(m) | CliError::Other(m) => write!(f, "{m}"),
        }
    }
}

impl From<anyhow::Error> for CliError {
    fn from(e: anyhow::Error) -> Self {
        CliError::Other(format!("{e:#}"))
    }
}

impl From<std::io::Error> for CliError {
    fn from(e: std::io::Error) -> Self {
        CliError::Other(e.to_string())
    }
}

/// Result of a command.
pub type CliResult<T = ()> = Result<T, CliError>;
