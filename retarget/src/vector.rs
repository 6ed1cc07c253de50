//! Vector retargeting: find robot joint values whose origin-to-task frame vectors match scaled
//! human keypoint vectors, under a Huber (smooth-L1) loss, within joint limits.
//!
//! Loss for joint values q (what [`VectorRetargeter::retarget`] minimises and reports):
//!
//! ```text
//! L(q) = mean_i smoothL1(|e_i(q)|, delta) + norm_delta * |q - q_prev|^2
//! e_i(q) = (p_task_i(q) - p_origin_i(q)) - scaling * (h_task_i - h_origin_i)
//! smoothL1(d, b) = 0.5 d^2 / b if d < b, else d - 0.5 b
//! ```
//!
//! Solved by projected, damped Gauss-Newton with the Huber weights re-computed each iteration,
//! warm-started from the previous frame; joint limits are box constraints.

use crate::kinematics::{Kinematics, Pose};
use dexforge_mjcf::math::{MatX, Vec3, VecX, solve_spd};

/// What to match.
#[derive(Clone, Debug)]
pub struct VectorConfig {
    /// Robot frames (links or sites) at the start of each vector.
    pub origin_frames: Vec<String>,
    /// Robot frames at the end of each vector.
    pub task_frames: Vec<String>,
    /// Human keypoint indices (origin, task) of each vector.
    pub human_pairs: Vec<(usize, usize)>,
    /// Human-to-robot scale.
    pub scaling: f64,
    /// Huber threshold (m).
    pub huber_delta: f64,
    /// Weight of the smoothness term.
    pub norm_delta: f64,
    /// Output low-pass filter: y <- y + alpha (x - y); 1 disables it.
    pub low_pass_alpha: f64,
}

/// Per-frame diagnostics.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameReport {
    /// The loss minimised (see the module docs), at the solution.
    pub loss: f64,
    /// Per-vector error |e_i| in millimetres.
    pub vector_error_mm: Vec<f64>,
    /// Joints within 1e-3 of a limit at the solution.
    pub at_limits: Vec<String>,
    /// Solver iterations used.
    pub iterations: usize,
}

/// A retargeter for one robot hand and one set of vectors.
pub struct VectorRetargeter {
    kin: Kinematics,
    origins: Vec<(usize, Pose)>,
    tasks: Vec<(usize, Pose)>,
    cfg: VectorConfig,
    q_prev: Vec<f64>,
    filtered: Option<Vec<f64>>,
}

/// Why a retargeter could not be set up or run.
#[derive(Debug, thiserror::Error)]
pub enum RetargetError {
    /// A frame name not in the robot.
    #[error(transparent)]
    Kinematics(#[from] crate::kinematics::KinematicsError),
    /// Inconsistent configuration.
    #[error("{0}")]
    Config(String),
    /// A keypoint that is not finite.
    #[error("keypoint {index} is not finite ({value:?})")]
    BadKeypoint {
        /// The keypoint.
        index: usize,
        /// Its value.
        value: [f64; 3],
    },
}

/// The solver stops when an iteration lowers the loss by less than this (absolute; the
/// reference solver's `ftol_abs`) and by less than 1 % of the loss.
pub const FTOL_ABS: f64 = 1e-6;

fn huber(d: f64, b: f64) -> f64 {
    if d < b { 0.5 * d * d / b } else { d - 0.5 * b }
}

impl VectorRetargeter {
    /// A retargeter; the first frame starts from the joint-range midpoints.
    pub fn new(kin: Kinematics, cfg: VectorConfig) -> Result<Self, RetargetError> {
        let n = cfg.origin_frames.len();
        if cfg.task_frames.len() != n || cfg.human_pairs.len() != n {
            return Err(RetargetError::Config(format!(
                "{} origin frames, {} task frames and {} human pairs: they must match",
                n,
                cfg.task_frames.len(),
                cfg.human_pairs.len()
            )));
        }
        let origins = cfg
            .origin_frames
            .iter()
            .map(|f| kin.frame(f))
            .collect::<Result<_, _>>()?;
        let tasks = cfg
            .task_frames
            .iter()
            .map(|f| kin.frame(f))
            .collect::<Result<_, _>>()?;
        let q_prev = kin
            .joints
            .iter()
            .map(|j| {
                if j.range[0] > f64::MIN && j.range[1] < f64::MAX {
                    0.5 * (j.range[0] + j.range[1])
                } else {
                    0.0
                }
            })
            .collect();
        Ok(VectorRetargeter {
            kin,
            origins,
            tasks,
            cfg,
            q_prev,
            filtered: None,
        })
    }

    /// The robot's kinematics.
    pub fn kinematics(&self) -> &Kinematics {
        &self.kin
    }

    /// Restarts the warm start (and the output filter) from `q`.
    pub fn reset(&mut self, q: &[f64]) {
        self.q_prev = q.to_vec();
        self.filtered = None;
    }

    /// The robot vectors at `q`.
    pub fn robot_vectors(&self, q: &[f64]) -> Vec<Vec3> {
        let poses = self.kin.forward(q);
        self.origins
            .iter()
            .zip(&self.tasks)
            .map(|(o, t)| self.kin.position(&poses, *t) - self.kin.position(&poses, *o))
            .collect()
    }

    fn targets(&self, keypoints: &[[f64; 3]]) -> Result<Vec<Vec3>, RetargetError> {
        self.cfg
            .human_pairs
            .iter()
            .map(|&(o, t)| {
                for i in [o, t] {
                    let p = keypoints.get(i).copied().ok_or_else(|| {
                        RetargetError::Config(format!(
                            "keypoint {i} asked for, {} given",
                            keypoints.len()
                        ))
                    })?;
                    if !p.iter().all(|x| x.is_finite()) {
                        return Err(RetargetError::BadKeypoint { index: i, value: p });
                    }
                }
                Ok((Vec3::from(keypoints[t]) - Vec3::from(keypoints[o])) * self.cfg.scaling)
            })
            .collect()
    }

    fn loss(&self, q: &[f64], targets: &[Vec3]) -> f64 {
        let v = self.robot_vectors(q);
        let n = v.len().max(1) as f64;
        let fit: f64 = v
            .iter()
            .zip(targets)
            .map(|(r, t)| huber((r - t).norm(), self.cfg.huber_delta))
            .sum::<f64>()
            / n;
        let smooth: f64 = q
            .iter()
            .zip(&self.q_prev)
            .map(|(a, b)| (a - b) * (a - b))
            .sum();
        fit + self.cfg.norm_delta * smooth
    }

    /// Minimises the loss from `q` by damped, projected Gauss-Newton; returns the solution,
    /// its loss and the number of iterations.
    fn descend(&self, mut q: Vec<f64>, targets: &[Vec3]) -> (Vec<f64>, f64, usize) {
        let n = self.kin.dof();
        let nv = targets.len().max(1) as f64;
        let (b, lam) = (self.cfg.huber_delta, self.cfg.norm_delta);
        let mut f = self.loss(&q, targets);
        let mut mu = 1e-4;
        let mut iterations = 0;
        for _ in 0..100 {
            iterations += 1;
            let poses = self.kin.forward(&q);
            // Normal equations of the Huber-weighted least squares plus the smoothness term.
            let mut h = MatX::zeros(n, n);
            let mut g = VecX::zeros(n);
            // The current vector's Jacobian, 3 x n: one column per joint.
            let mut jd = MatX::zeros(3, n);
            for ((o, t), tgt) in self.origins.iter().zip(&self.tasks).zip(targets) {
                let (pa, pb) = (self.kin.position(&poses, *o), self.kin.position(&poses, *t));
                let e = (pb - pa) - tgt;
                let d = e.norm();
                // d/de of smoothL1(|e|): e / b inside the threshold, e / |e| outside.
                let w = if d < b { 1.0 / b } else { 1.0 / d.max(1e-12) } / nv;
                let ja = self.kin.jacobian(&poses, &q, o.0, &pa);
                let jb = self.kin.jacobian(&poses, &q, t.0, &pb);
                for (c, (a, b)) in ja.iter().zip(&jb).enumerate() {
                    jd.set_column(c, &(b - a));
                }
                // In place (no temporaries): g += w jdᵀ e, h += w jdᵀ jd.
                g.gemv_tr(w, &jd, &e, 1.0);
                h.gemm_tr(w, &jd, &jd, 1.0);
            }
            for r in 0..n {
                g[r] += 2.0 * lam * (q[r] - self.q_prev[r]);
                h[(r, r)] += 2.0 * lam;
            }
            // Joints at a limit whose gradient pushes further out are held (projected Newton):
            // clamping their step instead would stall the other joints' progress.
            let held: Vec<bool> = (0..n)
                .map(|r| {
                    let [lo, hi] = self.kin.joints[r].range;
                    (q[r] <= lo + 1e-9 && g[r] > 0.0) || (q[r] >= hi - 1e-9 && g[r] < 0.0)
                })
                .collect();
            for r in (0..n).filter(|&r| held[r]) {
                g[r] = 0.0;
                h.row_mut(r).fill(0.0);
                h.column_mut(r).fill(0.0);
                h[(r, r)] = 1.0;
            }
            // Damped step, projected onto the joint limits; accept if the loss falls.
            let mut improved = false;
            for _ in 0..8 {
                let mut a = h.clone();
                for r in 0..n {
                    a[(r, r)] += mu * (1.0 + h[(r, r)]);
                }
                let Some(step) = solve_spd(a, &g) else {
                    mu *= 10.0;
                    continue;
                };
                let cand: Vec<f64> = q
                    .iter()
                    .zip(&step)
                    .zip(&self.kin.joints)
                    .map(|((x, s), j)| (x - s).clamp(j.range[0], j.range[1]))
                    .collect();
                let fc = self.loss(&cand, targets);
                if fc < f {
                    let gain = f - fc;
                    q = cand;
                    f = fc;
                    mu = (mu * 0.3).max(1e-9);
                    improved = gain > FTOL_ABS || gain > 1e-2 * f;
                    break;
                }
                mu *= 10.0;
            }
            if !improved {
                break;
            }
        }
        (q, f, iterations)
    }

    /// Retargets one frame of keypoints; returns the joint values (low-pass filtered when
    /// configured) and the frame's diagnostics.
    pub fn retarget(
        &mut self,
        keypoints: &[[f64; 3]],
    ) -> Result<(Vec<f64>, FrameReport), RetargetError> {
        let targets = self.targets(keypoints)?;
        // Warm start from the previous frame's solution.
        let (q, f, iterations) = self.descend(self.q_prev.clone(), &targets);
        let vector_error_mm = self
            .robot_vectors(&q)
            .iter()
            .zip(&targets)
            .map(|(r, t)| 1e3 * (r - t).norm())
            .collect();
        let at_limits = self
            .kin
            .joints
            .iter()
            .zip(&q)
            .filter(|(j, x)| (**x - j.range[0]).abs() < 1e-3 || (j.range[1] - **x).abs() < 1e-3)
            .map(|(j, _)| j.name.clone())
            .collect();
        self.q_prev = q.clone();
        let out = match &mut self.filtered {
            Some(y) if self.cfg.low_pass_alpha < 1.0 => {
                for (yi, xi) in y.iter_mut().zip(&q) {
                    *yi += self.cfg.low_pass_alpha * (xi - *yi);
                }
                y.clone()
            }
            _ => {
                self.filtered = Some(q.clone());
                q
            }
        };
        Ok((
            out,
            FrameReport {
                loss: f,
                vector_error_mm,
                at_limits,
                iterations,
            },
        ))
    }
}

/// A retargeted sequence, from [`VectorRetargeter::retarget_sequence`].
#[derive(Clone, Debug)]
pub struct Sequence {
    /// Joint values per frame.
    pub q: Vec<Vec<f64>>,
    /// Each frame's wrist pose, in the reader's frame (see [`crate::wrist`]).
    pub wrists: Vec<Pose>,
    /// Per-frame diagnostics.
    pub reports: Vec<FrameReport>,
    /// Time per frame (ms): the wrist transform and the solve.
    pub ms: Vec<f64>,
}

impl Sequence {
    /// How far the wrist got from where it was in the first frame: the largest distance (m)
    /// and the largest turn (rad).
    pub fn wrist_travel(&self) -> (f64, f64) {
        let Some(first) = self.wrists.first() else {
            return (0.0, 0.0);
        };
        self.wrists.iter().fold((0.0f64, 0.0f64), |(d, a), w| {
            (
                d.max((w.pos - first.pos).norm()),
                a.max(crate::wrist::angle_between(&first.rot, &w.rot)),
            )
        })
    }
}

/// The frame of a sequence that could not be retargeted, and why.
#[derive(Debug, thiserror::Error)]
#[error("frame {frame}: {message}")]
pub struct SequenceError {
    /// Frame index.
    pub frame: usize,
    /// What is wrong.
    pub message: String,
}

impl VectorRetargeter {
    /// Retargets a keypoint sequence given in a reader's frame: each frame goes into the
    /// robot's frame through its wrist pose and `wrist_to_robot` (see [`crate::wrist`]), then
    /// through [`VectorRetargeter::retarget`], warm-started frame to frame.
    pub fn retarget_sequence(
        &mut self,
        frames: &[crate::keypoints::Frame],
        wrist_to_robot: &crate::wrist::Rotation,
    ) -> Result<Sequence, SequenceError> {
        let mut out = Sequence {
            q: Vec::with_capacity(frames.len()),
            wrists: Vec::with_capacity(frames.len()),
            reports: Vec::with_capacity(frames.len()),
            ms: Vec::with_capacity(frames.len()),
        };
        for (t, f) in frames.iter().enumerate() {
            let err = |message: String| SequenceError { frame: t, message };
            if let Some(k) = f.iter().position(|p| p.iter().any(|v| !v.is_finite())) {
                return Err(err(format!("keypoint {k} is not finite ({:?})", f[k])));
            }
            let start = std::time::Instant::now();
            let w = crate::wrist::wrist_pose(f).map_err(|e| err(e.to_string()))?;
            let seen = crate::wrist::to_robot_frame(f, &w, wrist_to_robot);
            let (q, report) = self.retarget(&seen).map_err(|e| err(e.to_string()))?;
            out.ms.push(start.elapsed().as_secs_f64() * 1e3);
            out.q.push(q);
            out.wrists.push(w);
            out.reports.push(report);
        }
        Ok(out)
    }
}
