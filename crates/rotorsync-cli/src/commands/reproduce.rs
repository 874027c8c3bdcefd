//! `rotorsync reproduce` (being written).
use crate::error::{CliError, CliResult};
use std::path::Path;
/// Not yet available.
pub fn reproduce(_out: &Path, _only: Option<&str>, _list: bool, _no_tune: bool) -> CliResult {
    Err(CliError::Other("reproduce is not built yet".into()))
}
