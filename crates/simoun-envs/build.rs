//! Gives this crate's test binaries a RUNPATH to the project-local MuJoCo library and,
//! with the `gym` feature, to the libpython pyo3 was built against.
fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    if let Ok(dir) = std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
        println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
    }
    if std::env::var_os("CARGO_FEATURE_GYM").is_some() {
        pyo3_build_config::add_libpython_rpath_link_args();
    }
}
