//! The `mg2_ecu` unit: the MG2 controller, as its own process in a network.
//! `mg2_ecu --run RUN.toml`; exit statuses in `unit_main`.

fn main() -> std::process::ExitCode {
    units::mg2_ecu()
}
