//! Builds the C shim for the FMU logger callback (csrc/logger.c): FMI 2.0's logger is C-variadic,
//! which stable Rust cannot define.
fn main() {
    println!("cargo::rerun-if-changed=csrc/logger.c");
    cc::Build::new()
        .file("csrc/logger.c")
        .warnings(true)
        .extra_warnings(true)
        .compile("runner_fmi2_logger");
}
