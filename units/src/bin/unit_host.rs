//! The unit host: a controller from another toolchain (an FMU or a C
//! library) as a unit of a network. `unit_host --unit UNIT --run RUN.toml`;
//! exit statuses in `unit_main`.

fn main() -> std::process::ExitCode {
    units::host::unit_host()
}
