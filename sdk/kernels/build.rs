//! Links the system OpenBLAS for the CPU GEMM when the `openblas` feature is on (the default).

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    if std::env::var_os("CARGO_FEATURE_OPENBLAS").is_none() {
        return;
    }
    // pkg-config finds Debian's libopenblas-dev (installed by scripts/setup.sh) and other
    // distributions' packages; a bare `-lopenblas` covers an install without its .pc file.
    if pkg_config::Config::new()
        .print_system_libs(false)
        .probe("openblas")
        .is_err()
    {
        println!(
            "cargo:warning=pkg-config found no `openblas`; linking -lopenblas (install libopenblas-dev, \
             as scripts/setup.sh does, or build dexforge-kernels with --no-default-features)"
        );
        println!("cargo:rustc-link-lib=openblas");
    }
}
