//! `sabir-campaign`: a fault campaign against the three release daemons in real time
//! ([`sabir_e2e::campaign`] says what it does).
//!
//! `cargo build --release --workspace && target/release/sabir-campaign [--seed S] [--only CASE]
//! [--repeat N]`

use sabir_e2e::campaign::{Invocation, parse_args, run, usage};

fn main() {
    match parse_args(std::env::args().skip(1)) {
        Ok(Invocation::Help) => println!("{}", usage()),
        Ok(Invocation::Run(options)) => {
            if !run(&options) {
                std::process::exit(1);
            }
        }
        Err(e) => {
            eprintln!("sabir-campaign: {e}\n{}", usage());
            std::process::exit(1);
        }
    }
}
