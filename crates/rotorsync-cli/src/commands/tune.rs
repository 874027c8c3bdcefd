//! `rotorsync tune` (being written).
use crate::error::{CliError, CliResult};
use std::path::PathBuf;
/// Arguments.
#[allow(dead_code)]
pub struct TuneArgs {
    pub file: PathBuf,
    pub seed: Option<u64>,
    pub optimizer: Option<String>,
    pub population: Option<usize>,
    pub generations: Option<usize>,
    pub threads: Option<usize>,
    pub out: PathBuf,
    pub resume: Option<PathBuf>,
    pub quiet: bool,
}
/// Not yet available.
pub fn tune(_a: TuneArgs) -> CliResult {
    Err(CliError::Other("tune is not built yet".into()))
}
