//! The `neumann` command: parses the arguments and runs them (see [`neumann::cli`]).

#![forbid(unsafe_code)]

use clap::Parser;

fn main() {
    let cli = neumann::cli::Cli::parse();
    match neumann::cli::run(cli) {
        Ok(code) => std::process::exit(code),
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::exit(2);
        }
    }
}
