//! Training progress for people: an indicatif bar (env steps, the last episode's return,
//! updates/s, ETA) when stderr is a terminal; a progress line every 10 s otherwise (CI,
//! log files), as before.

use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::time::{Duration, Instant};

/// Seconds between progress lines when there is no terminal.
const LINE_EVERY: Duration = Duration::from_secs(10);
/// Seconds between updates of the bar's message.
const BAR_EVERY: Duration = Duration::from_secs(1);

/// The progress display of one `Trainer::run`.
#[derive(Debug)]
pub struct Progress {
    bar: Option<ProgressBar>,
    end: u64,
    start_step: u64,
    started: Instant,
    last_report: Instant,
    updates_since: u64,
    last_return: Option<f64>,
}

impl Progress {
    /// Progress from `start` to `end` env steps: a bar on a terminal, lines elsewhere.
    pub fn new(start: u64, end: u64) -> Self {
        let bar = std::io::stderr().is_terminal().then(|| {
            let bar = ProgressBar::new(end).with_position(start);
            bar.set_style(
                ProgressStyle::with_template(
                    "{bar:30.cyan/blue} {pos}/{len} env steps | {msg} | ETA {eta}",
                )
                .expect("a valid template")
                .progress_chars("=> "),
            );
            bar
        });
        let now = Instant::now();
        Self {
            bar,
            end,
            start_step: start,
            started: now,
            last_report: now,
            updates_since: 0,
            last_return: None,
        }
    }

    /// Prints a line without breaking the bar.
    pub fn println(&self, line: &str) {
        match &self.bar {
            Some(bar) => bar.println(line),
            None => eprintln!("{line}"),
        }
    }

    /// Records the episode just finished.
    pub fn episode_done(&mut self, ret: f64) {
        self.last_return = Some(ret);
    }

    /// After each agent step at `env_step` of `episode` (`updated`: whether it trained).
    pub fn step(&mut self, env_step: u64, episode: u64, updated: bool) {
        self.updates_since += u64::from(updated);
        if let Some(bar) = &self.bar {
            // Cheap: indicatif redraws at its own rate.
            bar.set_position(env_step);
        }
        let elapsed = self.last_report.elapsed();
        let every = if self.bar.is_some() {
            BAR_EVERY
        } else {
            LINE_EVERY
        };
        if elapsed < every {
            return;
        }
        let updates_per_s = self.updates_since as f64 / elapsed.as_secs_f64();
        let last = self
            .last_return
            .map_or("-".to_string(), |r| format!("{r:.1}"));
        match &self.bar {
            Some(bar) => {
                bar.set_message(format!(
                    "episode {episode} | last return {last} | {updates_per_s:.2} updates/s"
                ));
            }
            None => {
                let done = (env_step - self.start_step) as f64;
                let rate = done / self.started.elapsed().as_secs_f64();
                let eta = self.end.saturating_sub(env_step) as f64 / rate.max(1e-9);
                eprintln!(
                    "  step {env_step}/{} ({:.1}%) | episode {episode} | last return {last} | {updates_per_s:.2} updates/s | ETA {}",
                    self.end,
                    100.0 * env_step as f64 / self.end as f64,
                    hms(eta)
                );
            }
        }
        self.last_report = Instant::now();
        self.updates_since = 0;
    }

    /// Ends the bar (the terminal keeps its last state).
    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.abandon();
        }
    }
}

fn hms(seconds: f64) -> String {
    let s = seconds.max(0.0) as u64;
    format!("{}h{:02}m{:02}s", s / 3600, (s / 60) % 60, s % 60)
}
