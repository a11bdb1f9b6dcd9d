//! Gives this crate's binaries a RUNPATH to the project-local MuJoCo library and to the
//! libpython pyo3 was built against (the driving task runs Python in-process).
fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    if let Ok(dir) = std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
        println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
    }
    pyo3_build_config::add_libpython_rpath_link_args();
}
