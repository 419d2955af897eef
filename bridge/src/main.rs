//! `sabir-bridge`: the rig's bridge off the shared memory. See `sabir-bridge --help`.

fn main() -> std::process::ExitCode {
    sabir_bridge::cli::main()
}
