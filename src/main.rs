//! `mpscast`: run, resume and check casting cases (see README).

mod cli;

use std::process::ExitCode;

fn main() -> ExitCode {
    cli::main()
}
