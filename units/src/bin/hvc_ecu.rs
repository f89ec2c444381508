//! The `hvc_ecu` unit: the hybrid vehicle controller, as its own process in a network.
//! `hvc_ecu --run RUN.toml`; exit statuses in `unit_main`.

fn main() -> std::process::ExitCode {
    units::hvc_ecu()
}
