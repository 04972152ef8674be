//! The loop's periods on the robot's clock: which joint states start a control period, and how
//! many periods each one that came late let pass.
//!
//! A state starts a period when it is due, to a quarter of a period (a robot whose states come
//! faster than the SPG's period has its extra ones skipped). A state that starts a period more
//! than half a period after it was due — its stamp more than 1.5 periods after the last period's
//! — is **late**: the periods it let pass are counted as stale, and the next period is due one
//! period after it. Late states in a row mean the robot's clock no longer keeps the SPG's.

/// Where one state stands against the periods.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Arrival {
    /// Before the next period is due: skipped.
    Early,
    /// It starts a period, having let `missed` periods pass (0: on time).
    Period {
        /// Periods that passed without a state.
        missed: u64,
    },
}

/// The periods so far.
#[derive(Clone, Debug)]
pub struct PeriodClock {
    period: f64,
    due: f64,
    late_states: u64,
    stale_periods: u64,
    late_in_a_row: u64,
}

impl PeriodClock {
    /// A clock whose first period is due at time 0, one `period` (s) after another.
    pub fn new(period: f64) -> PeriodClock {
        PeriodClock {
            period,
            due: 0.0,
            late_states: 0,
            stale_periods: 0,
            late_in_a_row: 0,
        }
    }

    /// A state at `time` (s on the robot's clock since the loop's first state).
    pub fn arrive(&mut self, time: f64) -> Arrival {
        if time < self.due - 0.25 * self.period {
            return Arrival::Early;
        }
        let missed = ((time - self.due) / self.period).round().max(0.0);
        if missed >= 1.0 {
            self.late_states += 1;
            self.late_in_a_row += 1;
            self.stale_periods += missed as u64;
            self.due += missed * self.period;
        } else {
            self.late_in_a_row = 0;
        }
        self.due += self.period;
        Arrival::Period {
            missed: missed as u64,
        }
    }

    /// When the next period is due (s).
    pub fn due(&self) -> f64 {
        self.due
    }

    /// States that started their period late.
    pub fn late_states(&self) -> u64 {
        self.late_states
    }

    /// Periods that passed without a state.
    pub fn stale_periods(&self) -> u64 {
        self.stale_periods
    }

    /// Late states since the last one on time.
    pub fn late_in_a_row(&self) -> u64 {
        self.late_in_a_row
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn states_on_time_start_every_period_and_faster_ones_are_skipped() {
        let mut c = PeriodClock::new(0.002);
        // 1 kHz states against a 2 ms period: every other one starts a period.
        let starts = (0..20)
            .map(|i| c.arrive(f64::from(i) * 0.001))
            .filter(|a| *a == Arrival::Period { missed: 0 })
            .count();
        assert_eq!(starts, 10);
        assert_eq!((c.late_states(), c.stale_periods()), (0, 0));
    }

    #[test]
    fn a_state_30_ms_late_every_tenth_is_counted_with_the_periods_it_let_pass() {
        let mut c = PeriodClock::new(0.002);
        // The loop's first state is at time 0.
        let mut t = 0.0;
        c.arrive(t);
        for i in 0..100 {
            t += if i % 10 == 9 { 0.032 } else { 0.002 };
            c.arrive(t);
        }
        // Ten late states (i = 9, 19, …, 99), each of which let 15 periods pass.
        assert_eq!(c.late_states(), 10);
        assert_eq!(c.stale_periods(), 150);
        // Never two in a row; the last state was one of them.
        assert_eq!(c.late_in_a_row(), 1);
    }

    #[test]
    fn states_two_periods_apart_are_late_and_one_on_time_ends_the_row() {
        let mut c = PeriodClock::new(0.002);
        assert_eq!(c.arrive(0.0), Arrival::Period { missed: 0 });
        // Just under 1.5 periods after the last: on time (it rounds to the due period).
        assert_eq!(c.arrive(0.0029), Arrival::Period { missed: 0 });
        // States two periods apart from there: each let one period pass.
        let mut t = 0.0029;
        for k in 1..=5 {
            t += 0.004;
            assert_eq!(c.arrive(t), Arrival::Period { missed: 1 }, "state {k}");
            assert_eq!(c.late_in_a_row(), k);
        }
        // The next period is due one period after the last late state.
        let next = c.due();
        assert_eq!(c.arrive(next), Arrival::Period { missed: 0 });
        assert_eq!(c.late_in_a_row(), 0);
        assert_eq!(c.late_states(), 5);
    }
}
