//! The move to a start configuration that a real robot's backend makes before a run, through
//! the robot's own controller: a cosine-shaped joint move whose fastest joint peaks at a given
//! speed, then a moment held still.

/// How long the move holds its target still after reaching it (s).
pub const SETTLE: f64 = 0.2;

/// The shortest move (s): a start already at its target still settles.
pub const MIN_DURATION: f64 = 0.1;

/// `q(s) = q_a + (q_b − q_a)(1 − cos πs)/2` over the move's duration, `s = t / T`: its fastest
/// joint peaks at `π/2 · Δ/T`, so `T = π Δ / (2 v_max)`.
#[derive(Clone, Debug, PartialEq)]
pub struct JointMove {
    start: Vec<f64>,
    target: Vec<f64>,
    duration: f64,
}

impl JointMove {
    /// The move from `start` to `target` whose fastest joint peaks at `max_velocity` (rad/s).
    /// Fails, saying why, on joint vectors of different lengths or not finite, and on a
    /// velocity that is not positive and finite.
    pub fn new(start: &[f64], target: &[f64], max_velocity: f64) -> Result<JointMove, String> {
        if start.len() != target.len() {
            return Err(format!(
                "a move from {} joints to {}",
                start.len(),
                target.len()
            ));
        }
        if let Some(i) = start.iter().chain(target).position(|x| !x.is_finite()) {
            let (what, k) = if i < start.len() {
                ("start", i)
            } else {
                ("target", i - start.len())
            };
            return Err(format!("the move's {what}[{k}] is not finite"));
        }
        if !(max_velocity.is_finite() && max_velocity > 0.0) {
            return Err(format!(
                "the joint move's velocity must be positive, got {max_velocity}"
            ));
        }
        let distance = start
            .iter()
            .zip(target)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        Ok(JointMove {
            start: start.to_vec(),
            target: target.to_vec(),
            duration: (std::f64::consts::FRAC_PI_2 * distance / max_velocity).max(MIN_DURATION),
        })
    }

    /// The move's duration, without the settling (s).
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// The set-point at `t` (s from the move's start) into `q`; allocates nothing.
    pub fn at(&self, t: f64, q: &mut [f64]) {
        let s = (t / self.duration).clamp(0.0, 1.0);
        let blend = (1.0 - (std::f64::consts::PI * s).cos()) / 2.0;
        for (k, q) in q.iter_mut().enumerate() {
            *q = self.start[k] + (self.target[k] - self.start[k]) * blend;
        }
    }

    /// Whether the move has reached its target and settled at `t`.
    pub fn finished(&self, t: f64) -> bool {
        t >= self.duration + SETTLE
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fastest_joint_peaks_at_the_given_speed_and_the_move_ends_on_target() {
        let m = JointMove::new(&[0.0, 1.0], &[1.0, 0.5], 0.5).unwrap();
        assert!((m.duration() - std::f64::consts::PI).abs() < 1e-12);
        let (mut a, mut b) = ([0.0; 2], [0.0; 2]);
        let h = 1e-6;
        m.at(m.duration() / 2.0 - h, &mut a);
        m.at(m.duration() / 2.0 + h, &mut b);
        let peak = (b[0] - a[0]) / (2.0 * h);
        assert!((peak - 0.5).abs() < 1e-6, "{peak}");
        m.at(m.duration(), &mut a);
        assert_eq!(a, [1.0, 0.5]);
        assert!(!m.finished(m.duration()) && m.finished(m.duration() + SETTLE));
        // Before the start and after the end: held.
        m.at(-1.0, &mut a);
        assert_eq!(a, [0.0, 1.0]);
    }

    #[test]
    fn bad_moves_say_why() {
        assert!(JointMove::new(&[0.0], &[0.0, 1.0], 1.0).is_err());
        assert!(
            JointMove::new(&[0.0], &[f64::NAN], 1.0)
                .unwrap_err()
                .contains("target[0]")
        );
        assert!(
            JointMove::new(&[0.0], &[1.0], 0.0)
                .unwrap_err()
                .contains("must be positive")
        );
        // Already there: the shortest move.
        assert_eq!(
            JointMove::new(&[0.3], &[0.3], 1.0).unwrap().duration(),
            MIN_DURATION
        );
    }
}
