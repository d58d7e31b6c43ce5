//! With the feature `openblas-system`, links the system's OpenBLAS (`-l openblas`) in place
//! of the crate's own routines; without it, links nothing.

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    if std::env::var_os("CARGO_FEATURE_OPENBLAS_SYSTEM").is_some() {
        println!("cargo:rustc-link-lib=dylib=openblas");
    }
}
