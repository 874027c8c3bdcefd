//! `rotorsync`: the thin command-line front end. Parses arguments, calls
//! the library, writes files, prints one-line errors.

mod cli;
mod commands;
mod error;
mod output;

use clap::Parser;

fn main() {
    let args = cli::Cli::parse();
    if let Err(e) = commands::dispatch(args) {
        eprintln!("error: {e}");
        std::process::exit(e.exit_code());
    }
}
