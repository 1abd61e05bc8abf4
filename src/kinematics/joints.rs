//! Joint logs recorded during deposition (section 6.2.1: ROS with KUKA RSI), synchronised
//! with the frames.
//!
//! Two layouts, told apart by the header:
//! - plain: `time_s,j1,j2,j3,j4,j5,j6` (any joint column names), in the unit the config or
//!   `--joint-unit` declares — never guessed;
//! - `rostopic echo -p /joint_states`: `%time` in nanoseconds, `field.name0..`,
//!   `field.position0..` in radians; joints picked by name when `[joints] names` is given.
//!
//! Log times are taken from the first sample (`time_zero = "first_sample"`, the default) or as
//! written (`"absolute"`); a frame at time `t` reads the log at `t + clock_offset_s`. Joints
//! are interpolated linearly between the two samples around that time. A frame outside the
//! log, in a gap longer than `max_gap_s`, or next to a NaN, unreadable or time-reversed sample
//! gets a [`JointReason`] instead of a guess.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::base::check::{self, Invalid};
use crate::kinematics::JointLogError;

/// Unit of the joint angles in a plain log.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum JointUnit {
    /// Degrees.
    Deg,
    /// Radians.
    Rad,
}

/// Where log time zero is.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TimeZero {
    /// Log times count from the log's first sample.
    #[default]
    FirstSample,
    /// Log times as written (the frames' clock, give or take `clock_offset_s`).
    Absolute,
}

/// The `[joints]` table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct JointParams {
    /// Unit of a plain log (`rostopic` logs are radians).
    pub unit: Option<JointUnit>,
    /// Joint names to pick, in chain order; empty: the first joints in log order.
    pub names: Vec<String>,
    /// A frame at time `t` s reads the log at `t + clock_offset_s`.
    pub clock_offset_s: f64,
    /// Longest interval between samples to interpolate across, s.
    pub max_gap_s: f64,
    /// Where log time zero is.
    pub time_zero: TimeZero,
}

impl JointParams {
    /// Range checks that the types cannot express; keys within the table.
    ///
    /// # Errors
    /// [`Invalid`] naming the first bad key.
    pub fn validate(&self) -> Result<(), Invalid> {
        check::finite("clock_offset_s", &[self.clock_offset_s], self.clock_offset_s)?;
        check::positive("max_gap_s", self.max_gap_s)?;
        Ok(())
    }
}

impl Default for JointParams {
    fn default() -> Self {
        JointParams {
            unit: None,
            names: Vec::new(),
            clock_offset_s: 0.0,
            max_gap_s: 0.1,
            time_zero: TimeZero::FirstSample,
        }
    }
}

/// Which layout a log has.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointLayout {
    /// `time_s,j1,…`.
    Plain,
    /// `rostopic echo -p` of `sensor_msgs/JointState`.
    Rostopic,
    /// `sensor_msgs/JointState` messages of a bag topic, decoded by the caller
    /// ([`JointLog::from_samples`]).
    Topic,
}

/// One decoded joint sample, for [`JointLog::from_samples`].
#[derive(Clone, Debug, PartialEq)]
pub enum JointSample {
    /// A time and every joint, finite.
    Good {
        /// Time, s, on the frames' clock.
        time_s: f64,
        /// Joints, rad, in chain order.
        q_rad: Vec<f64>,
    },
    /// A sample holding a NaN or infinite joint.
    Nan {
        /// Its time, s.
        time_s: f64,
    },
    /// A message that could not be read (too few positions, undecodable).
    Bad {
        /// 0-based message index (reported 1-based, as `joints_bad_row: row N`).
        index: usize,
        /// Its time, s, when known.
        time_s: Option<f64>,
    },
}

/// Why a frame has no joints.
#[derive(Clone, Debug, PartialEq)]
pub enum JointReason {
    /// The frame's time is before the first or after the last sample.
    OutsideLog,
    /// The samples around the frame are further apart than `max_gap_s`.
    Gap {
        /// Interval between the two samples, s.
        gap_s: f64,
    },
    /// A sample next to the frame holds a NaN or empty joint.
    Nan,
    /// A sample next to the frame could not be read (its row number).
    BadRow {
        /// 1-based data row.
        row: usize,
    },
    /// The log's time runs backwards around the frame.
    NonMonotonic,
}

impl JointReason {
    /// The code in `placement.csv`'s `reason` column.
    pub fn code(&self) -> String {
        match self {
            JointReason::OutsideLog => "joints_outside_log".into(),
            JointReason::Gap { gap_s } => format!("joints_gap: {gap_s:.3} s"),
            JointReason::Nan => "joints_nan".into(),
            JointReason::BadRow { row } => format!("joints_bad_row: row {row}"),
            JointReason::NonMonotonic => "joints_non_monotonic".into(),
        }
    }

    /// The reason whose [`JointReason::code`] is `text`; `None` for other text.
    pub fn from_code(text: &str) -> Option<JointReason> {
        let reason = match text.split_once(": ") {
            None => match text {
                "joints_outside_log" => JointReason::OutsideLog,
                "joints_nan" => JointReason::Nan,
                "joints_non_monotonic" => JointReason::NonMonotonic,
                _ => return None,
            },
            Some(("joints_gap", d)) => JointReason::Gap { gap_s: d.strip_suffix(" s")?.parse().ok()? },
            Some(("joints_bad_row", d)) => JointReason::BadRow { row: d.strip_prefix("row ")?.parse().ok()? },
            Some(_) => return None,
        };
        Some(reason)
    }
}

/// A span of log time that no frame may be interpolated in.
#[derive(Clone, Debug, PartialEq)]
struct BadSpan {
    from_s: f64,
    to_s: f64,
    reason: JointReason,
}

/// A parsed log: strictly increasing sample times (s, log clock) and angles in radians.
#[derive(Clone, Debug, PartialEq)]
pub struct JointLog {
    /// The layout read.
    pub layout: JointLayout,
    /// Names of the joints picked, in chain order.
    pub names: Vec<String>,
    times_s: Vec<f64>,
    q_rad: Vec<f64>,
    dof: usize,
    bad: Vec<BadSpan>,
    params: JointParams,
    duplicates: usize,
}

/// Largest joint angle a log may give, degrees (ten turns): beyond it a value is a corrupt
/// cell, not a pose.
pub const MAX_JOINT_DEG: f64 = 3600.0;

/// Largest time a joint log's row may give, s (about 30 000 years: seconds since the epoch
/// fit, with room): a row beyond it is unreadable (`joints_bad_row`), as one whose time is no
/// number.
pub const MAX_LOG_TIME_S: f64 = 1e12;

/// One row as read: its time and joints, or why it is bad.
enum RawSample {
    Good(f64, Vec<f64>),
    Nan(Option<f64>),
    Bad(usize, Option<f64>),
}

impl JointLog {
    /// Reads the log at `path` for a robot of `dof` joints.
    ///
    /// # Errors
    /// [`JointLogError`]: unreadable file, unknown layout or names, fewer joints than `dof`,
    /// a plain log without a unit, or no usable sample.
    pub fn read(path: &Path, params: &JointParams, dof: usize) -> Result<JointLog, JointLogError> {
        let file =
            std::fs::File::open(path).map_err(|source| JointLogError::Read { path: path.to_path_buf(), source })?;
        Self::from_reader(std::io::BufReader::new(file), path, params, dof)
    }

    /// [`JointLog::read`] from any reader; `path` only names the source in errors.
    ///
    /// # Errors
    /// As [`JointLog::read`].
    pub fn from_reader(
        reader: impl std::io::Read,
        path: &Path,
        params: &JointParams,
        dof: usize,
    ) -> Result<JointLog, JointLogError> {
        let mut rdr = csv::ReaderBuilder::new().flexible(true).trim(csv::Trim::All).from_reader(reader);
        let header: Vec<String> =
            rdr.headers().map_err(|e| parse_error(path, "header", e.to_string()))?.iter().map(str::to_string).collect();
        let layout = detect_layout(&header, path)?;
        let parsed = match layout {
            JointLayout::Plain => Self::read_plain(&mut rdr, &header, path, params, dof)?,
            // A header never says `Topic`: that layout is built by `from_samples` alone.
            JointLayout::Rostopic | JointLayout::Topic => Self::read_rostopic(&mut rdr, &header, path, params, dof)?,
        };
        Self::assemble(layout, parsed.names, parsed.raw, parsed.scale, dof, params, path)
    }

    /// A log of samples decoded elsewhere (a bag's joint topic), in recording order, their
    /// times already on the frames' clock: `params.time_zero` does not apply (the times are
    /// taken as written), `clock_offset_s` and `max_gap_s` do. NaN samples, unreadable ones
    /// and time running backwards become [`JointReason`]s as in a CSV log.
    ///
    /// # Errors
    /// [`JointLogError::Empty`] when no sample is good; `source` names the log.
    pub fn from_samples(
        names: Vec<String>,
        samples: Vec<JointSample>,
        dof: usize,
        params: &JointParams,
        source: &Path,
    ) -> Result<JointLog, JointLogError> {
        let raw = samples
            .into_iter()
            .map(|s| match s {
                JointSample::Good { time_s, q_rad } if q_rad.len() == dof && time_s.is_finite() => {
                    RawSample::Good(time_s, q_rad)
                }
                JointSample::Good { time_s, .. } | JointSample::Nan { time_s } => {
                    RawSample::Nan(Some(time_s).filter(|t| t.is_finite()))
                }
                JointSample::Bad { index, time_s } => RawSample::Bad(index + 1, time_s.filter(|t| t.is_finite())),
            })
            .collect();
        let params = JointParams { time_zero: TimeZero::Absolute, ..params.clone() };
        Self::assemble(JointLayout::Topic, names, raw, 1.0, dof, &params, source)
    }

    /// The rows of a plain `time_s,j1,…` log: the joints picked by name or in order, in the
    /// declared unit.
    fn read_plain<R: std::io::Read>(
        rdr: &mut csv::Reader<R>,
        header: &[String],
        path: &Path,
        params: &JointParams,
        dof: usize,
    ) -> Result<Parsed, JointLogError> {
        let unit = params.unit.ok_or_else(|| JointLogError::UnitMissing { path: path.to_path_buf() })?;
        let time_col = header.iter().position(|h| h == "time_s").unwrap_or(0);
        let candidates: Vec<(usize, &String)> = header.iter().enumerate().filter(|(i, _)| *i != time_col).collect();
        let picked: Vec<(usize, String)> = if params.names.is_empty() {
            if candidates.len() > dof {
                let columns: Vec<&str> = candidates.iter().map(|(_, n)| n.as_str()).collect();
                return Err(parse_error(
                    path,
                    "header",
                    format!(
                        "{} columns besides time_s ({}) for a robot of {dof} joints: say which are the joints \
                         with [joints] names = [..] (by the header's names)",
                        columns.len(),
                        columns.join(", ")
                    ),
                ));
            }
            candidates.iter().take(dof).map(|(i, n)| (*i, (*n).clone())).collect()
        } else {
            let missing: Vec<String> = params.names.iter().filter(|n| !header.contains(n)).cloned().collect();
            if !missing.is_empty() {
                return Err(JointLogError::UnknownNames {
                    path: path.to_path_buf(),
                    missing,
                    present: candidates.iter().map(|(_, n)| (*n).clone()).collect(),
                });
            }
            params.names.iter().map(|n| (header.iter().position(|h| h == n).unwrap_or(0), n.clone())).collect()
        };
        if picked.len() < dof {
            return Err(JointLogError::TooFewJoints { path: path.to_path_buf(), found: picked.len(), needed: dof });
        }
        let scale = match unit {
            JointUnit::Deg => std::f64::consts::PI / 180.0,
            JointUnit::Rad => 1.0,
        };
        let cols: Vec<usize> = picked.iter().map(|(i, _)| *i).collect();
        let mut raw = Vec::new();
        for (k, rec) in rdr.records().enumerate() {
            let row = k + 1;
            let Ok(rec) = rec else {
                raw.push(RawSample::Bad(row, None));
                continue;
            };
            let t = rec.get(time_col).and_then(|v| v.parse::<f64>().ok());
            raw.push(sample(row, t, cols.iter().map(|&c| rec.get(c))));
        }
        Ok(Parsed { scale, names: picked.into_iter().map(|(_, n)| n).collect(), raw })
    }

    /// The rows of a `rostopic echo -p /joint_states` log: radians, nanosecond stamps, the
    /// joints picked by name (`field.nameK`) or in order (`field.positionK`).
    fn read_rostopic<R: std::io::Read>(
        rdr: &mut csv::Reader<R>,
        header: &[String],
        path: &Path,
        params: &JointParams,
        dof: usize,
    ) -> Result<Parsed, JointLogError> {
        if params.unit == Some(JointUnit::Deg) {
            return Err(parse_error(
                path,
                "header",
                "a `rostopic echo -p` log holds radians (sensor_msgs/JointState), but the unit is set to deg".into(),
            ));
        }
        let col = |prefix: &str| -> Vec<usize> {
            (0..).map_while(|k| header.iter().position(|h| *h == format!("{prefix}{k}"))).collect()
        };
        let (name_cols, pos_cols) = (col("field.name"), col("field.position"));
        if pos_cols.len() < dof {
            return Err(JointLogError::TooFewJoints { path: path.to_path_buf(), found: pos_cols.len(), needed: dof });
        }
        let mut records = rdr.records().enumerate().peekable();
        // Names from the first row; every row is read by name when names are configured.
        let first_names: Vec<String> = match records.peek() {
            Some((_, Ok(rec))) => name_cols.iter().map(|&c| rec.get(c).unwrap_or_default().to_string()).collect(),
            _ => Vec::new(),
        };
        let names: Vec<String> = if params.names.is_empty() {
            if first_names.len() >= dof {
                first_names[..dof].to_vec()
            } else {
                (0..dof).map(|k| format!("position{k}")).collect()
            }
        } else {
            let missing: Vec<String> = params.names.iter().filter(|n| !first_names.contains(n)).cloned().collect();
            if !missing.is_empty() {
                return Err(JointLogError::UnknownNames { path: path.to_path_buf(), missing, present: first_names });
            }
            if params.names.len() < dof {
                return Err(JointLogError::TooFewJoints {
                    path: path.to_path_buf(),
                    found: params.names.len(),
                    needed: dof,
                });
            }
            params.names.clone()
        };
        let mut raw = Vec::new();
        let mut t_first_ns: Option<i128> = None;
        for (k, rec) in records {
            let row = k + 1;
            let Ok(rec) = rec else {
                raw.push(RawSample::Bad(row, None));
                continue;
            };
            // Nanoseconds as an integer, relative to the first row, so f64 keeps them exact.
            let t = rec.get(0).and_then(|v| v.parse::<i128>().ok()).map(|ns| {
                let first = *t_first_ns.get_or_insert(ns);
                (ns - first) as f64 * 1e-9
            });
            let cols: Vec<Option<usize>> = if params.names.is_empty() {
                pos_cols.iter().take(dof).map(|&c| Some(c)).collect()
            } else {
                names
                    .iter()
                    // A name without its position column (more names than positions) is
                    // a joint this row does not give.
                    .map(|n| {
                        name_cols
                            .iter()
                            .position(|&c| rec.get(c) == Some(n.as_str()))
                            .and_then(|k| pos_cols.get(k).copied())
                    })
                    .collect()
            };
            if cols.iter().any(Option::is_none) {
                raw.push(RawSample::Bad(row, t));
                continue;
            }
            raw.push(sample(row, t, cols.iter().map(|c| c.and_then(|c| rec.get(c)))));
        }
        Ok(Parsed { scale: 1.0, names, raw })
    }

    fn assemble(
        layout: JointLayout,
        names: Vec<String>,
        raw: Vec<RawSample>,
        scale: f64,
        dof: usize,
        params: &JointParams,
        path: &Path,
    ) -> Result<JointLog, JointLogError> {
        let origin = match params.time_zero {
            TimeZero::FirstSample => raw
                .iter()
                .find_map(|r| match r {
                    RawSample::Good(t, _) => Some(*t),
                    RawSample::Nan(t) | RawSample::Bad(_, t) => *t,
                })
                .unwrap_or(0.0),
            TimeZero::Absolute => 0.0,
        };
        let mut times_s = Vec::with_capacity(raw.len());
        let mut q_rad = Vec::with_capacity(raw.len() * dof);
        let mut duplicates = 0;
        // Bad samples, resolved to spans once the good neighbours are known: (reason, its time,
        // index of the next good sample at the time it was met).
        let mut pending: Vec<(JointReason, Option<f64>, usize)> = Vec::new();
        let mut bad = Vec::new();
        for r in raw {
            match r {
                RawSample::Good(t, q) => {
                    let t = t - origin;
                    let limit = MAX_JOINT_DEG.to_radians();
                    if let Some((k, v)) = q.iter().enumerate().find(|(_, v)| !check::within(**v * scale, limit)) {
                        return Err(parse_error(
                            path,
                            &format!("sample at {t} s"),
                            format!(
                                "joint {} = {v} is outside ±{MAX_JOINT_DEG}° (the log's unit: {} per unit)",
                                names.get(k).map_or("?", String::as_str),
                                if scale == 1.0 { "rad" } else { "deg" }
                            ),
                        ));
                    }
                    // A sample written twice (same time, same joints) is one sample.
                    let previous = q_rad.len().checked_sub(dof).map(|s| &q_rad[s..]);
                    if times_s.last() == Some(&t)
                        && previous.is_some_and(|p: &[f64]| p.iter().zip(&q).all(|(a, b)| *a == b * scale))
                    {
                        duplicates += 1;
                        continue;
                    }
                    if let Some(&last) = times_s.last() {
                        if t <= last {
                            bad.push(BadSpan { from_s: t, to_s: last, reason: JointReason::NonMonotonic });
                            continue;
                        }
                    }
                    times_s.push(t);
                    q_rad.extend(q.iter().map(|v| v * scale));
                }
                RawSample::Nan(t) => pending.push((JointReason::Nan, t.map(|t| t - origin), times_s.len())),
                RawSample::Bad(row, t) => {
                    pending.push((JointReason::BadRow { row }, t.map(|t| t - origin), times_s.len()))
                }
            }
        }
        if times_s.is_empty() {
            return Err(JointLogError::Empty { path: path.to_path_buf() });
        }
        for (reason, t, next) in pending {
            // Between the good samples on either side of the bad one (its own time, when
            // known, widens the span if the log is out of order there).
            let from = if next == 0 { f64::NEG_INFINITY } else { times_s[next - 1] };
            let to = times_s.get(next).copied().unwrap_or(f64::INFINITY);
            let (from, to) = match t {
                Some(t) => (from.min(t), to.max(t)),
                None => (from, to),
            };
            bad.push(BadSpan { from_s: from, to_s: to, reason });
        }
        Ok(JointLog { layout, names, times_s, q_rad, dof, bad, params: params.clone(), duplicates })
    }

    /// Samples dropped because they repeat the one before exactly (same time, same joints).
    pub fn duplicates(&self) -> usize {
        self.duplicates
    }

    /// The span of frame time the log covers, s: its first and last good sample.
    pub fn frame_time_span_s(&self) -> (f64, f64) {
        let first = self.times_s.first().copied().unwrap_or(0.0);
        let last = self.times_s.last().copied().unwrap_or(0.0);
        (self.frame_time(first), self.frame_time(last))
    }

    /// What to tell the user about a log against the frames' times `first_s..last_s`: its
    /// duplicates dropped, its coverage of the recording, and a time column that looks like
    /// milliseconds (a log span about a thousand times the recording's).
    pub fn warnings(&self, first_s: f64, last_s: f64, frames_outside: usize) -> Vec<String> {
        let mut out = Vec::new();
        if self.duplicates > 0 {
            out.push(format!("{} sample(s) written twice (same time, same joints) dropped", self.duplicates));
        }
        let (a, b) = self.frame_time_span_s();
        let (log_span, rec_span) = (b - a, last_s - first_s);
        if rec_span > 0.0 && (300.0..=3000.0).contains(&(log_span / rec_span)) {
            out.push(format!(
                "time_s looks like milliseconds: the log spans {log_span:.3} s for a recording of {rec_span:.3} s; \
                 write seconds"
            ));
        }
        if frames_outside > 0 {
            let covered = (b.min(last_s) - a.max(first_s)).max(0.0);
            let share = if rec_span > 0.0 { 100.0 * covered / rec_span } else { 0.0 };
            out.push(format!(
                "the log covers {a:.3}–{b:.3} s of the recording's {first_s:.3}–{last_s:.3} s ({share:.0} %): \
                 {frames_outside} frame(s) joints_outside_log"
            ));
        }
        out
    }

    /// Joints per sample.
    pub fn dof(&self) -> usize {
        self.dof
    }

    /// Good samples as `(log time s, joints rad)`.
    pub fn samples(&self) -> impl Iterator<Item = (f64, &[f64])> + '_ {
        self.times_s.iter().copied().zip(self.q_rad.chunks_exact(self.dof))
    }

    /// Log time of frame time `frame_time_s`.
    pub fn log_time(&self, frame_time_s: f64) -> f64 {
        frame_time_s + self.params.clock_offset_s
    }

    /// Frame time of log time `log_time_s`.
    pub fn frame_time(&self, log_time_s: f64) -> f64 {
        log_time_s - self.params.clock_offset_s
    }

    /// Joints (rad) at frame time `frame_time_s`, linearly interpolated.
    ///
    /// # Errors
    /// A [`JointReason`] when the log cannot say.
    pub fn at(&self, frame_time_s: f64) -> Result<Vec<f64>, JointReason> {
        let t = self.log_time(frame_time_s);
        let (first, last) = (self.times_s[0], self.times_s[self.times_s.len() - 1]);
        if !t.is_finite() || t < first || t > last {
            return Err(JointReason::OutsideLog);
        }
        if let Some(b) = self.bad.iter().find(|b| t >= b.from_s && t <= b.to_s) {
            return Err(b.reason.clone());
        }
        let i = self.times_s.partition_point(|&s| s <= t).saturating_sub(1).min(self.times_s.len().saturating_sub(2));
        if self.times_s.len() == 1 {
            return Ok(self.q_rad.clone());
        }
        let (t0, t1) = (self.times_s[i], self.times_s[i + 1]);
        if t1 - t0 > self.params.max_gap_s {
            return Err(JointReason::Gap { gap_s: t1 - t0 });
        }
        let a = (t - t0) / (t1 - t0);
        let (q0, q1) =
            (&self.q_rad[i * self.dof..(i + 1) * self.dof], &self.q_rad[(i + 1) * self.dof..(i + 2) * self.dof]);
        Ok(q0.iter().zip(q1).map(|(x, y)| x + (y - x) * a).collect())
    }
}

/// A log's rows as read, before they become samples: the factor to radians, the joints'
/// names, and each row.
struct Parsed {
    scale: f64,
    names: Vec<String>,
    raw: Vec<RawSample>,
}

/// A header or row that does not parse, at `place` (`header`, `row N`).
fn parse_error(path: &Path, place: &str, message: String) -> JointLogError {
    JointLogError::Parse { path: path.to_path_buf(), place: place.to_string(), message }
}

/// The layout a header says: `%time` first for `rostopic echo -p`, a `time_s` column for a
/// plain log.
fn detect_layout(header: &[String], path: &Path) -> Result<JointLayout, JointLogError> {
    if header.first().map(String::as_str) == Some("%time") {
        Ok(JointLayout::Rostopic)
    } else if header.iter().any(|h| h == "time_s") {
        Ok(JointLayout::Plain)
    } else {
        Err(parse_error(
            path,
            "header",
            format!("neither a plain log (a `time_s` column) nor `rostopic echo -p` (`%time` first): {header:?}"),
        ))
    }
}

/// A row's sample from its time and joint cells.
fn sample<'a>(row: usize, t: Option<f64>, cells: impl Iterator<Item = Option<&'a str>>) -> RawSample {
    // A time beyond the bound is a corrupt cell, as one that is no number: the log's times are
    // taken from one another, which must stay finite.
    let t = t.filter(|t| check::within(*t, MAX_LOG_TIME_S));
    let mut q = Vec::new();
    let mut nan = false;
    for c in cells {
        match c {
            None => return RawSample::Bad(row, t),
            Some("") => nan = true,
            Some(s) => match s.parse::<f64>() {
                Ok(v) if v.is_finite() => q.push(v),
                Ok(_) => nan = true,
                Err(_) => return RawSample::Bad(row, t),
            },
        }
    }
    match t {
        Some(t) if t.is_finite() && !nan => RawSample::Good(t, q),
        Some(t) if t.is_finite() => RawSample::Nan(Some(t)),
        _ if nan => RawSample::Nan(None),
        _ => RawSample::Bad(row, None),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plain(text: &str, params: &JointParams) -> Result<JointLog, JointLogError> {
        JointLog::from_reader(text.as_bytes(), Path::new("j.csv"), params, 6)
    }

    fn deg() -> JointParams {
        JointParams { unit: Some(JointUnit::Deg), ..JointParams::default() }
    }

    #[test]
    fn plain_layout_interpolates_in_radians() {
        let log = plain("time_s,j1,j2,j3,j4,j5,j6\n10.0,0,0,0,0,0,0\n10.1,10,20,30,40,50,60\n", &deg()).unwrap();
        assert_eq!(log.layout, JointLayout::Plain);
        let q = log.at(0.05).unwrap();
        assert!((q[1] - 10f64.to_radians()).abs() < 1e-12, "{q:?}");
        assert_eq!(log.at(0.2), Err(JointReason::OutsideLog));
        assert_eq!(log.at(-0.01), Err(JointReason::OutsideLog));
    }

    #[test]
    fn a_time_beyond_the_bound_is_a_bad_row_not_an_infinite_sample() {
        // The first row's time would be the origin, the second's minus it infinite.
        let text = "time_s,j1,j2,j3,j4,j5,j6\n1e308,,0,0,0,0,0\n-1e308,0,0,0,0,0,0\n\
                    0.0,0,0,0,0,0,0\n0.1,10,10,10,10,10,10\n";
        let log = plain(text, &deg()).unwrap();
        let times: Vec<f64> = log.samples().map(|(t, _)| t).collect();
        assert_eq!(times, [0.0, 0.1]);
        let q = log.at(0.05).unwrap();
        assert!(q.iter().all(|v| (v - 5f64.to_radians()).abs() < 1e-12), "{q:?}");
        let log =
            plain("time_s,j1,j2,j3,j4,j5,j6\n0,0,0,0,0,0,0\n2e12,0,0,0,0,0,0\n0.1,0,0,0,0,0,0\n", &deg()).unwrap();
        assert_eq!(log.at(0.05), Err(JointReason::BadRow { row: 2 }));
    }

    #[test]
    fn the_unit_is_never_guessed() {
        let e = plain("time_s,j1,j2,j3,j4,j5,j6\n0,0,0,0,0,0,0\n", &JointParams::default()).unwrap_err();
        assert!(matches!(e, JointLogError::UnitMissing { .. }), "{e}");
    }

    #[test]
    fn gaps_nans_bad_rows_and_reversed_time_are_reasons() {
        let text = "time_s,j1,j2,j3,j4,j5,j6\n\
                    0.00,0,0,0,0,0,0\n0.01,1,1,1,1,1,1\n0.02,nan,1,1,1,1,1\n0.03,1,1,1,1,1,1\n\
                    0.04,x,1,1,1,1,1\n0.05,1,1,1,1,1,1\n0.50,1,1,1,1,1,1\n0.45,1,1,1,1,1,1\n0.60,1,1,1,1,1,1\n";
        let log = plain(text, &deg()).unwrap();
        assert!(log.at(0.005).is_ok());
        assert_eq!(log.at(0.025), Err(JointReason::Nan));
        assert_eq!(log.at(0.045), Err(JointReason::BadRow { row: 5 }));
        assert!(matches!(log.at(0.3), Err(JointReason::Gap { gap_s }) if (gap_s - 0.45).abs() < 1e-9));
        assert_eq!(log.at(0.47), Err(JointReason::NonMonotonic));
        assert!(log.at(0.55).is_ok());
    }

    #[test]
    fn names_pick_columns_and_unknown_names_are_errors() {
        let text = "time_s,a6,a5,a4,a3,a2,a1\n0,6,5,4,3,2,1\n0.05,6,5,4,3,2,1\n";
        let names: Vec<String> = ["a1", "a2", "a3", "a4", "a5", "a6"].iter().map(|s| s.to_string()).collect();
        let log = plain(text, &JointParams { names: names.clone(), ..deg() }).unwrap();
        let q = log.at(0.02).unwrap();
        assert!((q[0] - 1f64.to_radians()).abs() < 1e-12 && (q[5] - 6f64.to_radians()).abs() < 1e-12);
        let mut bad = names;
        bad[2] = "joint_a3".into();
        let e = plain(text, &JointParams { names: bad, ..deg() }).unwrap_err().to_string();
        assert!(e.contains("joint_a3") && e.contains("j.csv"), "{e}");
        let e = plain("time_s,j1,j2,j3,j4,j5\n0,1,2,3,4,5\n", &deg()).unwrap_err().to_string();
        assert!(e.contains("5 joints, the robot has 6"), "{e}");
        let e = plain("t,j1\n0,1\n", &deg()).unwrap_err().to_string();
        assert!(e.contains("header"), "{e}");
    }

    #[test]
    fn rostopic_layout_by_name_and_in_order() {
        let text = "%time,field.header.seq,field.header.stamp,field.header.frame_id,field.name0,field.name1,field.name2,field.name3,field.name4,field.name5,field.position0,field.position1,field.position2,field.position3,field.position4,field.position5\n\
            1700000000000000000,1,1700000000000000000,,joint_a2,joint_a1,joint_a3,joint_a4,joint_a5,joint_a6,0.2,0.1,0.3,0.4,0.5,0.6\n\
            1700000000004000000,2,1700000000004000000,,joint_a2,joint_a1,joint_a3,joint_a4,joint_a5,joint_a6,0.2,0.1,0.3,0.4,0.5,0.6\n";
        let r = |p: &JointParams| JointLog::from_reader(text.as_bytes(), Path::new("js.csv"), p, 6);
        let log = r(&JointParams::default()).unwrap();
        assert_eq!(log.layout, JointLayout::Rostopic);
        assert_eq!(log.at(0.004).unwrap()[0], 0.2);
        let names: Vec<String> = (1..=6).map(|k| format!("joint_a{k}")).collect();
        let log = r(&JointParams { names, ..JointParams::default() }).unwrap();
        assert_eq!(log.at(0.002).unwrap()[..2], [0.1, 0.2]);
        let e = r(&JointParams { names: vec!["a1".into(); 6], ..JointParams::default() }).unwrap_err().to_string();
        assert!(e.contains("a1") && e.contains("joint_a2"), "{e}");
        assert!(r(&deg()).is_err(), "a rostopic log is radians");
    }

    #[test]
    fn a_named_joint_beyond_the_position_columns_is_a_bad_row_not_a_panic() {
        // Found by fuzzing (joints_plain): seven names, six positions, the seventh name asked
        // for. Its rows are bad rows (the joint is not in them), the log has no good sample.
        let text = "%time,field.name0,field.name1,field.name2,field.name3,field.name4,field.name5,field.name6,field.position0,field.position1,field.position2,field.position3,field.position4,field.position5\n\
            1700000000000000000,a,b,c,d,e,f,g,0.1,0.2,0.3,0.4,0.5,0.6\n\
            1700000000004000000,a,b,c,d,e,f,g,0.1,0.2,0.3,0.4,0.5,0.6\n";
        let names: Vec<String> = ["a", "b", "c", "d", "e", "g"].iter().map(|n| n.to_string()).collect();
        let params = JointParams { names, ..JointParams::default() };
        let result = JointLog::from_reader(text.as_bytes(), Path::new("js.csv"), &params, 6);
        match result {
            Ok(log) => assert!(log.at(0.002).is_err()),
            Err(e) => assert!(e.to_string().contains("js.csv"), "{e}"),
        }
    }
}
