//! `monitor`: the online safety monitor and `monitor watch`. See `monitor --help`.

fn main() -> std::process::ExitCode {
    monitor::daemon::cli::main()
}
