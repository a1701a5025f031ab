//! The step-time counters of a running process: how long it took, inside the process, from
//! taking an input to having computed (`compute`) and published (`handled`) its answer,
//! and how much of publishing went to notifying the listeners (`notify`), one HDR histogram
//! each (`hdrhistogram`), reported when the process stops.
//!
//! ```
//! use startup::step_time::StepTimes;
//! use std::time::Duration;
//!
//! let mut t = StepTimes::new();
//! t.record(Duration::from_micros(12), Duration::from_micros(30));
//! t.record_notify(Duration::from_micros(8));
//! t.record(Duration::from_micros(9), Duration::from_micros(25));
//! assert_eq!(t.steps(), 2);
//! assert!(t.to_string().starts_with("compute p50 9 µs"));
//! assert!(t.to_string().contains("of which notify p50 8 µs"));
//! ```
//!
//! These are what the decision path's in-process figures (the latency suite's
//! `SimulatorCore::on_state` in a hot loop) become in the running trio: a process that slept
//! a period between inputs starts each step on cold caches. The histograms are allocated
//! once, bounded to 1 µs .. 10 s with auto-resize off, so recording never allocates (a
//! longer step saturates at the top).

use hdrhistogram::Histogram;
use std::fmt;
use std::time::Duration;

/// The longest step time recorded, µs (longer ones are counted at this value).
const MAX_US: u64 = 10_000_000;

/// A process's step times: compute alone, through publishing the answer, and the
/// publish's notification.
#[derive(Debug, Clone)]
pub struct StepTimes {
    compute: Histogram<u64>,
    handled: Histogram<u64>,
    notify: Histogram<u64>,
}

impl Default for StepTimes {
    fn default() -> Self {
        Self::new()
    }
}

fn bounded() -> Histogram<u64> {
    let mut h = Histogram::new_with_bounds(1, MAX_US, 3).expect("constant, valid bounds");
    h.auto(false);
    h
}

fn micros(d: Duration) -> u64 {
    u64::try_from(d.as_micros())
        .unwrap_or(MAX_US)
        .clamp(1, MAX_US)
}

impl StepTimes {
    /// Empty counters.
    pub fn new() -> Self {
        Self {
            compute: bounded(),
            handled: bounded(),
            notify: bounded(),
        }
    }

    /// One step: its compute, and its time until the answer was published.
    pub fn record(&mut self, compute: Duration, handled: Duration) {
        // In bounds by `micros`, so neither can fail.
        let _ = self.compute.record(micros(compute));
        let _ = self.handled.record(micros(handled));
    }

    /// One publish's notification of its listeners (`Published::notify`), a part of
    /// `handled`.
    pub fn record_notify(&mut self, notify: Duration) {
        let _ = self.notify.record(micros(notify));
    }

    /// Steps recorded.
    pub fn steps(&self) -> u64 {
        self.compute.len()
    }

    /// Compute times, µs.
    pub fn compute(&self) -> &Histogram<u64> {
        &self.compute
    }

    /// Times until the answer was published, µs.
    pub fn handled(&self) -> &Histogram<u64> {
        &self.handled
    }

    /// Times the publishes spent notifying their listeners, µs.
    pub fn notify(&self) -> &Histogram<u64> {
        &self.notify
    }
}

impl fmt::Display for StepTimes {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.steps() == 0 {
            return f.write_str("no steps");
        }
        let line = |h: &Histogram<u64>| {
            format!(
                "p50 {} µs, p99 {} µs, max {} µs",
                h.value_at_quantile(0.5),
                h.value_at_quantile(0.99),
                h.max()
            )
        };
        write!(
            f,
            "compute {}; published {}; ",
            line(&self.compute),
            line(&self.handled)
        )?;
        if !self.notify.is_empty() {
            write!(f, "of which notify {}; ", line(&self.notify))?;
        }
        write!(f, "{} steps", self.steps())
    }
}
