//! `sim-plant`: the simulated SABiR robot as a process. See `sim-plant --help`.

fn main() -> std::process::ExitCode {
    sim_plant::daemon::cli::main()
}
