//! The embedded interpreter: the project's venv made importable, headless rendering, NumPy
//! imported before rust-numpy touches it, and Python exceptions turned into [`EnvError`]s.

use crate::EnvError;
use pyo3::exceptions::PyModuleNotFoundError;
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyModule, PyTracebackMethods};
use std::ffi::CString;
use std::path::PathBuf;

/// Environment variable naming a venv whose site-packages the bridge adds.
pub const VENV_VAR: &str = "SIMOUN_PYTHON_VENV";

static BRIDGE: PyOnceLock<Py<PyModule>> = PyOnceLock::new();

/// Python modules shipped inside this crate, by import name: loaded (and so registered in
/// `sys.modules`) the first time a [`GymConfig`](super::GymConfig) imports them.
const EMBEDDED_MODULES: [(&str, &str); 2] = [
    ("simoun_drawer_world", include_str!("drawer_world.py")),
    ("simoun_atari", include_str!("atari.py")),
];

/// The venv directories to add: `$SIMOUN_PYTHON_VENV`, else the project's `.venv`.
fn site_dirs() -> Vec<String> {
    let Some(venv) = std::env::var_os(VENV_VAR)
        .map(PathBuf::from)
        .or_else(crate::venv::project_venv)
    else {
        return Vec::new();
    };
    crate::venv::site_packages(&venv)
        .into_iter()
        .filter(|p| p.is_dir())
        .map(|p| p.display().to_string())
        .collect()
}

/// The bridge module (`bridge.py`), set up once per process.
pub fn bridge(py: Python<'_>) -> Result<&Bound<'_, PyModule>, EnvError> {
    BRIDGE
        .get_or_try_init(py, || {
            let code = CString::new(include_str!("bridge.py")).expect("no NUL in bridge.py");
            let module =
                PyModule::from_code(py, &code, c"simoun_gym_bridge.py", c"simoun_gym_bridge")?;
            module.call_method1("setup", (site_dirs(),))?;
            Ok::<_, PyErr>(module.unbind())
        })
        .map(|m| m.bind(py))
        .map_err(|e| python_error(py, e, "gym", "starting the Python bridge"))
}

/// One per embedded module: set once it has run (the lock makes a second thread wait,
/// detached from the interpreter, until the first has finished it, so that nobody sees a
/// half-run module in `sys.modules`).
static EMBEDDED_LOADED: [PyOnceLock<()>; EMBEDDED_MODULES.len()] =
    [const { PyOnceLock::new() }; EMBEDDED_MODULES.len()];

/// Loads the embedded modules among `imports` that are not loaded yet.
pub fn load_embedded(py: Python<'_>, imports: &[String]) -> PyResult<()> {
    for ((name, code), loaded) in EMBEDDED_MODULES.iter().zip(&EMBEDDED_LOADED) {
        if !imports.iter().any(|i| i == name) {
            continue;
        }
        loaded.get_or_try_init(py, || {
            let code = CString::new(*code).expect("no NUL in an embedded module");
            let file = CString::new(format!("{name}.py")).expect("no NUL in a module name");
            let module = CString::new(*name).expect("no NUL in a module name");
            PyModule::from_code(py, &code, &file, &module).map(|_| ())
        })?;
    }
    Ok(())
}

/// A Python exception as an [`EnvError`], with its traceback text and a hint where one is
/// known (a missing package, an unregistered environment id).
pub fn python_error(py: Python<'_>, err: PyErr, task: &str, during: &str) -> EnvError {
    let kind = err
        .get_type(py)
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "Exception".into());
    let message = err.value(py).to_string();
    let traceback = err
        .traceback(py)
        .and_then(|tb| tb.format().ok())
        .unwrap_or_default();
    let hint = if err.is_instance_of::<PyModuleNotFoundError>(py) {
        format!(
            "a Python package is missing: run `cargo xtask setup` (it installs requirements/base.txt into .venv), or point {VENV_VAR} at a venv that has it"
        )
    } else if kind.contains("NameNotFound")
        || kind.contains("NamespaceNotFound")
        || kind.contains("VersionNotFound")
    {
        "the environment id is not registered: check the id and that its package is listed in `imports`".into()
    } else {
        String::new()
    };
    EnvError::Python {
        task: task.into(),
        during: during.into(),
        error: format!("{traceback}{kind}: {message}"),
        hint,
    }
}
