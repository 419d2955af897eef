//! `controller`: the SABiR controller process and the operator's commands. See `controller --help`.

fn main() -> std::process::ExitCode {
    controller::daemon::cli::main()
}
