//! Progress from output lines: a parser turns a line into a value (the
//! simulated time of an OpenFOAM solver, later the step of a LIGGGHTS
//! thermo line) and the value moves an `indicatif` progress bar.

use indicatif::ProgressBar;

use super::OutputStream;

/// The length given to the bar: progress is shown in permyriad of the
/// `start..end` span, so the bar's position does not depend on the units
/// of the parsed value.
pub const PROGRESS_UNITS: u64 = 10_000;

/// The simulated time of an OpenFOAM solver's `Time = 0.0125` line (v1912
/// writes it at the start of each step; later versions add an `s`, as in
/// `Time = 0.0125s`). `None` for any other line, including
/// `ExecutionTime = ...` and `deltaT = ...`.
pub fn parse_openfoam_time(line: &str) -> Option<f64> {
    let value = line.strip_prefix("Time = ")?.split_whitespace().next()?;
    let value = value.strip_suffix('s').unwrap_or(value);
    value.parse().ok().filter(|t: &f64| t.is_finite())
}

/// A line hook for [`super::RunControl::on_line`] that moves `bar` to the
/// fraction of `start..end` that `parse` reads from each line (lines it
/// returns `None` for are ignored, as are both streams' lines alike).
///
/// The bar's length is set to [`PROGRESS_UNITS`] and its message to the
/// parsed value; a value outside the span is clamped.
pub fn value_progress<P>(bar: ProgressBar, start: f64, end: f64, mut parse: P) -> impl FnMut(OutputStream, &str) + Send
where
    P: FnMut(&str) -> Option<f64> + Send,
{
    bar.set_length(PROGRESS_UNITS);
    let span = end - start;
    move |_stream, line| {
        let Some(value) = parse(line) else {
            return;
        };
        let fraction = if span > 0.0 { ((value - start) / span).clamp(0.0, 1.0) } else { 1.0 };
        bar.set_position((fraction * PROGRESS_UNITS as f64).round() as u64);
        bar.set_message(format!("{value}"));
    }
}

/// A line hook that moves `bar` with an OpenFOAM solver's `Time = ` lines
/// from `start_time` to `end_time` (the controlDict's `startTime` and
/// `endTime`). Under `mpirun ... -parallel` only the master prints them,
/// so the same hook serves serial and parallel runs.
///
/// ```no_run
/// use indicatif::ProgressBar;
/// use slmsim::engines::runner::{openfoam_time_progress, RunControl};
///
/// let bar = ProgressBar::new(0);
/// let ctl = RunControl::new().on_line(openfoam_time_progress(bar.clone(), 0.0, 0.05));
/// ```
pub fn openfoam_time_progress(
    bar: ProgressBar,
    start_time: f64,
    end_time: f64,
) -> impl FnMut(OutputStream, &str) + Send {
    value_progress(bar, start_time, end_time, parse_openfoam_time)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_lines_and_only_time_lines() {
        assert_eq!(parse_openfoam_time("Time = 0.0125"), Some(0.0125));
        assert_eq!(parse_openfoam_time("Time = 5e-08"), Some(5e-8));
        assert_eq!(parse_openfoam_time("Time = 0.0125s"), Some(0.0125));
        assert_eq!(parse_openfoam_time("ExecutionTime = 0.5 s  ClockTime = 1 s"), None);
        assert_eq!(parse_openfoam_time("deltaT = 1e-05"), None);
        assert_eq!(parse_openfoam_time("Time = nan"), None);
        assert_eq!(parse_openfoam_time(""), None);
    }

    #[test]
    fn bar_follows_the_time_lines() {
        let bar = ProgressBar::hidden();
        let mut hook = openfoam_time_progress(bar.clone(), 0.0, 0.05);
        assert_eq!(bar.length(), Some(PROGRESS_UNITS));
        hook(OutputStream::Stdout, "Time = 0.0125");
        assert_eq!(bar.position(), PROGRESS_UNITS / 4);
        hook(OutputStream::Stdout, "DICPCG:  Solving for T, Initial residual = 1");
        assert_eq!(bar.position(), PROGRESS_UNITS / 4);
        hook(OutputStream::Stdout, "Time = 0.06");
        assert_eq!(bar.position(), PROGRESS_UNITS);
    }

    #[test]
    fn a_step_counter_works_the_same_way() {
        // What a LIGGGHTS thermo hook will look like: first column = step.
        let bar = ProgressBar::hidden();
        let step = |line: &str| line.split_whitespace().next()?.parse::<u64>().ok().map(|s| s as f64);
        let mut hook = value_progress(bar.clone(), 0.0, 1000.0, step);
        hook(OutputStream::Stdout, "Step Atoms KinEng");
        hook(OutputStream::Stdout, "500 3000 1.2e-9");
        assert_eq!(bar.position(), PROGRESS_UNITS / 2);
    }
}
