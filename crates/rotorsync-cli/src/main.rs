//! `rotorsync`: the thin command-line front end. Parses arguments, calls
//! the library, writes files, prints one-line errors.

mod cli;
mod commands;
mod error;
mod output;

use clap::Parser;

fn main() {
    restore_sigpipe();
    let args = cli::Cli::parse();
    if let Err(e) = commands::dispatch(args) {
        eprintln!("error: {}", one_line(&e.to_string()));
        std::process::exit(e.exit_code());
    }
}

/// Longest error message printed [characters]; past it, an ellipsis.
const MAX_MESSAGE: usize = 1000;

/// An error message as one line of bounded length, whatever text from the
/// input it quotes: line breaks and tabs become spaces, numbers of more than
/// 24 characters are written in exponent form, and the whole is cut at
/// [`MAX_MESSAGE`] characters.
fn one_line(msg: &str) -> String {
    let words: Vec<String> = msg
        .split([' ', '\n', '\r', '\t'])
        .map(|w| {
            let core = w.trim_end_matches([',', ';', ':', ')', '.']);
            match core.parse::<f64>() {
                Ok(v) if core.len() > 24 && v.is_finite() => {
                    format!("{v:e}{}", &w[core.len()..])
                }
                _ => w.to_string(),
            }
        })
        .collect();
    let line = words.join(" ");
    if line.chars().count() > MAX_MESSAGE {
        let cut: String = line.chars().take(MAX_MESSAGE).collect();
        format!("{cut}… (message cut)")
    } else {
        line
    }
}

/// Output piped into a reader that stops early (`rotorsync check FILE |
/// head`) ends the process quietly, as for other command-line tools, instead
/// of a panic of `println!` on the closed pipe: Rust programs ignore SIGPIPE
/// by default; this puts back the default action.
fn restore_sigpipe() {
    #[cfg(unix)]
    // SAFETY: called first thing in `main`, before any other thread exists;
    // setting a signal's disposition to its default has no other effect.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn messages_are_one_short_line() {
        let big = format!("got 1{}, then\nmore", "0".repeat(300));
        assert_eq!(super::one_line(&big), "got 1e300, then more");
        let long = "x".repeat(5000);
        assert!(super::one_line(&long).chars().count() < super::MAX_MESSAGE + 20);
    }
}
