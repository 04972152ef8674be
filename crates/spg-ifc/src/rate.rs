//! The robot's clock: how often its states come, measured from their times before the robot
//! moves, so that an SPG whose period is shorter than the robot's is refused instead of running
//! its scene in slow motion (one SPG period of scene time per state, whatever time passed).

/// How often a robot's states come.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StatePeriod {
    /// The median interval between consecutive states (s).
    pub period: f64,
    /// The largest distance of an interval from the median (s).
    pub jitter: f64,
    /// The states measured.
    pub states: usize,
}

impl StatePeriod {
    /// States per second.
    pub fn rate(&self) -> f64 {
        1.0 / self.period
    }
}

/// Why a robot's state times give no period.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PeriodError {
    /// Fewer than two states.
    #[error("{found} state(s): a period needs two at least")]
    TooFew {
        /// States given.
        found: usize,
    },
    /// A time that is not a finite number.
    #[error("state {index}'s time is {time}")]
    NotFinite {
        /// Its index among the states measured.
        index: usize,
        /// The time.
        time: f64,
    },
    /// A state's time before the one before it.
    #[error("state {index}'s time {time:.6} s is before state {}'s {previous:.6} s: the robot's clock went backwards", index - 1)]
    Backwards {
        /// Its index among the states measured.
        index: usize,
        /// Its time (s).
        time: f64,
        /// The time of the state before it (s).
        previous: f64,
    },
    /// Times that do not advance on most states (a stamp that repeats).
    #[error("the states' times do not advance (median interval {median} s over {states} states)")]
    NotAdvancing {
        /// The median interval (s).
        median: f64,
        /// States given.
        states: usize,
    },
}

/// The period of states that came at `times` (s, increasing: header stamps, or arrival times
/// where a robot leaves its stamps at zero).
pub fn state_period(times: &[f64]) -> Result<StatePeriod, PeriodError> {
    if times.len() < 2 {
        return Err(PeriodError::TooFew { found: times.len() });
    }
    if let Some((index, &time)) = times.iter().enumerate().find(|(_, t)| !t.is_finite()) {
        return Err(PeriodError::NotFinite { index, time });
    }
    let mut intervals = Vec::with_capacity(times.len() - 1);
    for (i, w) in times.windows(2).enumerate() {
        if w[1] < w[0] {
            return Err(PeriodError::Backwards {
                index: i + 1,
                time: w[1],
                previous: w[0],
            });
        }
        intervals.push(w[1] - w[0]);
    }
    intervals.sort_by(f64::total_cmp);
    let k = intervals.len();
    let median = if k % 2 == 1 {
        intervals[k / 2]
    } else {
        0.5 * (intervals[k / 2 - 1] + intervals[k / 2])
    };
    if median <= 0.0 {
        return Err(PeriodError::NotAdvancing {
            median,
            states: times.len(),
        });
    }
    let jitter = intervals
        .iter()
        .map(|d| (d - median).abs())
        .fold(0.0, f64::max);
    Ok(StatePeriod {
        period: median,
        jitter,
        states: times.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steady_states_give_their_period_and_no_jitter() {
        let times: Vec<f64> = (0..21).map(|i| 5.0 + 0.01 * f64::from(i)).collect();
        let p = state_period(&times).unwrap();
        assert!((p.period - 0.01).abs() < 1e-12, "{p:?}");
        assert!(p.jitter < 1e-12 && p.states == 21, "{p:?}");
        assert!((p.rate() - 100.0).abs() < 1e-9);
    }

    #[test]
    fn jittered_and_late_states_keep_the_median_and_report_the_largest_deviation() {
        // 2 ms states, ±0.2 ms of jitter, one 30 ms late (its successor right after it).
        let mut times = Vec::new();
        let mut t = 0.0;
        for i in 0..40 {
            t += 0.002 + if i % 2 == 0 { 0.0002 } else { -0.0002 };
            times.push(t);
        }
        times[20] += 0.030;
        for t in &mut times[21..] {
            *t += 0.030;
        }
        let p = state_period(&times).unwrap();
        assert!((p.period - 0.002).abs() < 2.1e-4, "{p:?}");
        assert!((p.jitter - 0.030).abs() < 1e-3, "{p:?}");
    }

    #[test]
    fn arrival_times_where_the_stamps_are_zero_are_times_like_any() {
        // What a robot with unset stamps yields: its arrival times, irregular but advancing.
        let times = [0.1000, 0.1103, 0.1198, 0.1302, 0.1399, 0.1501];
        let p = state_period(&times).unwrap();
        assert!((p.period - 0.0102).abs() < 1e-9, "{p:?}");
        // The same stamps left at zero are no clock at all.
        assert_eq!(
            state_period(&[0.0; 6]),
            Err(PeriodError::NotAdvancing {
                median: 0.0,
                states: 6
            })
        );
    }

    #[test]
    fn a_stamp_going_backwards_or_too_few_or_not_a_number_is_an_error_naming_it() {
        let e = state_period(&[1.0, 1.01, 1.02, 1.015, 1.03]).unwrap_err();
        assert_eq!(
            e,
            PeriodError::Backwards {
                index: 3,
                time: 1.015,
                previous: 1.02
            }
        );
        assert!(
            e.to_string()
                .contains("state 3's time 1.015000 s is before state 2's"),
            "{e}"
        );
        assert_eq!(state_period(&[1.0]), Err(PeriodError::TooFew { found: 1 }));
        assert!(matches!(
            state_period(&[1.0, f64::NAN, 1.2]),
            Err(PeriodError::NotFinite { index: 1, .. })
        ));
    }
}
