//! Retargeting configs in the YAML schema of dex-retargeting (`retargeting:` with `type`,
//! `urdf_path`, `target_joint_names`, `target_origin_link_names`, `target_task_link_names`,
//! `target_link_human_indices`, `scaling_factor`, `low_pass_alpha`, ...), so configs users
//! already hold work unchanged. Only the `vector` type is supported.
//!
//! One key is dexforge's own: `wrist_to_robot`, a 3 x 3 rotation (rows) from the human wrist
//! frame into the robot hand's base frame (see [`crate::wrist`]). It defaults to the identity,
//! which suits hands built like dex-retargeting's: fingers +z, palm normal +x, thumb side +y.

use crate::vector::VectorConfig;
use std::path::{Path, PathBuf};

/// The config shipped for the Adroit hand.
pub const ADROIT: &str = include_str!("../configs/adroit.yml");
/// The config shipped for the ORCA v1 right hand (the digital twin's).
pub const ORCA: &str = include_str!("../configs/orca.yml");

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    retargeting: Raw,
}

/// A misspelt key is refused (serde names it), so it cannot silently fall back to a default.
#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct Raw {
    #[serde(rename = "type")]
    kind: String,
    #[serde(default)]
    urdf_path: Option<String>,
    #[serde(default)]
    target_joint_names: Option<Vec<String>>,
    #[serde(default)]
    target_origin_link_names: Vec<String>,
    #[serde(default)]
    target_task_link_names: Vec<String>,
    #[serde(default)]
    target_link_human_indices: Vec<Vec<usize>>,
    #[serde(default = "one")]
    scaling_factor: f64,
    #[serde(default = "alpha")]
    low_pass_alpha: f64,
    #[serde(default = "delta")]
    huber_delta: f64,
    #[serde(default = "norm", alias = "norm_delta")]
    normal_delta: f64,
    #[serde(default)]
    wrist_to_robot: Option<[[f64; 3]; 3]>,
    /// dex-retargeting keys that the vector optimiser does not use, accepted so that its
    /// configs load unchanged (read, never used).
    #[allow(dead_code)]
    #[serde(default)]
    wrist_link_name: Option<serde::de::IgnoredAny>,
    #[allow(dead_code)]
    #[serde(default)]
    finger_tip_link_names: Option<serde::de::IgnoredAny>,
    #[allow(dead_code)]
    #[serde(default)]
    target_link_names: Option<serde::de::IgnoredAny>,
    #[allow(dead_code)]
    #[serde(default)]
    add_dummy_free_joint: Option<serde::de::IgnoredAny>,
    #[allow(dead_code)]
    #[serde(default)]
    ignore_mimic_joint: Option<serde::de::IgnoredAny>,
}

fn one() -> f64 {
    1.0
}
fn alpha() -> f64 {
    0.1
}
fn delta() -> f64 {
    0.02
}
fn norm() -> f64 {
    4e-3
}

/// A parsed retargeting config.
#[derive(Clone, Debug)]
pub struct Config {
    /// The robot description the config names (relative paths resolved against the config's
    /// folder), if any.
    pub urdf_path: Option<PathBuf>,
    /// Joints to optimise (None: all).
    pub target_joints: Option<Vec<String>>,
    /// The vectors and solver settings.
    pub vector: VectorConfig,
    /// Rotation from the human wrist frame into the robot hand's base frame.
    pub wrist_to_robot: crate::wrist::Rotation,
    /// The file the config was read from, as its errors name it (`adroit.yml` for the
    /// shipped one).
    pub file: String,
}

impl Config {
    /// Checks that every joint, link and site the config names is in the hand `kin`: one
    /// that is not is an error naming the config file and the key
    /// (`cfg.yml: target_task_link_names[3]: no link or site named 'thtip' in the hand`).
    pub fn check_names(&self, kin: &crate::kinematics::Kinematics) -> Result<(), ConfigError> {
        let err = |key: String, message: String| ConfigError {
            file: self.file.clone(),
            message: format!("{key}: {message}"),
        };
        for (i, j) in self.target_joints.iter().flatten().enumerate() {
            if kin.joint_index(j).is_none() {
                let known: Vec<&str> = kin.joints.iter().map(|j| j.name.as_str()).collect();
                return Err(err(
                    format!("target_joint_names[{i}]"),
                    format!(
                        "no joint named '{j}' in the hand (its joints: {})",
                        known.join(", ")
                    ),
                ));
            }
        }
        let keys = [
            ("target_origin_link_names", &self.vector.origin_frames),
            ("target_task_link_names", &self.vector.task_frames),
        ];
        for (key, names) in keys {
            for (i, f) in names.iter().enumerate() {
                if kin.frame(f).is_err() {
                    let mut known: Vec<&str> = kin.frames.keys().map(String::as_str).collect();
                    known.sort();
                    return Err(err(
                        format!("{key}[{i}]"),
                        format!(
                            "no link or site named '{f}' in the hand (its links and sites: {})",
                            known.join(", ")
                        ),
                    ));
                }
            }
        }
        Ok(())
    }
}

/// Why a config could not be used.
#[derive(Debug, thiserror::Error)]
#[error("{file}: {message}")]
pub struct ConfigError {
    /// The config file.
    pub file: String,
    /// What is wrong.
    pub message: String,
}

/// How deep `[` and `{` may nest in a config (its deepest value is a 3 x 3 matrix). The YAML
/// reader's time grows fast with nesting: 200,000 levels took minutes.
const MAX_NESTING: usize = 32;

/// The line on which flow brackets first nest past [`MAX_NESTING`] (quoted text and comments
/// skipped), if they do.
fn too_nested(text: &str) -> Option<usize> {
    let (mut depth, mut line, mut quote, mut comment) = (0usize, 1, None, false);
    let mut prev = ' ';
    for c in text.chars() {
        match (quote, c) {
            (_, '\n') => {
                line += 1;
                comment = false;
            }
            _ if comment => {}
            (Some(q), c) if c == q => quote = None,
            (Some(_), _) => {}
            (None, '"' | '\'') => quote = Some(c),
            (None, '#') if prev.is_whitespace() => comment = true,
            (None, '[' | '{') => {
                depth += 1;
                if depth > MAX_NESTING {
                    return Some(line);
                }
            }
            (None, ']' | '}') => depth = depth.saturating_sub(1),
            _ => {}
        }
        prev = c;
    }
    None
}

/// Parses config text; `path` names it in messages and anchors `urdf_path`.
pub fn parse(text: &str, path: &Path) -> Result<Config, ConfigError> {
    let err = |message: String| ConfigError {
        file: path.display().to_string(),
        message,
    };
    if let Some(line) = too_nested(text) {
        return Err(err(format!(
            "line {line}: brackets nested more than {MAX_NESTING} deep"
        )));
    }
    let f: File = serde_yaml_ng::from_str(text).map_err(|e| err(e.to_string()))?;
    let r = f.retargeting;
    if r.kind != "vector" {
        return Err(err(format!(
            "retargeting type '{}' is not supported (only 'vector')",
            r.kind
        )));
    }
    let n = r.target_task_link_names.len();
    if n == 0 {
        return Err(err(
            "target_task_link_names is empty: no vector to retarget".into(),
        ));
    }
    let positive = [
        ("scaling_factor", r.scaling_factor),
        ("huber_delta", r.huber_delta),
    ];
    for (key, v) in positive {
        if !(v.is_finite() && v > 0.0) {
            return Err(err(format!("{key} = {v}: must be a finite number above 0")));
        }
    }
    if !(r.normal_delta.is_finite() && r.normal_delta >= 0.0) {
        return Err(err(format!(
            "normal_delta = {}: must be a finite number, 0 or above",
            r.normal_delta
        )));
    }
    if !(0.0..=1.0).contains(&r.low_pass_alpha) {
        return Err(err(format!(
            "low_pass_alpha = {}: must lie in [0, 1]",
            r.low_pass_alpha
        )));
    }
    if let Some(m) = r
        .wrist_to_robot
        .filter(|m| m.iter().flatten().any(|v| !v.is_finite()))
    {
        return Err(err(format!("wrist_to_robot {m:?} is not finite")));
    }
    if r.target_origin_link_names.len() != n {
        return Err(err(format!(
            "{} origin links for {} task links",
            r.target_origin_link_names.len(),
            n
        )));
    }
    let pairs = match r.target_link_human_indices.as_slice() {
        [o, t] if o.len() == n && t.len() == n => {
            o.iter().copied().zip(t.iter().copied()).collect()
        }
        _ => {
            return Err(err(format!(
                "target_link_human_indices must be two rows of {n} indices"
            )));
        }
    };
    if let Some(bad) = r
        .target_link_human_indices
        .iter()
        .flatten()
        .find(|i| **i >= crate::NUM_KEYPOINTS)
    {
        return Err(err(format!(
            "human keypoint index {bad} is out of range (0-20)"
        )));
    }
    let wrist_to_robot = r.wrist_to_robot.map_or(crate::wrist::IDENTITY, |m| {
        dexforge_mjcf::math::mat3_from_rows(&m)
    });
    crate::wrist::check_rotation(&wrist_to_robot)
        .map_err(|m| err(format!("wrist_to_robot is not a rotation: {m}")))?;
    let dir = path.parent().unwrap_or(Path::new("."));
    Ok(Config {
        urdf_path: r.urdf_path.map(|u| dir.join(u)),
        target_joints: r.target_joint_names,
        vector: VectorConfig {
            origin_frames: r.target_origin_link_names,
            task_frames: r.target_task_link_names,
            human_pairs: pairs,
            scaling: r.scaling_factor,
            huber_delta: r.huber_delta,
            norm_delta: r.normal_delta,
            low_pass_alpha: r.low_pass_alpha,
        },
        wrist_to_robot,
        file: path.display().to_string(),
    })
}

/// The config shipped for the Adroit hand ([`ADROIT`]), parsed.
pub fn adroit() -> Result<Config, ConfigError> {
    parse(ADROIT, Path::new("adroit.yml"))
}

/// The config shipped for the ORCA hand ([`ORCA`]), parsed.
pub fn orca() -> Result<Config, ConfigError> {
    parse(ORCA, Path::new("orca.yml"))
}

/// Reads a config file.
pub fn read(path: &Path) -> Result<Config, ConfigError> {
    let text = dexforge_io::read_to_string(path, dexforge_io::RETARGET_CONFIG).map_err(|e| {
        ConfigError {
            file: path.display().to_string(),
            message: e.to_string(),
        }
    })?;
    parse(&text, path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_adroit_config_parses_and_bad_ones_are_explained() {
        let c = parse(ADROIT, Path::new("adroit.yml")).unwrap();
        assert_eq!(c.vector.task_frames.len(), 10);
        assert_eq!(c.vector.human_pairs[0], (0, 4));
        assert_eq!(c.vector.scaling, 1.2);
        let e = parse("retargeting:\n  type: position\n", Path::new("p.yml"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("p.yml") && e.contains("'position' is not supported"),
            "{e}"
        );
        // The Adroit config with one edit, refused.
        let refused = |from: &str, to: &str| {
            parse(&ADROIT.replace(from, to), Path::new("a.yml"))
                .unwrap_err()
                .to_string()
        };
        let e = refused("[4, 8, 12, 16, 20, 2, 6, 10, 14, 18]", "[4, 8]");
        assert!(e.contains("two rows of 10"), "{e}");
        // dexforge's own key: Adroit's palm normal is -y; a mirror is refused.
        assert_eq!(
            dexforge_mjcf::math::mat3_to_rows(&c.wrist_to_robot)[1],
            [-1.0, 0.0, 0.0]
        );
        let e = refused("[-1, 0, 0]", "[1, 0, 0]");
        assert!(e.contains("wrist_to_robot is not a rotation"), "{e}");
        // Numbers the optimiser cannot use, and a misspelt key, named.
        for (from, to, want) in [
            (
                "scaling_factor: 1.2",
                "scaling_factor: .nan",
                "scaling_factor = NaN",
            ),
            (
                "scaling_factor: 1.2",
                "scaling_factor: -1.2",
                "scaling_factor = -1.2",
            ),
            (
                "huber_delta: 0.02",
                "huber_delta: .inf",
                "huber_delta = inf",
            ),
            (
                "low_pass_alpha: 0.2",
                "low_pass_alpha: 2",
                "low_pass_alpha = 2",
            ),
            (
                "low_pass_alpha: 0.2",
                "low_pass_alpha: .nan",
                "low_pass_alpha = NaN",
            ),
            (
                "normal_delta: 0.004",
                "normal_delta: -1",
                "normal_delta = -1",
            ),
            ("[-1, 0, 0]", "[.nan, 0, 0]", "wrist_to_robot"),
            (
                "scaling_factor:",
                "scaling_factr:",
                "unknown field `scaling_factr`",
            ),
        ] {
            let e = refused(from, to);
            assert!(e.contains("a.yml") && e.contains(want), "{to}: {e}");
        }
        let deep = format!(
            "retargeting:\n  type: vector\n  target_task_link_names: {}{}\n",
            "[".repeat(200_000),
            "]".repeat(200_000)
        );
        let e = parse(&deep, Path::new("deep.yml")).unwrap_err().to_string();
        assert!(
            e.contains("deep.yml") && e.contains("line 3: brackets nested"),
            "{e}"
        );
        let e = refused(
            "target_task_link_names: [S_thtip, S_fftip, S_mftip, S_rftip, S_lftip, thmiddle, ffmiddle, mfmiddle, rfmiddle, lfmiddle]",
            "target_task_link_names: []",
        );
        assert!(e.contains("empty"), "{e}");
        // Keys of dex-retargeting that the vector optimiser does not use still load.
        parse(
            &ADROIT.replace(
                "  type: vector",
                "  type: vector\n  wrist_link_name: palm\n  add_dummy_free_joint: true",
            ),
            Path::new("a.yml"),
        )
        .unwrap();
        let plain = ADROIT
            .lines()
            .filter(|l| !l.contains("wrist_to_robot"))
            .collect::<Vec<_>>();
        let c = parse(&plain.join("\n"), Path::new("a.yml")).unwrap();
        assert_eq!(c.wrist_to_robot, crate::wrist::IDENTITY);
    }
}
