//! Project-local native dependencies: the Python venv, the MuJoCo shared library, and the
//! Debian EGL/Mesa packages for headless rendering.
//!
//! This runs before anything that links MuJoCo is compiled: mujoco-rs's build script needs
//! `libmujoco.so` to exist, and `.cargo/config.toml` points `MUJOCO_DYNAMIC_LINK_DIR` at
//! `.deps/mujoco`. xtask itself depends on nothing native, so it can always build first.

use anyhow::{Context, Result, bail};
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The MuJoCo version mujoco-rs 7.0.0 binds; the PyPI wheel of the same version ships it.
const MUJOCO_SONAME: &str = "libmujoco.so.3.17.0";

/// Debian packages headless EGL rendering needs (Mesa's llvmpipe driver), and the font of
/// `cargo xtask report`'s and `plot`'s figures.
const EGL_PACKAGES: &[&str] = &[
    "libegl1",
    "libegl-mesa0",
    "libgl1-mesa-dri",
    "libglvnd0",
    "fonts-dejavu-core",
];

/// Paths of the project-local dependencies, all under the repository root.
pub struct Layout {
    /// Repository root.
    pub root: PathBuf,
}

impl Layout {
    /// The layout for the repository containing this xtask.
    pub fn discover() -> Result<Self> {
        let manifest = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
        let root = manifest
            .parent()
            .context("xtask has no parent directory")?
            .to_path_buf();
        Ok(Self { root })
    }

    /// The project venv.
    pub fn venv(&self) -> PathBuf {
        self.root.join(".venv")
    }

    /// The venv's python interpreter.
    pub fn python(&self) -> PathBuf {
        self.venv().join("bin/python")
    }

    /// Where `libmujoco.so` lives for mujoco-rs's build script and the binaries' rpath.
    pub fn mujoco_dir(&self) -> PathBuf {
        self.root.join(".deps/mujoco")
    }

    fn requirements(&self) -> PathBuf {
        self.root.join("requirements/base.txt")
    }

    /// Packages installed without their dependencies (their pins would clash with base.txt).
    fn requirements_no_deps(&self) -> PathBuf {
        self.root.join("requirements/no-deps.txt")
    }

    fn stamp(&self) -> PathBuf {
        self.venv().join(".simoun-requirements")
    }
}

/// Makes sure every project-local dependency exists; cheap when all are already there.
pub fn ensure(layout: &Layout) -> Result<()> {
    ensure_egl_packages()?;
    ensure_venv(layout)?;
    ensure_mujoco_library(layout)?;
    Ok(())
}

fn ensure_venv(layout: &Layout) -> Result<()> {
    let read = |path: PathBuf| {
        fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))
    };
    // The stamp holds both files: editing either reinstalls.
    let requirements = read(layout.requirements())? + &read(layout.requirements_no_deps())?;
    if fs::read_to_string(layout.stamp()).ok().as_deref() == Some(requirements.as_str()) {
        return Ok(());
    }
    if !layout.python().exists() {
        eprintln!(
            "setup: creating the Python venv at {}",
            layout.venv().display()
        );
        run(Command::new(system_python()?)
            .args(["-m", "venv"])
            .arg(layout.venv()))?;
    }
    eprintln!("setup: installing {}", layout.requirements().display());
    pip_install(layout, &layout.requirements(), &[])?;
    eprintln!(
        "setup: installing {} (without dependencies)",
        layout.requirements_no_deps().display()
    );
    pip_install(layout, &layout.requirements_no_deps(), &["--no-deps"])?;
    fs::write(layout.stamp(), requirements)?;
    Ok(())
}

/// `pip install -r FILE` with `options` into the venv, quietly.
fn pip_install(layout: &Layout, file: &Path, options: &[&str]) -> Result<()> {
    run(Command::new(layout.python())
        .args([
            "-m",
            "pip",
            "install",
            "--quiet",
            "--disable-pip-version-check",
        ])
        .args(options)
        .arg("-r")
        .arg(file))
}

fn system_python() -> Result<&'static str> {
    for candidate in ["python3.11", "python3"] {
        if Command::new(candidate).arg("--version").output().is_ok() {
            return Ok(candidate);
        }
    }
    bail!(
        "no python3 found on PATH: install Python 3.11 (Debian: apt-get install python3 python3-venv)"
    )
}

fn ensure_mujoco_library(layout: &Layout) -> Result<()> {
    let dir = layout.mujoco_dir();
    let target = dir.join(MUJOCO_SONAME);
    let link = dir.join("libmujoco.so");
    if target.exists() && link.exists() {
        return Ok(());
    }
    let site = site_packages(layout)?;
    let source = site.join("mujoco").join(MUJOCO_SONAME);
    if !source.exists() {
        bail!(
            "{} is missing: the venv's mujoco wheel is not version 3.17.0 (check requirements/base.txt)",
            source.display()
        );
    }
    fs::create_dir_all(&dir)?;
    let partial = dir.join(format!("{MUJOCO_SONAME}.partial"));
    fs::copy(&source, &partial)
        .with_context(|| format!("copying {} to {}", source.display(), dir.display()))?;
    fs::rename(&partial, &target)?;
    if link.symlink_metadata().is_ok() {
        fs::remove_file(&link)?;
    }
    std::os::unix::fs::symlink(MUJOCO_SONAME, &link)?;
    eprintln!("setup: MuJoCo library ready in {}", dir.display());
    Ok(())
}

/// The venv's site-packages directory, asked from its own interpreter.
pub fn site_packages(layout: &Layout) -> Result<PathBuf> {
    let out = Command::new(layout.python())
        .args([
            "-c",
            "import sysconfig; print(sysconfig.get_paths()['purelib'])",
        ])
        .output()
        .with_context(|| format!("running {}", layout.python().display()))?;
    if !out.status.success() {
        bail!(
            "the venv's python failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    Ok(PathBuf::from(String::from_utf8(out.stdout)?.trim()))
}

fn ensure_egl_packages() -> Result<()> {
    let missing: Vec<&str> = EGL_PACKAGES
        .iter()
        .copied()
        .filter(|p| !dpkg_installed(p))
        .collect();
    if missing.is_empty() {
        return Ok(());
    }
    let is_root = Command::new("id")
        .arg("-u")
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim() == "0")
        .unwrap_or(false);
    if !is_root {
        bail!(
            "headless rendering needs the Debian packages {}: run `sudo apt-get install -y {}`",
            missing.join(" "),
            missing.join(" ")
        );
    }
    eprintln!("setup: installing {}", missing.join(" "));
    run(Command::new("apt-get").args(["update", "-qq"]))?;
    run(Command::new("apt-get")
        .args(["install", "-y", "-qq", "--no-install-recommends"])
        .args(&missing)
        .env("DEBIAN_FRONTEND", "noninteractive"))?;
    Ok(())
}

fn dpkg_installed(package: &str) -> bool {
    Command::new("dpkg-query")
        .args(["-W", "-f=${Status}", package])
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).contains("install ok installed"))
        .unwrap_or(false)
}

/// Runs a command, failing with its command line when it exits non-zero.
pub fn run(cmd: &mut Command) -> Result<()> {
    let status = cmd.status().with_context(|| format!("starting {cmd:?}"))?;
    if !status.success() {
        bail!("{cmd:?} failed with {status}");
    }
    Ok(())
}
