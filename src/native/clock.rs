//! The simulated clock of a solver: the time and the number of steps
//! taken. Only the solver's own step advances it ([`Clock::after`]); a
//! resume starts it at a checkpoint's values ([`Clock::at`]). A stage step
//! split into sub-steps counts as one step: the stage stepper
//! (`native::melt`) sets the clock to the stage step's end after its
//! sub-steps, so the time is the stage start plus the stage step exactly,
//! not a sum of sub-steps.

/// Simulated time (s) and steps taken.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Clock {
    time_s: f64,
    steps: u64,
}

impl Clock {
    /// The clock at `time_s` after `steps` steps (a resume).
    pub fn at(time_s: f64, steps: u64) -> Clock {
        Clock { time_s, steps }
    }

    /// Simulated time, s.
    #[inline]
    pub fn time(self) -> f64 {
        self.time_s
    }

    /// Steps taken.
    #[inline]
    pub fn steps(self) -> u64 {
        self.steps
    }

    /// The clock one step of `dt` (s) later.
    #[inline]
    #[must_use]
    pub fn after(self, dt: f64) -> Clock {
        Clock { time_s: self.time_s + dt, steps: self.steps + 1 }
    }
}

#[cfg(test)]
mod tests {
    use super::Clock;

    #[test]
    fn a_step_adds_its_length_and_one_step() {
        let c = Clock::at(1.5e-6, 7).after(2.5e-7);
        assert_eq!(c.steps(), 8);
        assert_eq!(c.time().to_bits(), (1.5e-6f64 + 2.5e-7).to_bits());
        assert_eq!(Clock::default().time(), 0.0);
    }
}
