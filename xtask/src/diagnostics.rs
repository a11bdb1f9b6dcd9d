//! The report's diagnostics section (issue 41): whether each mechanism of the update
//! worked, from the runs' `train.csv` columns (alpha, beta, the curiosity bonus and its
//! spread, the policy's entropy, Eq. 4's map against the uniform one, each loss's
//! gradient on the encoder), averaged over the episodes that led up to each report point.

use anyhow::Result;
use std::collections::BTreeMap;
use std::fmt::Write;

/// The `train.csv` columns the section reads, in its order.
pub const COLUMNS: [&str; 12] = [
    "alpha",
    "beta",
    "intrinsic_reward",
    "intrinsic_std",
    "intrinsic_td_corr",
    "policy_entropy",
    "structure_entropy",
    "structure_peak",
    "grad_norm_q",
    "grad_norm_tran",
    "grad_norm_con",
    "grad_norm_re",
];

/// One run's `train.csv` as the section reads it: each row's env step and, per column
/// of [`COLUMNS`] the header has, its cells (`None` where empty or not a number).
#[derive(Debug, Clone, Default)]
pub struct TrainLog {
    steps: Vec<u64>,
    cells: BTreeMap<&'static str, Vec<Option<f64>>>,
}

impl TrainLog {
    /// Parses a `train.csv` text (logs of older builds lack the later columns).
    pub fn parse(text: &str) -> Self {
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
        let at: Vec<(&'static str, usize)> = COLUMNS
            .iter()
            .filter_map(|&c| header.iter().position(|h| *h == c).map(|i| (c, i)))
            .collect();
        let mut log = Self::default();
        for line in lines {
            let fields: Vec<&str> = line.split(',').collect();
            let Some(step) = fields.first().and_then(|s| s.parse().ok()) else {
                continue;
            };
            log.steps.push(step);
            for &(column, i) in &at {
                let cell = fields.get(i).and_then(|c| c.parse::<f64>().ok());
                log.cells.entry(column).or_default().push(cell);
            }
        }
        log
    }

    /// The mean of `column` over the rows with env steps in `(from, to]` that have a
    /// value; `None` when none has.
    pub fn window_mean(&self, column: &str, from: u64, to: u64) -> Option<f64> {
        let cells = self.cells.get(column)?;
        let values: Vec<f64> = self
            .steps
            .iter()
            .zip(cells)
            .filter(|(s, _)| **s > from && **s <= to)
            .filter_map(|(_, c)| *c)
            .collect();
        (!values.is_empty()).then(|| values.iter().sum::<f64>() / values.len() as f64)
    }
}

/// Three significant digits, `–` for none.
fn cell(v: Option<f64>) -> String {
    match v {
        None => "–".into(),
        Some(0.0) => "0".into(),
        Some(x) => {
            let digits = (2 - x.abs().log10().floor() as i32).clamp(0, 6) as usize;
            format!("{x:.digits$}")
        }
    }
}

/// Writes the section: for each point, a row per variant with each column's mean over
/// its runs of their means over the episodes in `(point - window, point]`. `runs` pairs
/// each run's variant with its log.
pub fn section(
    md: &mut String,
    runs: &[(&str, &TrainLog)],
    variants: &[&str],
    points: &[u64],
    window: u64,
) -> Result<()> {
    writeln!(md, "## Diagnostics\n")?;
    writeln!(
        md,
        "Each cell: the mean over a variant's runs of each run's mean over its training \
         episodes in the {window} env steps up to the point (`train.csv`; \
         docs/commands.md says what each column measures); – where the variant lacks the \
         mechanism or no run logged it.\n"
    )?;
    for &point in points {
        let from = point.saturating_sub(window);
        let means: Vec<(&str, Vec<Option<f64>>)> = variants
            .iter()
            .map(|&v| {
                let per_column = COLUMNS
                    .iter()
                    .map(|c| {
                        let values: Vec<f64> = runs
                            .iter()
                            .filter(|(rv, _)| *rv == v)
                            .filter_map(|(_, log)| log.window_mean(c, from, point))
                            .collect();
                        (!values.is_empty())
                            .then(|| values.iter().sum::<f64>() / values.len() as f64)
                    })
                    .collect();
                (v, per_column)
            })
            .collect();
        // Only the columns some variant logged.
        let shown: Vec<usize> = (0..COLUMNS.len())
            .filter(|&i| means.iter().any(|(_, m)| m[i].is_some()))
            .collect();
        writeln!(md, "### Up to {point} env steps\n")?;
        if shown.is_empty() {
            writeln!(md, "No run logged diagnostics up to this point.\n")?;
            continue;
        }
        let names: Vec<&str> = shown.iter().map(|&i| COLUMNS[i]).collect();
        writeln!(md, "| variant | {} |", names.join(" | "))?;
        writeln!(md, "|---|{}", "---|".repeat(shown.len()))?;
        for (v, m) in &means {
            let cells: Vec<String> = shown.iter().map(|&i| cell(m[i])).collect();
            writeln!(md, "| {v} | {} |", cells.join(" | "))?;
        }
        writeln!(md)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const LOG: &str = "env_step,episode,return,alpha,beta,grad_norm_q\n\
        1000,0,1.0,,,\n\
        9000,8,1.0,0.10,0.001,\n\
        10000,9,1.0,0.20,0.003,4.0\n\
        11000,10,1.0,0.30,,\n";

    #[test]
    fn window_means_skip_empty_cells_and_rows_outside() {
        let log = TrainLog::parse(LOG);
        let mean = log.window_mean("alpha", 0, 10000).unwrap();
        assert!((mean - 0.15).abs() < 1e-12, "{mean}");
        assert_eq!(log.window_mean("grad_norm_q", 0, 10000), Some(4.0));
        assert_eq!(log.window_mean("grad_norm_q", 10000, 20000), None);
        assert_eq!(
            log.window_mean("intrinsic_std", 0, 20000),
            None,
            "no column"
        );
    }

    #[test]
    fn the_section_averages_runs_and_shows_only_logged_columns() {
        let a = TrainLog::parse(LOG);
        let b = TrainLog::parse(&LOG.replace("0.20,0.003", "0.40,0.005"));
        let mut md = String::new();
        section(
            &mut md,
            &[("x", &a), ("x", &b)],
            &["x", "y"],
            &[10000],
            10000,
        )
        .unwrap();
        // alpha: runs' means 0.15 and 0.25, so 0.2; beta: 0.002 and 0.003.
        assert!(
            md.contains("| variant | alpha | beta | grad_norm_q |"),
            "{md}"
        );
        assert!(md.contains("| x | 0.200 | 0.00250 | 4.00 |"), "{md}");
        assert!(md.contains("| y | – | – | – |"), "{md}");
        assert!(!md.contains("policy_entropy"));
    }
}
