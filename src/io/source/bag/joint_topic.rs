//! `sensor_msgs/JointState` messages to joint samples in chain order.
//!
//! Where a message names its joints, each of the robot's joints (the chain's names, or
//! `[joints] names` when the config gives them) is found among them, case-insensitively:
//! first the same name, then the same name without a `joint` prefix and separators
//! (`joint_a1` ≡ `a1`), then the same trailing number (`joint_1` ≡ `a1`); each match must be
//! unique. A message that does not carry all of the robot's joints is another publisher's
//! (a gripper, a positioner) and is skipped. A message without names is read in message
//! order: its first positions are the chain's joints.

use std::path::Path;

use super::messages::JointState;
use crate::kinematics::joints::{JointLog, JointParams, JointSample};
use crate::kinematics::JointLogError;

/// Joints that cannot be found in a message's names.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct NameMismatch {
    /// The robot's joints not found.
    pub missing: Vec<String>,
    /// The message's names.
    pub present: Vec<String>,
}

/// Each robot joint's index among a message's names, or what is missing.
type Mapping = Result<Vec<usize>, NameMismatch>;

/// A matching rule: the text a name is compared by, `None` when the rule does not apply.
type Rule = dyn Fn(&str) -> Option<String>;

/// Collects samples from messages.
#[derive(Debug)]
pub struct JointMatcher {
    targets: Vec<String>,
    dof: usize,
    /// The last name list seen and its mapping (messages of one publisher repeat it).
    cache: Option<(Vec<String>, Mapping)>,
    /// The first mismatch, reported when no message matches.
    first_mismatch: Option<NameMismatch>,
    /// Names of the joints picked (the first matching message's), in chain order.
    names: Option<Vec<String>>,
    samples: Vec<JointSample>,
}

impl JointMatcher {
    /// A matcher for a robot with `chain_joints`, or the config's `params.names`.
    pub fn new(params: &JointParams, chain_joints: &[&str]) -> JointMatcher {
        let targets: Vec<String> = if params.names.is_empty() {
            chain_joints.iter().map(|s| s.to_string()).collect()
        } else {
            params.names.clone()
        };
        JointMatcher {
            targets,
            dof: chain_joints.len(),
            cache: None,
            first_mismatch: None,
            names: None,
            samples: Vec::new(),
        }
    }

    /// One decoded message at `t_s` (the frames' clock). A message without the robot's
    /// joints is skipped, its names kept for [`JointMatcher::into_log`]'s error.
    pub fn push(&mut self, index: usize, t_s: f64, js: &JointState<'_>) {
        let cols: Vec<usize> = if js.name.is_empty() {
            (0..self.dof).collect()
        } else {
            let names: Vec<String> = js.name.iter().map(|s| s.to_string()).collect();
            let fresh = !matches!(&self.cache, Some((n, _)) if *n == names);
            if fresh {
                let mapping = match_names(&self.targets[..self.dof.min(self.targets.len())], &names, self.dof);
                self.cache = Some((names, mapping));
            }
            match self.cache.as_ref().map(|(_, m)| m) {
                Some(Ok(cols)) => {
                    if self.names.is_none() {
                        self.names = Some(cols.iter().map(|&c| js.name[c].to_string()).collect());
                    }
                    cols.clone()
                }
                Some(Err(e)) => {
                    self.first_mismatch.get_or_insert_with(|| e.clone());
                    return;
                }
                None => return,
            }
        };
        let q: Option<Vec<f64>> = cols.iter().map(|&c| js.position.get(c).copied()).collect();
        self.samples.push(match q {
            None => JointSample::Bad { index, time_s: Some(t_s) },
            Some(q) if q.iter().all(|v| v.is_finite()) && t_s.is_finite() => {
                JointSample::Good { time_s: t_s, q_rad: q }
            }
            Some(_) => JointSample::Nan { time_s: t_s },
        });
    }

    /// A message that does not decode.
    pub fn push_bad(&mut self, index: usize, t_s: Option<f64>) {
        self.samples.push(JointSample::Bad { index, time_s: t_s });
    }

    /// The joint log of the samples; the times are already on the frames' clock.
    ///
    /// # Errors
    /// [`JointLogError`] when no message carried the robot's joints (the names are listed),
    /// or no sample is usable.
    pub fn into_log(self, label: &Path, params: &JointParams) -> Result<JointLog, JointLogError> {
        if self.targets.len() < self.dof {
            return Err(JointLogError::TooFewJoints {
                path: label.to_path_buf(),
                found: self.targets.len(),
                needed: self.dof,
            });
        }
        if self.samples.is_empty() {
            if let Some(m) = self.first_mismatch {
                return Err(JointLogError::UnknownNames {
                    path: label.to_path_buf(),
                    missing: m.missing,
                    present: m.present,
                });
            }
        }
        let names = self.names.unwrap_or_else(|| (0..self.dof).map(|k| format!("position{k}")).collect());
        JointLog::from_samples(names, self.samples, self.dof, params, label)
    }
}

/// For each target, the index of its name in `names`.
fn match_names(targets: &[String], names: &[String], dof: usize) -> Mapping {
    let mut cols = Vec::with_capacity(targets.len());
    let mut missing = Vec::new();
    for t in targets {
        match find(t, names) {
            Some(c) if !cols.contains(&c) => cols.push(c),
            _ => missing.push(t.clone()),
        }
    }
    if missing.is_empty() && cols.len() == dof {
        Ok(cols)
    } else {
        Err(NameMismatch { missing, present: names.to_vec() })
    }
}

/// The one name that matches `target` at the first rule that matches any.
fn find(target: &str, names: &[String]) -> Option<usize> {
    let rules: [&Rule; 3] =
        [&|s| Some(s.to_lowercase()), &|s| Some(key(s)), &|s| trailing_number(s).map(|n| n.to_string())];
    for rule in rules {
        let Some(want) = rule(target) else { continue };
        let hits: Vec<usize> =
            (0..names.len()).filter(|&i| rule(&names[i]).as_deref() == Some(want.as_str())).collect();
        match hits.as_slice() {
            [one] => return Some(*one),
            [] => {}
            _ => return None,
        }
    }
    None
}

/// Lower case, letters and digits only, without a leading `joint`: `Joint_A1` → `a1`.
fn key(s: &str) -> String {
    let k: String = s.chars().filter(char::is_ascii_alphanumeric).collect::<String>().to_ascii_lowercase();
    match k.strip_prefix("joint") {
        Some(rest) if !rest.is_empty() => rest.to_string(),
        _ => k,
    }
}

/// The number a name ends with: `joint_a12` → 12.
fn trailing_number(s: &str) -> Option<u64> {
    let digits: String =
        s.chars().rev().take_while(char::is_ascii_digit).collect::<Vec<_>>().into_iter().rev().collect();
    digits.parse().ok()
}

#[cfg(test)]
mod tests {
    use super::super::messages::Header;
    use super::*;
    use crate::kinematics::joints::JointReason;

    fn names(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn names_match_by_name_prefix_or_number() {
        let chain = names(&["a1", "a2", "a3"]);
        assert_eq!(match_names(&chain, &names(&["joint_a2", "joint_a1", "joint_a3"]), 3), Ok(vec![1, 0, 2]));
        assert_eq!(match_names(&chain, &names(&["Joint_3", "joint_2", "joint_1"]), 3), Ok(vec![2, 1, 0]));
        assert_eq!(match_names(&chain, &names(&["A1", "A2", "A3", "e1"]), 3), Ok(vec![0, 1, 2]));
        let e = match_names(&chain, &names(&["gripper_left", "gripper_right"]), 3).unwrap_err();
        assert_eq!(e.missing, chain);
        // Two names ending in 1: ambiguous, so not matched.
        let e = match_names(&chain, &names(&["x_1", "y_1", "joint_2", "joint_3"]), 3).unwrap_err();
        assert_eq!(e.missing, names(&["a1"]));
    }

    fn js<'a>(name: Vec<&'a str>, position: Vec<f64>) -> JointState<'a> {
        JointState { header: Header::new(1, 0, ""), name, position, velocity: vec![], effort: vec![] }
    }

    #[test]
    fn other_publishers_are_skipped_and_a_log_needs_a_match() {
        let p = JointParams::default();
        let mut m = JointMatcher::new(&p, &["a1", "a2"]);
        m.push(0, 0.0, &js(vec!["finger"], vec![9.0]));
        m.push(1, 0.0, &js(vec!["joint_a2", "joint_a1"], vec![2.0, 1.0]));
        m.push(2, 0.005, &js(vec!["joint_a2", "joint_a1"], vec![2.0, 1.0]));
        m.push(3, 0.01, &js(vec!["joint_a2", "joint_a1"], vec![2.5, f64::NAN]));
        m.push(4, 0.015, &js(vec!["joint_a2", "joint_a1"], vec![2.0, 1.0]));
        m.push(5, 0.02, &js(vec!["joint_a2", "joint_a1"], vec![3.0]));
        m.push(6, 0.03, &js(vec![], vec![1.0, 4.0]));
        let log = m.into_log(Path::new("b.bag:/js"), &p).unwrap();
        assert_eq!(log.names, names(&["joint_a1", "joint_a2"]));
        assert_eq!(log.at(0.002).unwrap(), vec![1.0, 2.0]);
        assert_eq!(log.at(0.012), Err(JointReason::Nan));
        assert_eq!(log.at(0.025), Err(JointReason::BadRow { row: 6 }));
        assert_eq!(log.samples().last().map(|(t, q)| (t, q.to_vec())), Some((0.03, vec![1.0, 4.0])));
        let mut m = JointMatcher::new(&p, &["a1", "a2"]);
        m.push(0, 0.0, &js(vec!["finger"], vec![9.0]));
        let e = m.into_log(Path::new("b.bag:/js"), &p).unwrap_err().to_string();
        assert!(e.contains("finger") && e.contains("a1") && e.contains("b.bag:/js"), "{e}");
    }

    #[test]
    fn config_names_are_the_targets() {
        let p = JointParams { names: names(&["shoulder", "elbow"]), ..JointParams::default() };
        let mut m = JointMatcher::new(&p, &["a1", "a2"]);
        m.push(0, 0.0, &js(vec!["elbow", "shoulder"], vec![2.0, 1.0]));
        let log = m.into_log(Path::new("x"), &p).unwrap();
        assert_eq!(log.at(0.0).unwrap(), vec![1.0, 2.0]);
    }
}
