//! Where dm_control's suite XMLs are found.

use crate::EnvError;
use std::path::PathBuf;

/// Environment variable naming the `dm_control/suite` directory explicitly.
pub const SUITE_DIR_VAR: &str = "SIMOUN_DMC_SUITE";

/// The `dm_control/suite` directory: `$SIMOUN_DMC_SUITE`, else the project venv's copy
/// (found from this workspace's root at build time), else an error listing what was tried.
pub fn suite_dir() -> Result<PathBuf, EnvError> {
    let mut searched = Vec::new();
    if let Some(dir) = std::env::var_os(SUITE_DIR_VAR) {
        let dir = PathBuf::from(dir);
        if dir.join("cartpole.xml").exists() {
            return Ok(dir);
        }
        searched.push(dir);
    }
    if let Some(venv) = crate::venv::project_venv() {
        for packages in crate::venv::site_packages(&venv) {
            let dir = packages.join("dm_control/suite");
            if dir.join("cartpole.xml").exists() {
                return Ok(dir);
            }
            searched.push(dir);
        }
        if searched.is_empty() {
            searched.push(venv.join("lib"));
        }
    }
    Err(EnvError::AssetsNotFound { searched })
}
