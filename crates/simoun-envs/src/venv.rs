//! Where the project's Python venv keeps its packages: dm_control's suite XMLs, the
//! gymnasium bridge's imports and scikit-image's photographs are all found there.

use std::path::{Path, PathBuf};

/// The project venv, `.venv` in this workspace (found from its root at build time);
/// `None` outside a workspace build.
pub(crate) fn project_venv() -> Option<PathBuf> {
    option_env!("SIMOUN_ROOT").map(|root| PathBuf::from(root).join(".venv"))
}

/// The `lib/*/site-packages` directories of the venv at `venv`, in directory order
/// (whether or not they exist; none when `lib` cannot be read).
pub(crate) fn site_packages(venv: &Path) -> Vec<PathBuf> {
    std::fs::read_dir(venv.join("lib"))
        .map(|entries| {
            entries
                .flatten()
                .map(|e| e.path().join("site-packages"))
                .collect()
        })
        .unwrap_or_default()
}
