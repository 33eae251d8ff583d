//! The `ctl` binary: parse arguments, run, map the outcome to an exit code.

fn main() -> std::process::ExitCode {
    ctl::cli::main()
}
