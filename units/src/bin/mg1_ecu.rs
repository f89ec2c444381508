//! The `mg1_ecu` unit: the MG1 controller, as its own process in a network.
//! `mg1_ecu --run RUN.toml`; exit statuses in `unit_main`.

fn main() -> std::process::ExitCode {
    units::mg1_ecu()
}
