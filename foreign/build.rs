//! Compiles FMI 2.0's variadic logger callback (see `c/fmi2_logger.c`).

fn main() {
    println!("cargo::rerun-if-changed=c/fmi2_logger.c");
    cc::Build::new().file("c/fmi2_logger.c").warnings(true).compile("hev_fmi2_logger");
}
