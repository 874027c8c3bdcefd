//! Scenario files: parsing (TOML, [`schema`]) and validation into a
//! ready-to-run [`Scenario`] with the paper's tables as defaults.
//!
//! Errors name the field by its path in the file (`agents[1].vehicle.m`) and
//! the reason, in one line; syntax errors give line and column.

mod environment;
pub mod files;
pub mod schema;
mod validate;

pub use schema::Role;
pub use validate::*;

use std::fmt;

/// A scenario that cannot be used, with where and why.
#[derive(Clone, Debug, PartialEq)]
pub enum ScenarioError {
    /// TOML syntax error.
    Syntax {
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What is wrong.
        message: String,
    },
    /// A field with a bad value (or an unknown/missing key).
    Field {
        /// Path of the field in the file, e.g. `agents[0].vehicle.m`.
        field: String,
        /// Why it is refused.
        reason: String,
    },
}

impl ScenarioError {
    /// A field error.
    pub fn field(field: impl Into<String>, reason: impl Into<String>) -> Self {
        ScenarioError::Field {
            field: field.into(),
            reason: reason.into(),
        }
    }
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ScenarioError::Syntax {
                line,
                column,
                message,
            } => {
                write!(f, "line {line}, column {column}: {message}")
            }
            ScenarioError::Field { field, reason } => {
                if field.is_empty() {
                    write!(f, "{reason}")
                } else {
                    write!(f, "field `{field}`: {reason}")
                }
            }
        }
    }
}

impl std::error::Error for ScenarioError {}

/// 1-based line and column of a byte offset.
pub(crate) fn line_col(src: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(src.len());
    let before = &src[..offset];
    let line = before.matches('\n').count() + 1;
    let col = before
        .rfind('\n')
        .map_or(before.chars().count(), |p| before[p + 1..].chars().count())
        + 1;
    (line, col)
}

/// Collapses a possibly multi-line message into one line.
pub(crate) fn one_line(msg: &str) -> String {
    msg.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// Parses TOML text into a table, with syntax errors located.
pub fn parse_toml(src: &str) -> Result<toml::Table, ScenarioError> {
    src.parse::<toml::Table>().map_err(|e| {
        let (line, column) = e.span().map_or((1, 1), |s| line_col(src, s.start));
        ScenarioError::Syntax {
            line,
            column,
            message: one_line(e.message()),
        }
    })
}

/// Deserialises `T` from a TOML value with the failing field's path in the error.
pub fn from_value<T: serde::de::DeserializeOwned>(
    value: toml::Value,
    prefix: &str,
) -> Result<T, ScenarioError> {
    serde_path_to_error::deserialize(value).map_err(|e| {
        let path = e.path().to_string();
        let path = if path == "." { String::new() } else { path };
        let field = match (prefix.is_empty(), path.is_empty()) {
            (true, _) => path,
            (false, true) => prefix.to_string(),
            (false, false) => format!("{prefix}.{path}"),
        };
        ScenarioError::field(field, one_line(e.inner().message()))
    })
}

/// Deep-merges `over` into `base`: tables merge key by key, anything else replaces.
pub fn merge_into(base: &mut toml::Value, over: &toml::Value) {
    match (base, over) {
        (toml::Value::Table(b), toml::Value::Table(o)) => {
            for (k, v) in o {
                match b.get_mut(k) {
                    Some(slot) => merge_into(slot, v),
                    None => {
                        b.insert(k.clone(), v.clone());
                    }
                }
            }
        }
        (b, o) => *b = o.clone(),
    }
}

/// `T`'s default merged with the user's table, then checked (unknown keys refused).
pub fn with_defaults<T>(
    default: &T,
    over: Option<&toml::Table>,
    prefix: &str,
) -> Result<T, ScenarioError>
where
    T: serde::Serialize + serde::de::DeserializeOwned,
{
    let mut base = toml::Value::try_from(default).map_err(|e| {
        ScenarioError::field(prefix, format!("internal: cannot serialise defaults: {e}"))
    })?;
    if let Some(o) = over {
        merge_into(&mut base, &toml::Value::Table(o.clone()));
    }
    from_value(base, prefix)
}

#[cfg(test)]
mod tests;
