//! The `engine_ecu` unit: the engine controller, as its own process in a network.
//! `engine_ecu --run RUN.toml`; exit statuses in `unit_main`.

fn main() -> std::process::ExitCode {
    units::engine_ecu()
}
