//! `hvc_ecu_follow`: the hybrid vehicle controller that plays the optimal
//! schedule `launch optimize` writes (`hvc_ecu::follow`), an alternate build
//! of the `hvc_ecu` unit: the same statechart shell, the same frames.
//! `networks/udds-follow.toml` runs it. `hvc_ecu_follow --run RUN.toml`;
//! exit statuses in `unit_main`.

fn main() -> std::process::ExitCode {
    units::hvc_ecu_follow()
}
