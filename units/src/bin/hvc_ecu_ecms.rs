//! `hvc_ecu_ecms`: the hybrid vehicle controller with ECMS energy management
//! (`hvc_ecu::ecms`), an alternate build of the `hvc_ecu` unit: the same
//! statechart shell, the same frames, the same interface. Swap it in with
//! `launch run NETWORK --swap hvc_ecu=target/release/hvc_ecu_ecms`.
//! `hvc_ecu_ecms --run RUN.toml`; exit statuses in `unit_main`.

fn main() -> std::process::ExitCode {
    units::hvc_ecu_ecms()
}
