//! The `driver` unit: the driver (PI + feed-forward over the run's drive cycle), as its own process in a network.
//! `driver --run RUN.toml`; exit statuses in `unit_main`.

fn main() -> std::process::ExitCode {
    units::driver()
}
