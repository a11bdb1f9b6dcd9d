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
/// Updates after the first (which pays for the allocator's first growth) whose pace gives
/// the expected wall time, or as many as [`EXPECT_WITHIN`] allows when updates are slow.
const EXPECT_AFTER_UPDATES: u64 = 10;
/// The longest wait for the expected wall time once updates have started: at the paper's
/// size on a 2-core CPU an update takes 12-15 s, so it comes from the first few.
const EXPECT_WITHIN: Duration = Duration::from_secs(40);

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
    /// When the first update finished, and at which env step: the pace from there on
    /// (updates and env steps together) is the pace of the rest of the run.
    first_update: Option<(Instant, u64)>,
    updates: u64,
    expected_printed: bool,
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
            first_update: None,
            updates: 0,
            expected_printed: false,
        }
    }

    /// Seconds left at `env_step` at the pace since the first update (`None` before the
    /// updates have run long enough to say).
    fn seconds_left(&self, env_step: u64) -> Option<f64> {
        let (since, at) = self.first_update?;
        let done = env_step.saturating_sub(at) as f64;
        (done > 0.0).then(|| {
            let rate = done / since.elapsed().as_secs_f64().max(1e-9);
            self.end.saturating_sub(env_step) as f64 / rate
        })
    }

    /// The one line that tells the run's length from its first updates (random steps and
    /// start-up are much faster or slower than training, so no earlier figure says it).
    fn expect(&mut self, env_step: u64) {
        let Some((since, _)) = self.first_update.filter(|_| !self.expected_printed) else {
            return;
        };
        let measured = self.updates.saturating_sub(1);
        let ready =
            measured >= EXPECT_AFTER_UPDATES || (measured >= 1 && since.elapsed() >= EXPECT_WITHIN);
        if !ready {
            return;
        }
        let Some(left) = self.seconds_left(env_step) else {
            return;
        };
        self.expected_printed = true;
        let total = self.started.elapsed().as_secs_f64() + left;
        self.println(&format!(
            "expected wall time: {} for this run ({} from now), from the pace of its first {measured} updates over {:.0} s; evaluations add to it",
            hms(total),
            hms(left),
            since.elapsed().as_secs_f64()
        ));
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
        if updated {
            self.updates += 1;
            if self.first_update.is_none() {
                self.first_update = Some((Instant::now(), env_step));
            }
        }
        self.expect(env_step);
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
                // The pace since the first update once there is one: the random phase's
                // pace says nothing about the rest.
                let eta = self.seconds_left(env_step).unwrap_or_else(|| {
                    let done = (env_step - self.start_step) as f64;
                    let rate = done / self.started.elapsed().as_secs_f64();
                    self.end.saturating_sub(env_step) as f64 / rate.max(1e-9)
                });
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The expected time waits for updates, then comes once, from their pace.
    #[test]
    fn the_expected_time_comes_once_from_the_updates_pace() {
        let mut p = Progress::new(0, 10_000);
        for step in 1..=500 {
            p.step(step, 1, false);
        }
        assert!(!p.expected_printed, "random steps give no expected time");
        assert_eq!(p.seconds_left(500), None);
        for step in 501..501 + EXPECT_AFTER_UPDATES {
            p.step(step, 1, true);
        }
        assert!(
            !p.expected_printed,
            "the first update's pace alone is not taken"
        );
        p.step(501 + EXPECT_AFTER_UPDATES, 1, true);
        assert!(p.expected_printed);
        let left = p.seconds_left(600).expect("a pace");
        assert!(left.is_finite() && left > 0.0);
    }
}
