//! The font of the figures' text: plotters draws text with a TrueType font registered at
//! run time (no system font library is linked), DejaVu Sans unless one is named.

use anyhow::{Context, Result, bail};
use plotters::style::FontStyle;
use std::path::{Path, PathBuf};

/// Where Debian's `fonts-dejavu-core` (which `.ci/run` and docs/setup.md install) and
/// other common layouts keep DejaVu Sans.
const DEJAVU: [&str; 4] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/local/share/fonts/DejaVuSans.ttf",
];

/// Registers `font` (or the first DejaVu Sans found) as plotters' `sans-serif`; once per
/// process is enough, later calls do nothing.
pub fn register(font: Option<&Path>) -> Result<()> {
    static DONE: std::sync::OnceLock<()> = std::sync::OnceLock::new();
    if DONE.get().is_some() {
        return Ok(());
    }
    let path: PathBuf = match font {
        Some(f) => f.to_path_buf(),
        None => match DEJAVU.iter().map(Path::new).find(|p| p.exists()) {
            Some(p) => p.to_path_buf(),
            None => bail!(
                "no font for the figures' text: none of {} exists; install DejaVu Sans \
                 (Debian: apt-get install fonts-dejavu-core) or pass --font FILE.ttf",
                DEJAVU.join(", ")
            ),
        },
    };
    let bytes = std::fs::read(&path).with_context(|| format!("reading font {}", path.display()))?;
    // plotters keeps the font for the process: the bytes live as long.
    let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
    plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
        .map_err(|_| anyhow::anyhow!("{}: not a TrueType font", path.display()))?;
    DONE.set(()).ok();
    Ok(())
}
