//! tests/inprocess.rs links the four FMU crates as rlibs to run their models in-process; each
//! exports the same `fmi2*` C symbols (`fmi2::export_fmu!`), which the test never calls. Let
//! the test binaries' linker keep the first definition instead of failing on the duplicates.
fn main() {
    println!("cargo:rustc-link-arg-tests=-Wl,--allow-multiple-definition");
}
