//! CSV logs of a run: `train.csv` (one row per training episode) and `eval.csv` (one row
//! per evaluation).
//!
//! On resume each file is checked before it is cut back to the checkpoint: the header,
//! every complete row's fields, and the number of rows the checkpoint accounts for. A
//! damaged or shortened log is an error naming the file and line, never a silently
//! dropped row; only an unfinished last line (a kill inside a write) is let go.

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Header of `train.csv` in an SPR run (`algorithm = "spr"`): one row per game, with its
/// updates' mean RL loss, weighted self-predictive loss and new priority.
pub const SPR_TRAIN_HEADER: &str =
    "env_step,episode,return,length,rl_loss,spr_loss,mean_priority,updates_per_s,skipped_updates";
/// Header of `train.csv`: the update statistics of [`TRAIN_STAT_TAGS`], the pace, then
/// the diagnostics of [`TRAIN_DIAGNOSTIC_TAGS`] (added later, so at the end: older logs
/// widen with empty cells).
pub const TRAIN_HEADER: &str = "env_step,episode,return,length,critic_loss,actor_loss,transition_loss,contrastive_loss,reward_loss,alpha,beta,intrinsic_reward,updates_per_s,skipped_updates,intrinsic_std,intrinsic_td_corr,policy_entropy,structure_entropy,structure_peak,grad_norm_q,grad_norm_tran,grad_norm_con,grad_norm_re";
/// TensorBoard tags of `train.csv`'s diagnostics (its last nine columns, the order of
/// `EpisodeMeans::diagnostics`): whether each mechanism works (docs/commands.md).
pub const TRAIN_DIAGNOSTIC_TAGS: [&str; 9] = [
    "train/intrinsic_std",
    "train/intrinsic_td_corr",
    "train/policy_entropy",
    "train/structure_entropy",
    "train/structure_peak",
    "train/grad_norm_q",
    "train/grad_norm_tran",
    "train/grad_norm_con",
    "train/grad_norm_re",
];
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
/// Header of `eval.csv`: the return, then the driving task's Table 2 measures (means over
/// the episodes; empty for tasks without them), whose names [`EVAL_MEASURES`] lists, then
/// the setting the episodes ran in (a DMControl-GB mode, `train` unless `eval_modes` says
/// more, or a DrawerWorld texture; empty in rows of logs begun before the column), then
/// the measures added since, [`EVAL_LATE_MEASURES`] (DrawerWorld's success rate).
pub const EVAL_HEADER: &str = "env_step,mean_return,std_return,episodes,distance_m,crash_intensity,steer_pct,brake_pct,mode,success_pct";
/// Whether a cell of a text column holds a valid value.
type CellCheck = fn(&str) -> bool;
/// Columns of the logs that hold names, not numbers, each with its check of a cell.
const TEXT_COLUMNS: [(&str, CellCheck); 1] = [("mode", |cell| {
    crate::eval_setting::EvalSetting::from_name(cell).is_some()
})];
/// The episode measures `eval.csv` logs after its first four columns, in its order.
pub const EVAL_MEASURES: [&str; 4] = ["distance_m", "crash_intensity", "steer_pct", "brake_pct"];
/// The episode measures `eval.csv` logs after `mode` (added later, so at the end: older
/// logs widen with empty cells): the percentage of successful episodes (DrawerWorld).
pub const EVAL_LATE_MEASURES: [&str; 1] = ["success_pct"];

/// A log that cannot be continued: which file, which line, what is wrong.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// The file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// The file's content does not match what the checkpoint says was logged.
    #[error(
        "{}{}: {reason}. The checkpoint cannot be continued against it: restore the file \
         from a copy, or delete it to start the log afresh from the checkpoint's step",
        path.display(),
        line.map(|l| format!(" line {l}")).unwrap_or_default()
    )]
    Damaged {
        /// The file.
        path: PathBuf,
        /// The line (1-based), when one is to blame.
        line: Option<usize>,
        /// What is wrong.
        reason: String,
    },
}

/// What a resumed log must hold: the rows from before the checkpoint, and how many.
#[derive(Debug, Clone, Copy)]
pub struct KeepRows {
    /// Rows whose step (first column) is at or above this were written after the
    /// checkpoint and are dropped.
    pub below_step: u64,
    /// How many rows the checkpoint accounts for below that step.
    pub count: u64,
}

/// An append-only CSV file whose first column is the env step.
pub struct CsvLog {
    path: PathBuf,
    file: File,
}

impl CsvLog {
    /// Opens `path` for appending, writing `header` if the file is new. On resume
    /// (`keep` given) the file is checked and cut back to the rows before the checkpoint,
    /// so a killed run never logs a step twice (a deleted log starts afresh); without it
    /// (a new run) the file is started afresh.
    pub fn open(path: &Path, header: &str, keep: Option<KeepRows>) -> Result<Self, LogError> {
        let io = |source| LogError::Io {
            path: path.to_path_buf(),
            source,
        };
        match keep {
            Some(keep) if path.exists() => {
                let bytes = std::fs::read(path).map_err(io)?;
                let kept = kept_rows(path, &bytes, header, keep)?;
                let tmp = path.with_extension("csv.partial");
                let mut text = String::with_capacity(bytes.len());
                text.push_str(header);
                text.push('\n');
                for row in kept {
                    text.push_str(&row);
                    text.push('\n');
                }
                std::fs::write(&tmp, text).map_err(|source| LogError::Io {
                    path: tmp.clone(),
                    source,
                })?;
                std::fs::rename(&tmp, path).map_err(io)?;
            }
            // A new run starts the file afresh: rows of an earlier attempt that died
            // before its first checkpoint are not this run's.
            None if path.exists() => std::fs::remove_file(path).map_err(io)?,
            _ => {}
        }
        let new = !path.exists();
        let mut file = OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .map_err(io)?;
        if new {
            writeln!(file, "{header}").map_err(io)?;
        }
        Ok(Self {
            path: path.to_path_buf(),
            file,
        })
    }

    /// Appends one row and flushes it.
    pub fn row(&mut self, fields: &[String]) -> Result<(), LogError> {
        writeln!(self.file, "{}", fields.join(","))
            .and_then(|()| self.file.flush())
            .map_err(|source| LogError::Io {
                path: self.path.clone(),
                source,
            })
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// The rows of a log's `bytes` to keep on resume, checked against `header` and `keep`.
fn kept_rows(
    path: &Path,
    bytes: &[u8],
    header: &str,
    keep: KeepRows,
) -> Result<Vec<String>, LogError> {
    let damaged = |line: Option<usize>, reason: String| LogError::Damaged {
        path: path.to_path_buf(),
        line,
        reason,
    };
    let mut lines: Vec<&[u8]> = bytes.split(|&b| b == b'\n').collect();
    // The piece after the last newline: empty, or a row whose write a kill cut short.
    // Such a row is never one the checkpoint accounts for (rows are written before the
    // checkpoint of their step), so it goes; a short count below catches the rest.
    lines.pop();
    let Some((first, rows)) = lines.split_first() else {
        return Err(damaged(Some(1), "empty: no header line".into()));
    };
    let columns = header.split(',').count();
    // A log begun by an earlier build may lack columns added since at its end; its rows
    // get empty cells for them.
    let found = std::str::from_utf8(first).unwrap_or("");
    let missing = if found == header {
        0
    } else if !found.is_empty() && header.starts_with(&format!("{found},")) {
        columns - found.split(',').count()
    } else {
        return Err(damaged(
            Some(1),
            format!("the header is not this log's (expected `{header}`)"),
        ));
    };
    let mut kept = Vec::new();
    let mut last_step = 0u64;
    for (i, raw) in rows.iter().enumerate() {
        let line = Some(i + 2);
        let text = std::str::from_utf8(raw).map_err(|_| damaged(line, "not UTF-8 text".into()))?;
        let fields: Vec<&str> = text.split(',').collect();
        if fields.len() + missing != columns {
            return Err(damaged(
                line,
                format!(
                    "{} fields where the header has {}",
                    fields.len(),
                    columns - missing
                ),
            ));
        }
        let step: u64 = fields[0]
            .parse()
            .map_err(|_| damaged(line, format!("`{}` is not an env step", fields[0])))?;
        if step < last_step {
            return Err(damaged(
                line,
                format!("env step {step} comes after env step {last_step}"),
            ));
        }
        last_step = step;
        for (name, cell) in header.split(',').zip(&fields).skip(1) {
            if cell.is_empty() {
                continue;
            }
            match TEXT_COLUMNS.iter().find(|(n, _)| *n == name) {
                Some((_, valid)) if !valid(cell) => {
                    return Err(damaged(line, format!("`{cell}` is not a valid {name}")));
                }
                Some(_) => {}
                None if cell.parse::<f64>().is_err() => {
                    return Err(damaged(line, format!("`{cell}` is not a number")));
                }
                None => {}
            }
        }
        if step < keep.below_step {
            kept.push(format!("{text}{}", ",".repeat(missing)));
        }
    }
    if kept.len() as u64 != keep.count {
        return Err(damaged(
            None,
            format!(
                "{} rows before env step {}, but the checkpoint accounts for {} (the file was \
                 cut short or edited)",
                kept.len(),
                keep.below_step,
                keep.count
            ),
        ));
    }
    Ok(kept)
}

/// A float for a CSV cell; empty when absent.
pub fn cell(v: Option<f32>) -> String {
    v.map(|x| format!("{x:.6}")).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eval_measures_name_the_csv_columns() {
        let columns: Vec<&str> = EVAL_HEADER.split(',').skip(4).take(4).collect();
        assert_eq!(columns, EVAL_MEASURES);
        let tail: Vec<&str> = EVAL_HEADER.split(',').skip(8).collect();
        assert_eq!(tail[0], "mode");
        assert_eq!(tail[1..], EVAL_LATE_MEASURES);
    }

    #[test]
    fn resumed_eval_logs_keep_mode_names_and_widen_old_files() {
        let dir = std::env::temp_dir().join(format!("simoun-logs-mode-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("eval.csv");
        // One evaluation in two modes, then one cut by the checkpoint.
        std::fs::write(
            &path,
            format!(
                "{EVAL_HEADER}\n0,1.0,0.0,2,,,,,train,\n0,0.5,0.0,2,,,,,video-hard,\n10,2.0,0.0,2,,,,,train,\n"
            ),
        )
        .unwrap();
        let keep = KeepRows {
            below_step: 10,
            count: 2,
        };
        CsvLog::open(&path, EVAL_HEADER, Some(keep)).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.ends_with(",video-hard,\n"), "{text}");
        assert_eq!(text.lines().count(), 3);
        let keep = KeepRows {
            below_step: 10,
            count: 1,
        };
        // A file begun before the mode column: rows gain an empty mode and success rate.
        let before_mode = "env_step,mean_return,std_return,episodes,distance_m,crash_intensity,steer_pct,brake_pct";
        // One begun before the success rate: rows gain an empty success rate.
        let before_success = format!("{before_mode},mode");
        for (old, row, widened) in [
            (before_mode, "0,1.0,0.0,2,,,,", "0,1.0,0.0,2,,,,,,"),
            (
                before_success.as_str(),
                "0,1.0,0.0,2,,,,,train",
                "0,1.0,0.0,2,,,,,train,",
            ),
        ] {
            std::fs::write(&path, format!("{old}\n{row}\n")).unwrap();
            CsvLog::open(&path, EVAL_HEADER, Some(keep)).unwrap();
            let text = std::fs::read_to_string(&path).unwrap();
            assert_eq!(text, format!("{EVAL_HEADER}\n{widened}\n"));
        }
        // Texture names are settings too.
        std::fs::write(
            &path,
            format!("{EVAL_HEADER}\n0,1.0,0.0,1,,,,,fabric,100.0\n"),
        )
        .unwrap();
        CsvLog::open(&path, EVAL_HEADER, Some(keep)).unwrap();
        // A name in a numeric column, or an unknown mode, is damage.
        for row in [
            "0,train,0.0,2,,,,,train,",
            "0,1.0,0.0,2,,,,,tbain,",
            "0,1.0,0.0,2,,,,,grid,all",
        ] {
            std::fs::write(&path, format!("{EVAL_HEADER}\n{row}\n")).unwrap();
            assert!(
                CsvLog::open(&path, EVAL_HEADER, Some(keep)).is_err(),
                "{row}"
            );
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn tensorboard_tags_name_the_csv_columns() {
        let columns: Vec<&str> = TRAIN_HEADER.split(',').skip(4).take(8).collect();
        let tags: Vec<&str> = TRAIN_STAT_TAGS.iter().map(|t| &t[6..]).collect();
        assert_eq!(columns, tags);
        let columns: Vec<&str> = TRAIN_HEADER.split(',').skip(14).collect();
        let tags: Vec<&str> = TRAIN_DIAGNOSTIC_TAGS.iter().map(|t| &t[6..]).collect();
        assert_eq!(columns, tags);
    }
}
