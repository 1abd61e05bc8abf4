//! The `beadscope` command line: a thin shell over the library.

mod cli;

use std::process::ExitCode;

/// Exit codes, the same for every command: 0 all good; 1 some frames or other items failed
/// (or the run failed once work had begun); 2 a usage or config error before any work (clap's
/// own usage errors exit 2 as well); 3 `check` found the outputs incomplete.
fn main() -> ExitCode {
    match cli::run() {
        Ok(cli::Status::AllGood) => ExitCode::SUCCESS,
        Ok(cli::Status::SomeFailed) => ExitCode::from(1),
        Err(err) => {
            eprintln!("error: {}", cli::error_message(&err));
            let code = if err.is::<cli::Interrupted>() {
                130
            } else if err.is::<cli::Incomplete>() {
                3
            } else if err.is::<cli::RunFailed>() {
                1
            } else {
                2
            };
            ExitCode::from(code)
        }
    }
}
