//! `models`: train and inspect DBN models. See `models --help`.

fn main() -> std::process::ExitCode {
    models_cli::cli::main()
}
