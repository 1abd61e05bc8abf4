//! The `beadscope` command line: a thin shell over the library.

mod cli;

use std::process::ExitCode;

/// Exit codes, the same for every command: 0 all good; 1 some frames or other items failed
/// (or the run failed once work had begun); 2 a usage or config error before any work (clap's
/// own usage errors exit 2 as well).
fn main() -> ExitCode {
    match cli::run() {
        Ok(cli::Status::AllGood) => ExitCode::SUCCESS,
        Ok(cli::Status::SomeFailed) => ExitCode::from(1),
        Err(err) => {
            eprintln!("error: {}", message(&err));
            ExitCode::from(if err.is::<cli::RunFailed>() { 1 } else { 2 })
        }
    }
}

/// The error and its causes, each cause once: the library's errors already name their
/// source in their own message ("cannot read config X: <the I/O error>").
fn message(err: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in err.chain() {
        let part = cause.to_string();
        if text.contains(&part) {
            continue;
        }
        if !text.is_empty() {
            text.push_str(": ");
        }
        text.push_str(&part);
    }
    text
}
