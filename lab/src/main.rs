//! `models`: train and inspect DBN models. See `models --help`.

fn main() -> std::process::ExitCode {
    sabir_lab::cli::main()
}
