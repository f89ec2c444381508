//! `launch`: run a network of the plant and its ECUs (see `launch --help`).

fn main() -> std::process::ExitCode {
    launch::commands::main()
}
