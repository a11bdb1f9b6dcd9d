//! CSV logs of a run: `train.csv` (one row per training episode) and `eval.csv` (one row
//! per evaluation).

use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};

/// Header of `train.csv`.
pub const TRAIN_HEADER: &str = "env_step,episode,return,length,critic_loss,actor_loss,transition_loss,contrastive_loss,reward_loss,alpha,beta,intrinsic_reward,updates_per_s,skipped_updates";
/// TensorBoard tags of `train.csv`'s update statistics (its columns 5-12, the order of
/// `EpisodeMeans::means`).
pub const TRAIN_STAT_TAGS: [&str; 8] = [
    "train/critic_loss",
    "train/actor_loss",
    "train/transition_loss",
    "train/contrastive_loss",
    "train/reward_loss",
    "train/alpha",
    "train/beta",
    "train/intrinsic_reward",
];
/// Header of `eval.csv`.
pub const EVAL_HEADER: &str = "env_step,mean_return,std_return,episodes";

/// An append-only CSV file whose first column is the env step.
pub struct CsvLog {
    path: PathBuf,
    file: File,
}

impl CsvLog {
    /// Opens `path` for appending, writing `header` if the file is new. On resume, rows
    /// whose step is not below `keep_below` (written after the checkpoint) are dropped
    /// first, so a killed run never logs a step twice; without it (a new run) the file is
    /// started afresh.
    pub fn open(path: &Path, header: &str, keep_below: Option<u64>) -> std::io::Result<Self> {
        if let Some(limit) = keep_below
            && path.exists()
        {
            let kept: Vec<String> = BufReader::new(File::open(path)?)
                .lines()
                .collect::<Result<Vec<_>, _>>()?
                .into_iter()
                .enumerate()
                .filter(|(i, line)| {
                    *i == 0
                        || line
                            .split(',')
                            .next()
                            .and_then(|s| s.parse::<u64>().ok())
                            .is_some_and(|step| step < limit)
                })
                .map(|(_, l)| l)
                .collect();
            let tmp = path.with_extension("csv.partial");
            std::fs::write(&tmp, kept.join("\n") + "\n")?;
            std::fs::rename(&tmp, path)?;
        }
        // A new run (no `keep_below`) starts the file afresh: rows of an earlier attempt
        // that died before its first checkpoint are not this run's.
        if keep_below.is_none() && path.exists() {
            std::fs::remove_file(path)?;
        }
        let new = !path.exists();
        let mut file = OpenOptions::new().create(true).append(true).open(path)?;
        if new {
            writeln!(file, "{header}")?;
        }
        Ok(Self {
            path: path.to_path_buf(),
            file,
        })
    }

    /// Appends one row and flushes it.
    pub fn row(&mut self, fields: &[String]) -> std::io::Result<()> {
        writeln!(self.file, "{}", fields.join(","))?;
        self.file.flush()
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// A float for a CSV cell; empty when absent.
pub fn cell(v: Option<f32>) -> String {
    v.map(|x| format!("{x:.6}")).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tensorboard_tags_name_the_csv_columns() {
        let columns: Vec<&str> = TRAIN_HEADER.split(',').skip(4).take(8).collect();
        let tags: Vec<&str> = TRAIN_STAT_TAGS.iter().map(|t| &t[6..]).collect();
        assert_eq!(columns, tags);
    }
}
