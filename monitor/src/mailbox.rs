//! A bounded hand-off between the real-time scoring thread and a worker thread (the predictor,
//! the incident writer) on which the real-time side never waits.
//!
//! Why not a channel: crossbeam's bounded channel (and std's, which is the same code) is
//! lock-free, but a `try_send` or `try_recv` that finds the other side half-way through its own
//! operation spins until that side finishes. The worker runs at normal priority; the scoring
//! thread runs SCHED_FIFO. A worker preempted in that window cannot run again on the core the
//! spinning FIFO thread holds, so the scoring loop spun for 80-110 ms on the CPU and published
//! no heartbeat: the SCHED_FIFO soaks' false dead-man halts. Here the real-time side only ever
//! `try_lock`s: if the worker holds the lock (briefly, to put or take one item), the real-time
//! side gives up for this pass (the request is skipped, the result is taken next pass). The
//! worker side may block; it runs at normal priority.

use std::collections::VecDeque;
use std::sync::{Condvar, Mutex, TryLockError};

/// A bounded queue of `T` between one real-time thread and one worker.
#[derive(Debug)]
pub struct Mailbox<T> {
    state: Mutex<State<T>>,
    ready: Condvar,
}

#[derive(Debug)]
struct State<T> {
    items: VecDeque<T>,
    capacity: usize,
    closed: bool,
}

impl<T> Mailbox<T> {
    /// A mailbox of `capacity` items (allocated once, here).
    pub fn new(capacity: usize) -> Self {
        Self {
            state: Mutex::new(State {
                items: VecDeque::with_capacity(capacity),
                capacity,
                closed: false,
            }),
            ready: Condvar::new(),
        }
    }

    fn try_state(&self) -> Option<std::sync::MutexGuard<'_, State<T>>> {
        match self.state.try_lock() {
            Ok(g) => Some(g),
            // A panicked worker left the lock poisoned: the data is still a plain queue.
            Err(TryLockError::Poisoned(p)) => Some(p.into_inner()),
            Err(TryLockError::WouldBlock) => None,
        }
    }

    fn state(&self) -> std::sync::MutexGuard<'_, State<T>> {
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Real-time side: hands `item` over unless the mailbox is full or busy this instant; never
    /// waits. Gives the item back when it was not taken.
    pub fn try_put(&self, item: T) -> Result<(), T> {
        let Some(mut s) = self.try_state() else {
            return Err(item);
        };
        if s.closed || s.items.len() == s.capacity {
            return Err(item);
        }
        s.items.push_back(item);
        drop(s);
        self.ready.notify_one();
        Ok(())
    }

    /// Real-time side: the oldest item, if there is one and the mailbox is not busy this
    /// instant; never waits.
    pub fn try_take(&self) -> Option<T> {
        self.try_state()?.items.pop_front()
    }

    /// Worker side: puts `item`, waiting for the lock (not for room): a full mailbox drops it.
    /// Returns whether it was kept.
    pub fn put(&self, item: T) -> bool {
        let mut s = self.state();
        if s.closed || s.items.len() == s.capacity {
            return false;
        }
        s.items.push_back(item);
        true
    }

    /// Worker side: waits for the next item; `None` once the mailbox is closed and empty.
    pub fn take(&self) -> Option<T> {
        let mut s = self.state();
        loop {
            if let Some(item) = s.items.pop_front() {
                return Some(item);
            }
            if s.closed {
                return None;
            }
            s = self.ready.wait(s).unwrap_or_else(|p| p.into_inner());
        }
    }

    /// Closes the mailbox: the worker takes what is left, then `take` returns `None`. Waits for
    /// the lock (call it when stopping, not on the real-time path).
    pub fn close(&self) {
        self.state().closed = true;
        self.ready.notify_all();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    #[test]
    fn items_pass_in_order_up_to_the_capacity_and_close_ends_the_worker() {
        let m = Arc::new(Mailbox::new(2));
        assert_eq!(m.try_put(1), Ok(()));
        assert_eq!(m.try_put(2), Ok(()));
        assert_eq!(m.try_put(3), Err(3), "full");
        let worker = {
            let m = Arc::clone(&m);
            std::thread::spawn(move || {
                let mut got = Vec::new();
                while let Some(v) = m.take() {
                    got.push(v);
                }
                got
            })
        };
        std::thread::sleep(std::time::Duration::from_millis(20));
        assert_eq!(m.try_put(4), Ok(()));
        std::thread::sleep(std::time::Duration::from_millis(20));
        m.close();
        assert_eq!(worker.join().unwrap(), vec![1, 2, 4]);
        assert_eq!(m.try_put(5), Err(5), "closed");
    }

    #[test]
    fn the_real_time_side_gives_up_instead_of_waiting_while_the_worker_holds_the_lock() {
        let m = Mailbox::new(4);
        assert!(m.put(7));
        let held = m.state();
        let t0 = std::time::Instant::now();
        assert_eq!(m.try_put(8), Err(8));
        assert_eq!(m.try_take(), None);
        assert!(t0.elapsed() < std::time::Duration::from_millis(50));
        drop(held);
        assert_eq!(m.try_take(), Some(7));
    }
}
