//! A finished hand recording made ready to replay into a task, as `dexforge record` and
//! Python's `dexforge.record` do it: resampled from the recording's frame rate to the task's
//! control rate, and its joint targets checked against the hand's joint ranges. The frames then
//! become actions through [`crate::command::Commander`] (the twin's end effector through
//! [`crate::command::FlangeMap`]).

use crate::Error;
use dexforge_retarget::kinematics::Pose;

/// A hand trajectory: joint targets per frame and, when known, each frame's wrist pose (which
/// drives the task's base, or the twin's end effector).
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    /// Joint targets (rad), one row per frame, every row as long.
    pub joints: Vec<Vec<f64>>,
    /// The wrist pose of each frame, as many as there are frames.
    pub wrists: Option<Vec<Pose>>,
}

impl Trajectory {
    /// A trajectory, checked: rows of one length with finite values, and one wrist pose (finite)
    /// per frame when given.
    pub fn new(joints: Vec<Vec<f64>>, wrists: Option<Vec<Pose>>) -> Result<Trajectory, Error> {
        let width = joints.first().map_or(0, Vec::len);
        for (t, row) in joints.iter().enumerate() {
            if row.len() != width {
                return Err(Error::Invalid(format!(
                    "frame {t} has {} joint targets, frame 0 has {width}",
                    row.len()
                )));
            }
            if let Some(j) = row.iter().position(|x| !x.is_finite()) {
                return Err(Error::Invalid(format!(
                    "frame {t}, joint {j} is not finite"
                )));
            }
        }
        if let Some(w) = &wrists {
            if w.len() != joints.len() {
                return Err(Error::Invalid(format!(
                    "{} wrist poses for {} frames",
                    w.len(),
                    joints.len()
                )));
            }
            let finite = |p: &Pose| p.pos.iter().chain(p.rot.iter()).all(|x| x.is_finite());
            if let Some(t) = w.iter().position(|p| !finite(p)) {
                return Err(Error::Invalid(format!("wrist pose {t} is not finite")));
            }
        }
        Ok(Trajectory { joints, wrists })
    }

    /// Frames.
    pub fn len(&self) -> usize {
        self.joints.len()
    }

    /// Whether it has no frames.
    pub fn is_empty(&self) -> bool {
        self.joints.is_empty()
    }

    /// The trajectory resampled from `from` to `to` frames per second: output frame k is input
    /// time k · from / to, linear between its neighbouring frames in the joints and wrist
    /// positions and along the shorter arc (slerp) in the wrist rotations; the last input frame
    /// ends it. Fewer than two frames come back as they are. Rates must be positive and finite.
    ///
    /// ```
    /// use dexforge_demos::record::Trajectory;
    /// let t = Trajectory::new(vec![vec![0.0], vec![1.0]], None).unwrap();
    /// let r = t.resample(10.0, 30.0).unwrap();
    /// assert_eq!(r.joints.len(), 4);
    /// assert!((r.joints[1][0] - 1.0 / 3.0).abs() < 1e-12);
    /// ```
    pub fn resample(&self, from: f64, to: f64) -> Result<Trajectory, Error> {
        for (name, r) in [("input", from), ("output", to)] {
            if !(r.is_finite() && r > 0.0) {
                return Err(Error::Invalid(format!(
                    "the {name} rate must be positive, got {r}"
                )));
            }
        }
        let n = self.joints.len();
        if n < 2 {
            return Ok(self.clone());
        }
        let out = ((n - 1) as f64 * to / from).floor() as usize + 1;
        let at = |k: usize| {
            let t = k as f64 * from / to;
            let i = (t.floor() as usize).min(n - 2);
            (i, t - i as f64)
        };
        let joints = (0..out)
            .map(|k| {
                let (i, f) = at(k);
                let (a, b) = (&self.joints[i], &self.joints[i + 1]);
                a.iter().zip(b).map(|(x, y)| x + (y - x) * f).collect()
            })
            .collect();
        let wrists = self.wrists.as_ref().map(|w| {
            (0..out)
                .map(|k| {
                    let (i, f) = at(k);
                    w[i].interpolate(&w[i + 1], f)
                })
                .collect()
        });
        Ok(Trajectory { joints, wrists })
    }
}

/// Joint targets against the hand's joint ranges (`names` and `ranges` per column): one far
/// outside its range (by more than the range is wide: degrees, or another hand's joints) is an
/// error naming the frame and joint; ones a little outside give a note saying how many and the
/// worst (the joints stop at their limits).
///
/// ```
/// use dexforge_demos::record::check_targets;
/// let (names, ranges) = (vec!["j".to_string()], [[0.0, 1.0]]);
/// assert_eq!(check_targets(&[vec![0.5]], &names, &ranges).unwrap(), None);
/// assert!(check_targets(&[vec![1.1]], &names, &ranges).unwrap().is_some());
/// assert!(check_targets(&[vec![90.0]], &names, &ranges).is_err());
/// ```
pub fn check_targets(
    joints: &[Vec<f64>],
    names: &[String],
    ranges: &[[f64; 2]],
) -> Result<Option<String>, Error> {
    let mut outside = 0;
    let mut worst: Option<(f64, usize, usize)> = None;
    for (t, frame) in joints.iter().enumerate() {
        for (j, (&x, &[lo, hi])) in frame.iter().zip(ranges).enumerate() {
            let by = (lo - x).max(x - hi);
            if by <= 0.0 {
                continue;
            }
            let name = names.get(j).map_or("?", String::as_str);
            if by > hi - lo {
                return Err(Error::Invalid(format!(
                    "frame {t}, joint {name}: target {x} is far outside the joint's range [{lo:.3}, {hi:.3}] (radians; degrees given?)"
                )));
            }
            outside += 1;
            if worst.is_none_or(|(w, _, _)| by > w) {
                worst = Some((by, t, j));
            }
        }
    }
    Ok(worst.map(|(by, t, j)| {
        format!(
            "{outside} joint targets are outside their joint's range; the joints stop at their limits (worst: frame {t}, joint {}, {by:.3} beyond [{:.3}, {:.3}])",
            names.get(j).map_or("?", String::as_str),
            ranges[j][0],
            ranges[j][1]
        )
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use dexforge_mjcf::math::Vec3;

    #[test]
    fn resampling_interpolates_joints_and_wrists_and_keeps_the_ends() {
        let turn = Pose::about(Vec3::z(), 1.0, [0.0; 3]);
        let end = Pose {
            pos: Vec3::new(0.3, 0.0, 0.0),
            ..turn
        };
        let t = Trajectory::new(
            vec![vec![0.0, 1.0], vec![1.0, 1.0], vec![2.0, 3.0]],
            Some(vec![Pose::IDENTITY, end, end]),
        )
        .unwrap();
        // 3 frames at 10 fps span 0.2 s: 11 frames at 50 Hz.
        let r = t.resample(10.0, 50.0).unwrap();
        assert_eq!(r.len(), 11);
        assert_eq!(r.joints[0], t.joints[0]);
        assert_eq!(r.joints[10], t.joints[2]);
        assert!((r.joints[2][0] - 0.4).abs() < 1e-12 && (r.joints[7][1] - 1.8).abs() < 1e-12);
        let w = r.wrists.unwrap();
        assert!((w[2].pos - Vec3::new(0.12, 0.0, 0.0)).norm() < 1e-12);
        let turned = Pose::about(Vec3::z(), 0.4, [0.0; 3]);
        assert!((w[2].rot - turned.rot).norm() < 1e-12);
        assert_eq!(w[5], end);
        // Downsampled to 4 fps, the 0.2 s hold one frame.
        let d = t.resample(10.0, 4.0).unwrap();
        assert_eq!(d.joints, vec![vec![0.0, 1.0]]);
        // A frame or none comes back unchanged; a bad rate is refused.
        let one = Trajectory::new(vec![vec![0.5]], None).unwrap();
        assert_eq!(one.resample(30.0, 10.0).unwrap(), one);
        let err = t.resample(0.0, 10.0).unwrap_err().to_string();
        assert!(err.contains("input rate"), "{err}");
        assert!(t.resample(30.0, f64::NAN).is_err());
    }

    #[test]
    fn malformed_trajectories_are_refused_naming_the_frame() {
        let ragged = Trajectory::new(vec![vec![0.0, 1.0], vec![1.0]], None).unwrap_err();
        assert!(ragged.to_string().contains("frame 1 has 1"), "{ragged}");
        let nan = Trajectory::new(vec![vec![0.0], vec![f64::NAN]], None).unwrap_err();
        assert!(nan.to_string().contains("frame 1, joint 0"), "{nan}");
        let short = Trajectory::new(vec![vec![0.0], vec![1.0]], Some(vec![Pose::IDENTITY]));
        assert!(
            short
                .unwrap_err()
                .to_string()
                .contains("1 wrist poses for 2")
        );
    }

    #[test]
    fn targets_are_checked_against_the_ranges() {
        let names = vec!["a".to_string(), "b".to_string()];
        let ranges = [[0.0, 1.0], [-1.0, 1.0]];
        let note = check_targets(&[vec![1.05, 0.0], vec![0.5, 1.2]], &names, &ranges)
            .unwrap()
            .unwrap();
        assert!(note.starts_with("2 joint targets"), "{note}");
        assert!(note.contains("frame 1, joint b, 0.200"), "{note}");
        let far = check_targets(&[vec![0.5, 45.0]], &names, &ranges).unwrap_err();
        assert!(far.to_string().contains("frame 0, joint b"), "{far}");
    }
}
