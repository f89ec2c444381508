//! `hvc_ecu_adaptive`: the hybrid vehicle controller with Pontryagin's
//! minimum principle and SOC feedback (`hvc_ecu::pmp`), an alternate build
//! of the `hvc_ecu` unit: the same statechart shell, the same frames.
//! `networks/udds-adaptive.toml` runs it. `hvc_ecu_adaptive --run RUN.toml`;
//! exit statuses in `unit_main`.

fn main() -> std::process::ExitCode {
    units::hvc_ecu_adaptive()
}
