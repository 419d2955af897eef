//! Running as a service: systemd readiness and watchdog (`Type=notify`, `WatchdogSec=`), and the
//! real-time settings a daemon applies to itself when asked (environment variables, which the
//! unit files set) and permitted: memory locking, SCHED_FIFO priority, CPU affinity.
//!
//! Outside systemd (no `NOTIFY_SOCKET`) every notification is a no-op. The watchdog is fed at
//! half its interval from the caller's main loop: a loop that hangs stops feeding it, and systemd
//! kills and restarts the service. Feeding is a time comparison per call and one datagram per
//! half interval; nothing per tick allocates.

use std::time::Duration;

use sd_notify::NotifyState;
use tracing::{info, warn};

use crate::time::monotonic_ns;

/// The daemon's side of systemd's notification protocol.
#[derive(Debug)]
pub struct ServiceNotifier {
    under_systemd: bool,
    watchdog_half_ns: Option<u64>,
    next_feed_ns: u64,
}

impl ServiceNotifier {
    /// Reads the service environment once (`NOTIFY_SOCKET`, `WATCHDOG_USEC`).
    pub fn from_env() -> Self {
        let under_systemd = std::env::var_os("NOTIFY_SOCKET").is_some();
        let watchdog_half_ns = sd_notify::watchdog_enabled()
            .map(|d: Duration| (d.as_nanos() / 2).min(u64::MAX as u128) as u64);
        Self {
            under_systemd,
            watchdog_half_ns,
            next_feed_ns: 0,
        }
    }

    /// Whether systemd supervises this process.
    pub fn under_systemd(&self) -> bool {
        self.under_systemd
    }

    /// Tells systemd the service is ready (its ports are open), with a status line.
    pub fn ready(&mut self, status: &str) {
        if !self.under_systemd {
            return;
        }
        if let Err(e) = sd_notify::notify(&[NotifyState::Ready, NotifyState::Status(status)]) {
            warn!("could not notify systemd of readiness: {e}");
        } else {
            info!(
                watchdog_ms = self.watchdog_half_ns.map(|h| 2 * h / 1_000_000),
                "told systemd the service is ready"
            );
        }
        self.next_feed_ns = monotonic_ns();
    }

    /// Feeds the watchdog if half its interval has passed; call from the main loop, only when
    /// the loop is healthy.
    pub fn feed(&mut self) {
        let Some(half) = self.watchdog_half_ns else {
            return;
        };
        let now = monotonic_ns();
        if now < self.next_feed_ns {
            return;
        }
        self.next_feed_ns = now + half;
        let _ = sd_notify::notify(&[NotifyState::Watchdog]);
    }

    /// Tells systemd a new status line (`STATUS=`, what `systemctl status` shows). Call at a
    /// low rate (the line is formatted and sent as one datagram): never per tick.
    pub fn status(&self, line: &str) {
        if self.under_systemd {
            let _ = sd_notify::notify(&[NotifyState::Status(line)]);
        }
    }

    /// Tells systemd the service is stopping.
    pub fn stopping(&self) {
        if self.under_systemd {
            let _ = sd_notify::notify(&[NotifyState::Stopping]);
        }
    }
}

/// Environment variable that asks a daemon to lock its memory (the unit files set it).
pub const LOCK_MEMORY_ENV: &str = "SABIR_LOCK_MEMORY";

/// Locks the process's memory (current and future, `mlockall`) so the 2 kHz path never
/// page-faults, when asked (`SABIR_LOCK_MEMORY=1`) and permitted: only with an unlimited
/// `RLIMIT_MEMLOCK` (`LimitMEMLOCK=infinity`), because with a finite limit every later
/// allocation beyond it would fail. Otherwise says why once and carries on. Returns whether
/// memory is locked.
pub fn lock_memory_if_requested() -> bool {
    if std::env::var(LOCK_MEMORY_ENV).as_deref() != Ok("1") {
        return false;
    }
    let mut limit = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: getrlimit writes the struct it is given.
    let r = unsafe { libc::getrlimit(libc::RLIMIT_MEMLOCK, &mut limit) };
    if r != 0 || limit.rlim_cur != libc::RLIM_INFINITY {
        warn!(
            "{LOCK_MEMORY_ENV}=1 but RLIMIT_MEMLOCK is not unlimited: memory not locked (set LimitMEMLOCK=infinity)"
        );
        return false;
    }
    // SAFETY: mlockall has no memory-safety preconditions; it only changes paging.
    if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0 {
        info!("memory locked (mlockall)");
        true
    } else {
        let e = std::io::Error::last_os_error();
        warn!("memory not locked ({e}): running without it");
        false
    }
}

/// Environment variable with a SCHED_FIFO priority (1–99) for the daemon's main thread.
pub const RT_PRIORITY_ENV: &str = "SABIR_RT_PRIORITY";
/// Environment variable with the CPUs the daemon may run on, e.g. `1` or `0,2-3`.
pub const CPU_AFFINITY_ENV: &str = "SABIR_CPU_AFFINITY";

/// Parses a CPU list such as `1`, `0,2` or `0-3,6`.
pub fn parse_cpu_list(text: &str) -> Option<Vec<usize>> {
    let mut cpus = Vec::new();
    for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        match part.split_once('-') {
            Some((a, b)) => {
                let (a, b): (usize, usize) = (a.trim().parse().ok()?, b.trim().parse().ok()?);
                if a > b || b >= libc::CPU_SETSIZE as usize {
                    return None;
                }
                cpus.extend(a..=b);
            }
            None => {
                let c: usize = part.parse().ok()?;
                if c >= libc::CPU_SETSIZE as usize {
                    return None;
                }
                cpus.push(c);
            }
        }
    }
    (!cpus.is_empty()).then_some(cpus)
}

/// Applies the real-time settings the environment asks for, each only when permitted, saying
/// once what could not be done and carrying on: memory locking ([`lock_memory_if_requested`]),
/// SCHED_FIFO at `SABIR_RT_PRIORITY`, and CPU affinity `SABIR_CPU_AFFINITY`. Call once at
/// start-up, from the thread that runs the 2 kHz loop (scheduling is per thread).
pub fn apply_realtime_settings() {
    lock_memory_if_requested();
    if let Ok(text) = std::env::var(RT_PRIORITY_ENV) {
        match text.trim().parse::<i32>() {
            Ok(priority) if (1..=99).contains(&priority) => {
                let param = libc::sched_param {
                    sched_priority: priority,
                };
                // SAFETY: sched_setscheduler reads the parameter struct; pid 0 is this thread.
                if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } == 0 {
                    info!(priority, "running SCHED_FIFO");
                } else {
                    let e = std::io::Error::last_os_error();
                    warn!(
                        "{RT_PRIORITY_ENV}={priority}: SCHED_FIFO not permitted ({e}); running with the default scheduler"
                    );
                }
            }
            _ => warn!("{RT_PRIORITY_ENV}={text:?} is not a priority in 1..=99; ignored"),
        }
    }
    if let Ok(text) = std::env::var(CPU_AFFINITY_ENV) {
        match parse_cpu_list(&text) {
            Some(cpus) => {
                // SAFETY: a zeroed cpu_set_t is the empty set; CPU_SET writes within it.
                let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
                for &c in &cpus {
                    unsafe { libc::CPU_SET(c, &mut set) };
                }
                // SAFETY: the set is a valid cpu_set_t of the size passed.
                let r = unsafe {
                    libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
                };
                if r == 0 {
                    info!(?cpus, "CPU affinity set");
                } else {
                    let e = std::io::Error::last_os_error();
                    warn!("{CPU_AFFINITY_ENV}={text}: affinity not set ({e}); running on any CPU");
                }
            }
            None => {
                warn!("{CPU_AFFINITY_ENV}={text:?} is not a CPU list such as 1 or 0,2-3; ignored")
            }
        }
    }
    // Said once at start: without real-time scheduling, host load can delay a 2 kHz loop by tens
    // of milliseconds (the units ask systemd for SCHED_FIFO; outside them, SABIR_RT_PRIORITY).
    // SAFETY: sched_getscheduler only reads this thread's policy.
    let policy = unsafe { libc::sched_getscheduler(0) };
    if policy != libc::SCHED_FIFO && policy != libc::SCHED_RR {
        warn!(
            "running without real-time priority: host load can stall this loop (the systemd units run it SCHED_FIFO; elsewhere set {RT_PRIORITY_ENV}=1..99 where permitted)"
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outside_systemd_notifications_are_silent_no_ops() {
        // The test runner is not a notify service.
        if std::env::var_os("NOTIFY_SOCKET").is_some() {
            return;
        }
        let mut n = ServiceNotifier::from_env();
        assert!(!n.under_systemd());
        n.ready("ready");
        n.feed();
        n.stopping();
    }

    #[test]
    fn cpu_lists_parse_and_bad_ones_are_refused() {
        assert_eq!(parse_cpu_list("1"), Some(vec![1]));
        assert_eq!(parse_cpu_list("0,2-4"), Some(vec![0, 2, 3, 4]));
        assert_eq!(parse_cpu_list("3-1"), None);
        assert_eq!(parse_cpu_list("x"), None);
        assert_eq!(parse_cpu_list(""), None);
        assert_eq!(parse_cpu_list("99999"), None);
    }

    #[test]
    fn the_watchdog_is_fed_at_half_its_interval() {
        let mut n = ServiceNotifier {
            under_systemd: false,
            watchdog_half_ns: Some(1_000_000_000),
            next_feed_ns: 0,
        };
        n.feed();
        let next = n.next_feed_ns;
        assert!(
            next > monotonic_ns(),
            "the next feed is half an interval away"
        );
        n.feed();
        assert_eq!(n.next_feed_ns, next, "not fed again before then");
    }
}
