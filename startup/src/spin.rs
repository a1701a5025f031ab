//! The spin option (`--spin-us N`), for a host with a core to spare: a process busy-polls
//! its input for a bounded window around the moment the next one is due, then blocks on
//! its WaitSet as usual.
//!
//! A blocking wake-up costs tens of microseconds a hop on a two-core rig host (the process
//! sleeps in epoll, the core may idle); polling the subscriber's shared memory sees a sample
//! within a microsecond. The inputs of the trio come once per control period on the
//! proxy's fixed step grid, so the next one is due one wall period after the last one came
//! ([`Spinner::arrived`]). Around that instant, `N` µs either side, [`run`] polls `ready`
//! (e.g. `has_samples` of the input's subscriber) instead of sleeping; once it is true the
//! callback takes the input at once ([`Wake::Spun`]), without waiting for its event (which
//! the publisher sends after the sample, tens of microseconds later on a loaded host). The
//! WaitSet takes that event on its next wait, which resets the input's deadline as on any
//! wake-up. Outside the window, or when the window passed without the input (it is late),
//! the WaitSet blocks as without the option.
//!
//! Between polls the spinner yields the core (`sched_yield`): a process of the same
//! priority that shares the core still runs at once. It burns up to `2 N` µs of CPU per
//! period; [`SpinStats`] counts the windows, the inputs caught spinning and the CPU time
//! spun (the thread's own: on a loaded host a window's wall time also holds the slices
//! its yields gave away, several milliseconds under `stress-ng`), and [`cpu_time`] gives
//! the process's own CPU time, both logged when a process stops.

use shared_types::transport::iceoryx2::prelude::{
    CallbackProgression, WaitSet, WaitSetAttachmentId,
};
use shared_types::transport::iceoryx2::waitset::{WaitSetRunError, WaitSetRunResult};
use shared_types::transport::{run_until_stopped, Ipc};
use std::cell::Cell;
use std::time::{Duration, Instant};

/// The widest spin window allowed either side of the due instant, µs.
pub const MAX_SPIN_US: u64 = 5_000;

/// The `--spin-us` argument of the simulator and the supervisor.
#[derive(clap::Args, Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SpinArgs {
    /// For a host with a core to spare: busy-poll the next input for this many microseconds
    /// either side of the moment it is due (one wall period after the last one came), then
    /// block as usual. Cuts a wake-up from the decision path when the input comes inside the
    /// window; costs up to twice this much CPU per period (the stop line reports what it
    /// burned). 0 (default): never spin. At most 5000, and less than a quarter of the wall
    /// period.
    #[arg(long, value_name = "MICROSECONDS", default_value_t = 0)]
    pub spin_us: u64,
}

/// Why a spin window was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SpinError {
    /// The window is wider than [`MAX_SPIN_US`] or a quarter of the wall period.
    #[error("--spin-us {value}: {reason}")]
    Window {
        /// The value given.
        value: u64,
        /// Why it was refused.
        reason: String,
    },
}

impl SpinArgs {
    /// The spinner for a run whose wall period is `wall_period` (validated).
    pub fn spinner(&self, wall_period: Duration) -> Result<Spinner, SpinError> {
        Spinner::new(Duration::from_micros(self.spin_us), wall_period).map_err(|reason| {
            SpinError::Window {
                value: self.spin_us,
                reason,
            }
        })
    }
}

/// What the spinner did since the start.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SpinStats {
    /// Windows spun in.
    pub windows: u64,
    /// Inputs that came while spinning.
    pub caught: u64,
    /// Windows that ended without the input (it came late, and was waited for blocking).
    pub missed: u64,
    /// CPU time this thread spent spinning.
    pub spun: Duration,
}

impl std::fmt::Display for SpinStats {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let per = if self.windows > 0 {
            self.spun.as_secs_f64() * 1e6 / self.windows as f64
        } else {
            0.0
        };
        write!(
            f,
            "{} windows, {} inputs caught spinning, {} windows missed, spun {:.1} ms of CPU ({per:.0} µs a window)",
            self.windows,
            self.caught,
            self.missed,
            self.spun.as_secs_f64() * 1e3
        )
    }
}

/// When to spin: the window around the next input's due instant (see the module).
#[derive(Debug)]
pub struct Spinner {
    half: Duration,
    period: Duration,
    /// The next input's due instant; `None` before the first or while one is late.
    due: Cell<Option<Instant>>,
    /// The due instant whose window is counted in `stats.windows` already.
    counted: Cell<Option<Instant>>,
    stats: Cell<SpinStats>,
}

/// Polls between two clock readings while spinning.
const POLLS_PER_CLOCK: u32 = 4;

impl Spinner {
    /// A spinner that never spins.
    pub fn off() -> Self {
        Self {
            half: Duration::ZERO,
            period: Duration::ZERO,
            due: Cell::new(None),
            counted: Cell::new(None),
            stats: Cell::new(SpinStats::default()),
        }
    }

    /// Spins `half` either side of the due instant of inputs `period` apart (zero: off);
    /// refused (with why) when `half` exceeds [`MAX_SPIN_US`] or a quarter of `period`.
    pub fn new(half: Duration, period: Duration) -> Result<Self, String> {
        if half.is_zero() {
            return Ok(Self::off());
        }
        if half > Duration::from_micros(MAX_SPIN_US) {
            return Err(format!("at most {MAX_SPIN_US} µs"));
        }
        if half * 4 >= period {
            return Err(format!(
                "must be less than a quarter of the wall period ({:.0} µs)",
                period.as_secs_f64() * 1e6
            ));
        }
        Ok(Self {
            half,
            period,
            ..Self::off()
        })
    }

    /// Whether it ever spins.
    pub fn is_on(&self) -> bool {
        !self.half.is_zero()
    }

    /// The window's half width (zero: off).
    pub fn half_window(&self) -> Duration {
        self.half
    }

    /// The input came at `at` (call it when one is taken): the next is due a period later.
    pub fn arrived(&self, at: Instant) {
        if self.is_on() {
            self.due.set(Some(at + self.period));
        }
    }

    /// The next input's due instant, if one is expected.
    pub fn due(&self) -> Option<Instant> {
        self.due.get()
    }

    /// Counters.
    pub fn stats(&self) -> SpinStats {
        self.stats.get()
    }

    /// The window (start, end) of the expected input.
    fn window(&self) -> Option<(Instant, Instant)> {
        let due = self.due.get()?;
        Some((due.checked_sub(self.half).unwrap_or(due), due + self.half))
    }

    /// How long the WaitSet may block from `now`: until the window opens, in whole
    /// milliseconds while two or more are left (epoll rounds its timeout up to the
    /// millisecond) with the last stretch slept here; zero inside the window; `None`: no
    /// window ahead (off, or the input is late), block as without the option.
    fn until_window(&self, now: Instant) -> Option<Duration> {
        let (start, _) = self.window()?;
        let left = start.saturating_duration_since(now);
        let whole_ms = u64::try_from(left.as_millis()).unwrap_or(u64::MAX);
        if whole_ms >= 2 {
            return Some(Duration::from_millis(whole_ms - 1));
        }
        std::thread::sleep(left);
        Some(Duration::ZERO)
    }

    /// Inside the window at `now`: polls `ready` until it is true (true) or the window
    /// ends (false: the input is late, no window until it came).
    fn spin(&self, now: Instant, mut ready: impl FnMut() -> bool) -> Option<bool> {
        let (start, end) = self.window()?;
        if now < start {
            return None;
        }
        let mut stats = self.stats.get();
        if self.counted.get() != self.due.get() {
            self.counted.set(self.due.get());
            stats.windows += 1;
        }
        let cpu_before = thread_cpu_time();
        let mut t = now;
        let got = loop {
            if t >= end {
                break false;
            }
            if ready() {
                break true;
            }
            for _ in 0..POLLS_PER_CLOCK {
                std::hint::spin_loop();
                if ready() {
                    break;
                }
            }
            std::thread::yield_now();
            t = Instant::now();
        };
        stats.spun += thread_cpu_time().saturating_sub(cpu_before);
        if got {
            stats.caught += 1;
        } else {
            stats.missed += 1;
            self.due.set(None);
        }
        self.stats.set(stats);
        Some(got)
    }
}

/// Why the callback of [`run`] is called.
#[derive(Debug)]
pub enum Wake {
    /// The WaitSet woke up for this attachment (an event, a deadline, a tick).
    Event(WaitSetAttachmentId<Ipc>),
    /// The input was seen while spinning: take it. Its event is still pending (the WaitSet
    /// takes it on its next wait, which resets the input's deadline).
    Spun,
}

/// [`run_until_stopped`] with the spin option: calls `on_wake` for every WaitSet wake-up
/// ([`Wake::Event`]) until it returns [`CallbackProgression::Stop`] or a termination
/// request (SIGINT, SIGTERM) ends the wait (an interrupted wait is retried: a pause is no
/// stop); inside `spinner`'s window it polls `ready` instead of blocking and, once that is
/// true, calls `on_wake(Wake::Spun)` at once, then yields the core (a process of the same
/// priority woken by what `on_wake` published runs before this one goes on). `on_wake` must
/// call [`Spinner::arrived`] when it takes the input. With the spinner off it is exactly
/// `run_until_stopped`.
pub fn run<F: FnMut(Wake) -> CallbackProgression>(
    waitset: &WaitSet<Ipc>,
    spinner: &Spinner,
    mut ready: impl FnMut() -> bool,
    mut on_wake: F,
) -> Result<WaitSetRunResult, WaitSetRunError> {
    if !spinner.is_on() {
        return run_until_stopped(waitset, |id| on_wake(Wake::Event(id)));
    }
    loop {
        let now = Instant::now();
        let timeout = match spinner.spin(now, &mut ready) {
            Some(true) => {
                if let CallbackProgression::Stop = on_wake(Wake::Spun) {
                    return Ok(WaitSetRunResult::StopRequest);
                }
                std::thread::yield_now();
                continue;
            }
            Some(false) => Duration::MAX,
            None => spinner.until_window(now).unwrap_or(Duration::MAX),
        };
        match waitset.wait_and_process_once_with_timeout(|id| on_wake(Wake::Event(id)), timeout)? {
            // A signal that is no stop request (SIGCONT after a pause): go on.
            WaitSetRunResult::AllEventsHandled | WaitSetRunResult::Interrupt => {}
            other => return Ok(other),
        }
    }
}

/// The calling thread's CPU time so far (`CLOCK_THREAD_CPUTIME_ID`; zero where the clock
/// fails). One system call, no allocation: it brackets every spin window.
fn thread_cpu_time() -> Duration {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec through a pointer to a local that outlives
    // the call.
    if unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) } != 0 {
        return Duration::ZERO;
    }
    Duration::new(
        u64::try_from(ts.tv_sec).unwrap_or(0),
        u32::try_from(ts.tv_nsec).unwrap_or(0),
    )
}

/// This process's CPU time so far (user + system, all threads; `/proc/self/schedstat`,
/// nanoseconds), `None` where the kernel does not say.
pub fn cpu_time() -> Option<Duration> {
    let text = std::fs::read_to_string("/proc/self/schedstat").ok()?;
    let ns: u64 = text.split_whitespace().next()?.parse().ok()?;
    Some(Duration::from_nanos(ns))
}

/// One line for a stopping process: what the spinner did and the CPU the process used
/// over `wall` (its run time), e.g. for the log.
pub fn report(spinner: &Spinner, wall: Duration) -> String {
    let cpu = match cpu_time() {
        Some(c) => format!(
            "CPU {:.3} s over {:.1} s ({:.1} % of a core)",
            c.as_secs_f64(),
            wall.as_secs_f64(),
            100.0 * c.as_secs_f64() / wall.as_secs_f64().max(1e-9)
        ),
        None => "CPU time unknown".into(),
    };
    if spinner.is_on() {
        format!(
            "spin ±{} µs: {}; {cpu}",
            spinner.half_window().as_micros(),
            spinner.stats()
        )
    } else {
        format!("spin off; {cpu}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_window_is_validated() {
        let p = Duration::from_millis(25);
        assert!(!SpinArgs::default().spinner(p).unwrap().is_on());
        assert!(SpinArgs { spin_us: 200 }.spinner(p).unwrap().is_on());
        for bad in [MAX_SPIN_US + 1, 6_250, 1_000_000] {
            let e = SpinArgs { spin_us: bad }
                .spinner(p)
                .unwrap_err()
                .to_string();
            assert!(e.starts_with(&format!("--spin-us {bad}: ")), "{e}");
        }
    }

    #[test]
    fn it_spins_only_inside_the_window_and_at_most_to_its_end() {
        let half = Duration::from_millis(2);
        let s = Spinner::new(half, Duration::from_millis(50)).unwrap();
        let t0 = Instant::now();
        // Nothing expected yet: no window.
        assert_eq!(s.spin(t0, || true), None);
        s.arrived(t0);
        let due = t0 + Duration::from_millis(50);
        assert_eq!(s.due(), Some(due));
        // Before the window: block, in whole milliseconds.
        assert_eq!(
            s.until_window(t0 + Duration::from_micros(10_500)),
            Some(Duration::from_millis(36))
        );
        assert_eq!(s.spin(t0 + Duration::from_millis(10), || true), None);
        // Inside it: an input that is there is caught at once.
        assert_eq!(s.spin(due - half, || true), Some(true));
        // One that never comes: spun to the window's end, not beyond, then no window.
        let started = Instant::now();
        s.arrived(started - Duration::from_millis(50));
        assert_eq!(s.spin(started, || false), Some(false));
        let spun = started.elapsed();
        assert!(spun >= half, "{spun:?}");
        assert!(spun < Duration::from_secs(1), "{spun:?}");
        assert_eq!(s.due(), None);
        assert_eq!(s.until_window(Instant::now()), None);
        let stats = s.stats();
        assert_eq!((stats.windows, stats.caught, stats.missed), (2, 1, 1));
        // CPU time: at most the wall time spun (less where the yields gave the core away).
        assert!(
            !stats.spun.is_zero() && stats.spun <= spun + Duration::from_millis(1),
            "{stats:?}"
        );
    }

    #[test]
    fn off_never_spins() {
        let s = Spinner::off();
        s.arrived(Instant::now());
        assert_eq!(s.due(), None);
        assert_eq!(s.spin(Instant::now(), || true), None);
        assert!(report(&s, Duration::from_secs(1)).starts_with("spin off"));
    }
}
