//! The `hvc_ecu` binary's command line: help, bad arguments, bad run files and
//! bad parameters each get their exit status and a reason (and building
//! this test builds the binary, which the network tests run).

#[test]
fn command_line_and_bad_input() {
    if let Err(e) =
        transport::unit::check_binary_cli(std::path::Path::new(env!("CARGO_BIN_EXE_hvc_ecu")), bus::UnitId::HvcEcu)
    {
        panic!("{e}");
    }
}

#[test]
fn ecms_build_command_line_and_bad_input() {
    if let Err(e) =
        transport::unit::check_binary_cli(std::path::Path::new(env!("CARGO_BIN_EXE_hvc_ecu_ecms")), bus::UnitId::HvcEcu)
    {
        panic!("{e}");
    }
}
