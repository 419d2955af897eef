//! `sabir-console`: the operator console. See `sabir-console --help`.

fn main() -> std::process::ExitCode {
    sabir_console::cli::main()
}
