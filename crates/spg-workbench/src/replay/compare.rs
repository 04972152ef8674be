//! How far the simulation is from the robot: per joint and per axis, the RMS and the largest
//! difference of two signals sampled at the same steps.

use serde::Serialize;

/// The RMS and the largest absolute difference of one signal's components.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Difference {
    /// RMS of `simulation − robot` per component, over the steps compared.
    pub rms: Vec<f64>,
    /// Largest `|simulation − robot|` per component.
    pub max: Vec<f64>,
    /// When the largest difference of any component was reached (s; 0 without steps).
    pub max_time: f64,
}

impl Difference {
    /// The difference of `simulation` from `robot`, row by row (each row one step's
    /// components, at `times`). Rows of different lengths compare their common components.
    pub fn of(times: &[f64], robot: &[Vec<f64>], simulation: &[Vec<f64>]) -> Difference {
        let n = robot.first().map_or(0, Vec::len);
        let mut sum = vec![0.0; n];
        let mut max = vec![0.0f64; n];
        let (mut largest, mut max_time) = (0.0f64, 0.0);
        let mut steps = 0usize;
        for ((t, r), s) in times.iter().zip(robot).zip(simulation) {
            steps += 1;
            for (j, (a, b)) in r.iter().zip(s).enumerate().take(n) {
                let d = (b - a).abs();
                sum[j] += d * d;
                max[j] = max[j].max(d);
                if d > largest {
                    largest = d;
                    max_time = *t;
                }
            }
        }
        let rms = sum
            .iter()
            .map(|s| (s / steps.max(1) as f64).sqrt())
            .collect();
        Difference { rms, max, max_time }
    }

    /// The RMS over every component together (the root of the components' mean square).
    pub fn overall_rms(&self) -> f64 {
        if self.rms.is_empty() {
            return 0.0;
        }
        (self.rms.iter().map(|r| r * r).sum::<f64>() / self.rms.len() as f64).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equal_signals_differ_by_nothing_and_a_step_is_found() {
        let t = [0.0, 0.1, 0.2];
        let a = vec![vec![1.0, 2.0], vec![1.0, 2.0], vec![1.0, 2.0]];
        let d = Difference::of(&t, &a, &a);
        assert_eq!(d.rms, vec![0.0, 0.0]);
        assert_eq!(d.max, vec![0.0, 0.0]);
        let mut b = a.clone();
        b[1][1] = 2.3;
        let d = Difference::of(&t, &a, &b);
        assert!((d.max[1] - 0.3).abs() < 1e-12);
        assert!((d.rms[1] - (0.09f64 / 3.0).sqrt()).abs() < 1e-12);
        assert_eq!(d.max_time, 0.1);
        assert!((d.overall_rms() - (0.03f64 / 2.0).sqrt()).abs() < 1e-12);
    }
}
