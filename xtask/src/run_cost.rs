//! What a run cost on the machine that ran it, so that a user can size a larger version of
//! an experiment: its wall time, read from its TensorBoard event files (each start's first
//! to last event, summed over its starts, so the hours between a stop and its resume do
//! not count), and its training rate, the median of its episodes' `updates_per_s` in
//! `train.csv` (the episodes with updates). A run's files copied out of its run directory
//! (`cargo xtask collect`) carry the wall time in `cost.toml` instead of the event files.

use anyhow::{Context, Result, bail};
use std::path::Path;

/// A run's wall time and training rate; `None` where its files do not say.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RunCost {
    /// Seconds from each start's first event to its last, summed over the starts.
    pub wall_s: Option<f64>,
    /// The median of the episodes' updates per second (those with updates).
    pub updates_per_s: Option<f64>,
}

impl RunCost {
    /// Reads the cost of the run in `dir`: its `events.out.tfevents.*` files (or, without
    /// any, its `cost.toml`) and the text of its `train.csv` (`None` without one), which
    /// the caller has read already.
    pub fn read(dir: &Path, train_csv: Option<&str>) -> Result<Self> {
        let updates_per_s = match train_csv {
            Some(text) => training_rate(text, &dir.join("train.csv"))?,
            None => None,
        };
        let wall_s = match event_wall_time(dir)? {
            Some(wall) => Some(wall.seconds),
            None => recorded_wall_seconds(&dir.join(COST_FILE))?,
        };
        Ok(Self {
            wall_s,
            updates_per_s,
        })
    }
}

/// The file in a collected run's directory that keeps its wall time.
pub const COST_FILE: &str = "cost.toml";

/// A run's wall time as its event files tell it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EventWallTime {
    /// Seconds from each start's first event to its last, summed.
    pub seconds: f64,
    /// The starts (event files with at least one complete record).
    pub starts: usize,
}

impl EventWallTime {
    /// `cost.toml`'s text for it: the wall time where the event files are not copied.
    pub fn cost_toml(&self) -> String {
        format!(
            "# Written by `cargo xtask collect` from the run's TensorBoard event files: each\n\
             # start's first to last event, summed over its {} start(s) ({}).\n\
             wall_s = {:.1}\n",
            self.starts,
            hours_minutes(self.seconds),
            self.seconds
        )
    }
}

/// The `wall_s` of a `cost.toml` (`None` without the file).
fn recorded_wall_seconds(path: &Path) -> Result<Option<f64>> {
    let Ok(text) = std::fs::read_to_string(path) else {
        return Ok(None);
    };
    let table: toml::Table = text
        .parse()
        .with_context(|| format!("{}: not TOML", path.display()))?;
    let seconds = match table.get("wall_s") {
        Some(toml::Value::Float(s)) => *s,
        Some(toml::Value::Integer(s)) => *s as f64,
        Some(other) => bail!(
            "{}: `wall_s` is {other}, expected a number of seconds",
            path.display()
        ),
        None => bail!(
            "{}: no `wall_s` (the run's wall time in seconds)",
            path.display()
        ),
    };
    if !(seconds.is_finite() && seconds >= 0.0) {
        bail!(
            "{}: `wall_s` is {seconds}, expected seconds >= 0",
            path.display()
        );
    }
    Ok(Some(seconds))
}

/// The run's wall time over its event files, one per start; `None` without any.
pub fn event_wall_time(dir: &Path) -> Result<Option<EventWallTime>> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Ok(None);
    };
    let mut total: Option<EventWallTime> = None;
    for entry in entries {
        let path = entry.with_context(|| format!("{}", dir.display()))?.path();
        let is_events = path
            .file_name()
            .and_then(|n| n.to_str())
            .is_some_and(|n| n.starts_with("events.out.tfevents."));
        if !is_events {
            continue;
        }
        let bytes = std::fs::read(&path).with_context(|| format!("{}", path.display()))?;
        let times = event_wall_times(&bytes);
        if let (Some(first), Some(last)) = (times.first(), times.last()) {
            let wall = total.get_or_insert(EventWallTime {
                seconds: 0.0,
                starts: 0,
            });
            wall.seconds += (last - first).max(0.0);
            wall.starts += 1;
        }
    }
    Ok(total)
}

/// The `wall_time` of each complete TFRecord of an event file, in file order. A record
/// cut short (a process killed mid-write) ends the list.
fn event_wall_times(bytes: &[u8]) -> Vec<f64> {
    let mut times = Vec::new();
    let mut rest = bytes;
    // A record: u64 length, u32 masked CRC of the length, the data, u32 masked CRC of it.
    while rest.len() >= 12 {
        let len = u64::from_le_bytes(rest[..8].try_into().expect("8 bytes")) as usize;
        let Some(end) = len.checked_add(16).filter(|&end| end <= rest.len()) else {
            break;
        };
        if let Some(t) = wall_time_field(&rest[12..12 + len]) {
            times.push(t);
        }
        rest = &rest[end..];
    }
    times
}

/// Field 1 of a `tensorflow.Event` (`double wall_time`), found among its top-level fields.
fn wall_time_field(mut event: &[u8]) -> Option<f64> {
    while !event.is_empty() {
        let key = varint(&mut event)?;
        let (field, wire) = (key >> 3, key & 7);
        match wire {
            1 if field == 1 => {
                let bits = u64::from_le_bytes(event.get(..8)?.try_into().ok()?);
                return Some(f64::from_bits(bits));
            }
            0 => {
                varint(&mut event)?;
            }
            1 => event = event.get(8..)?,
            2 => {
                let len = varint(&mut event)? as usize;
                event = event.get(len..)?;
            }
            5 => event = event.get(4..)?,
            _ => return None,
        }
    }
    None
}

/// Reads one protobuf varint off the front of `bytes`.
fn varint(bytes: &mut &[u8]) -> Option<u64> {
    let mut value = 0u64;
    for (i, &b) in bytes.iter().enumerate().take(10) {
        value |= u64::from(b & 0x7f) << (7 * i);
        if b & 0x80 == 0 {
            *bytes = &bytes[i + 1..];
            return Some(value);
        }
    }
    None
}

/// The median of the nonzero `updates_per_s` cells of a `train.csv`'s text (read from
/// `path`, which errors name); `None` without the column or an episode with updates.
fn training_rate(text: &str, path: &Path) -> Result<Option<f64>> {
    let mut lines = text.lines().enumerate();
    let Some(column) = lines
        .next()
        .and_then(|(_, h)| h.split(',').position(|c| c == "updates_per_s"))
    else {
        return Ok(None);
    };
    let mut rates = Vec::new();
    for (i, line) in lines.filter(|(_, l)| !l.trim().is_empty()) {
        let cell = line.split(',').nth(column).unwrap_or("");
        let rate: f64 = cell.parse().with_context(|| {
            format!(
                "{} line {}: `updates_per_s` is `{cell}`, not a number",
                path.display(),
                i + 1
            )
        })?;
        if rate > 0.0 {
            rates.push(rate);
        }
    }
    Ok(median(&mut rates))
}

/// The median (the mean of the middle two for an even count); `None` when empty.
pub fn median(values: &mut [f64]) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    values.sort_by(f64::total_cmp);
    let n = values.len();
    Some(if n % 2 == 1 {
        values[n / 2]
    } else {
        (values[n / 2 - 1] + values[n / 2]) / 2.0
    })
}

/// Seconds as hours and minutes (`6 h 16 min`, `42 min`).
pub fn hours_minutes(seconds: f64) -> String {
    let minutes = (seconds / 60.0).round() as u64;
    match (minutes / 60, minutes % 60) {
        (0, m) => format!("{m} min"),
        (h, m) => format!("{h} h {m:02} min"),
    }
}

/// One TFRecord holding an `Event` with `step` and then `wall_time` (CRCs zero: the
/// reader does not check them), for tests that write event files.
#[cfg(test)]
pub fn event_record(wall_time: f64, step: u64) -> Vec<u8> {
    let mut event = vec![0x10]; // field 2 (step), varint: before field 1 on purpose
    let mut s = step;
    loop {
        let b = (s & 0x7f) as u8;
        s >>= 7;
        if s == 0 {
            event.push(b);
            break;
        }
        event.push(b | 0x80);
    }
    event.push(0x09); // field 1, 64-bit
    event.extend(wall_time.to_bits().to_le_bytes());
    let mut bytes = (event.len() as u64).to_le_bytes().to_vec();
    bytes.extend([0; 4]);
    bytes.extend(event);
    bytes.extend([0; 4]);
    bytes
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two starts' files sum their own spans (the gap between them is not counted); a
    /// record cut short is left out; the rate is the median of the nonzero episodes.
    #[test]
    fn wall_time_sums_each_start_and_the_rate_is_the_median() {
        let dir = std::env::temp_dir().join(format!("simoun-cost-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let first: Vec<u8> = [
            event_record(1000.0, 0),
            event_record(1100.0, 1000),
            event_record(1600.0, 5000),
        ]
        .concat();
        std::fs::write(dir.join("events.out.tfevents.1000.host.1"), &first).unwrap();
        let mut second = [event_record(9000.0, 5000), event_record(9300.0, 6000)].concat();
        // A record cut short by a kill: its wall time (a day later) must not count.
        second.extend(&event_record(95_000.0, 7000)[..20]);
        std::fs::write(dir.join("events.out.tfevents.9000.host.2"), &second).unwrap();
        std::fs::write(
            dir.join("train.csv"),
            "env_step,episode,return,updates_per_s,skipped_updates\n\
             1000,0,1.0,0.000,0\n2000,1,2.0,3.000,0\n3000,2,2.0,1.000,0\n4000,3,2.0,2.500,0\n",
        )
        .unwrap();
        let read = |dir: &Path| {
            let train = std::fs::read_to_string(dir.join("train.csv")).ok();
            RunCost::read(dir, train.as_deref())
        };
        let cost = read(&dir).unwrap();
        assert_eq!(cost.wall_s, Some(600.0 + 300.0));
        assert_eq!(cost.updates_per_s, Some(2.5));
        // A cell that is not a number names the file, the line and the column.
        std::fs::write(dir.join("train.csv"), "env_step,updates_per_s\n1000,fast\n").unwrap();
        let err = format!("{:#}", read(&dir).unwrap_err());
        assert!(
            err.contains("train.csv line 2: `updates_per_s` is `fast`"),
            "{err}"
        );
        std::fs::remove_dir_all(&dir).ok();
        // A run never started costs nothing known.
        assert_eq!(read(&dir).unwrap(), RunCost::default());
    }

    /// A collected run's `cost.toml` gives the wall time its event files gave; a bad one
    /// names the file and the field.
    #[test]
    fn a_collected_run_keeps_its_wall_time_in_cost_toml() {
        let base = std::env::temp_dir().join(format!("simoun-cost-toml-{}", std::process::id()));
        let (run, copy) = (base.join("run"), base.join("copy"));
        std::fs::create_dir_all(&run).unwrap();
        std::fs::create_dir_all(&copy).unwrap();
        let events = [event_record(100.0, 0), event_record(4000.25, 9000)].concat();
        std::fs::write(run.join("events.out.tfevents.100.host.1"), events).unwrap();
        let wall = event_wall_time(&run).unwrap().unwrap();
        assert_eq!((wall.seconds, wall.starts), (3900.25, 1));
        std::fs::write(copy.join(COST_FILE), wall.cost_toml()).unwrap();
        let cost = RunCost::read(&copy, None).unwrap();
        assert!((cost.wall_s.unwrap() - 3900.25).abs() < 0.1, "{cost:?}");
        // The event files win where both are there.
        std::fs::write(run.join(COST_FILE), "wall_s = 1\n").unwrap();
        assert_eq!(RunCost::read(&run, None).unwrap().wall_s, Some(3900.25));
        std::fs::write(copy.join(COST_FILE), "wall_s = \"6 h\"\n").unwrap();
        let err = format!("{:#}", RunCost::read(&copy, None).unwrap_err());
        assert!(
            err.contains("cost.toml: `wall_s` is \"6 h\", expected a number"),
            "{err}"
        );
        std::fs::write(copy.join(COST_FILE), "seconds = 5\n").unwrap();
        let err = format!("{:#}", RunCost::read(&copy, None).unwrap_err());
        assert!(err.contains("cost.toml: no `wall_s`"), "{err}");
        std::fs::remove_dir_all(&base).ok();
    }

    #[test]
    fn median_of_odd_and_even_counts() {
        assert_eq!(median(&mut [3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(&mut [4.0, 1.0, 3.0, 2.0]), Some(2.5));
        assert_eq!(median(&mut []), None);
        assert_eq!(hours_minutes(42.0 * 60.0), "42 min");
        assert_eq!(
            hours_minutes(6.0 * 3600.0 + 16.0 * 60.0 + 10.0),
            "6 h 16 min"
        );
    }
}
