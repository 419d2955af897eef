//! A thread of the bridge's own that runs until told to stop. The command desk, the robot
//! report and the metrics endpoint each serve on one, so that what they wait on (the
//! controller, a scraper) never holds up the bridge's loop; dropping the [`Worker`] stops its
//! thread and waits for it.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;

/// A named thread and the flag that tells it to stop.
pub struct Worker {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Worker {
    /// Starts thread `name` running `body`, which is handed the stop flag and returns soon
    /// after the flag is set.
    pub fn spawn(
        name: &str,
        body: impl FnOnce(&AtomicBool) + Send + 'static,
    ) -> std::io::Result<Self> {
        let stop = Arc::new(AtomicBool::new(false));
        let stopping = Arc::clone(&stop);
        let thread = std::thread::Builder::new()
            .name(name.to_owned())
            .spawn(move || body(&stopping))?;
        Ok(Self {
            stop,
            thread: Some(thread),
        })
    }

    /// Sets the stop flag without waiting (for an owner that must then wake the thread).
    pub fn signal(&self) {
        self.stop.store(true, Ordering::Release);
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        self.signal();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn dropping_stops_the_thread_and_waits_for_it() {
        let done = Arc::new(AtomicBool::new(false));
        let seen = Arc::clone(&done);
        let w = Worker::spawn("test-worker", move |stop| {
            while !stop.load(Ordering::Acquire) {
                std::thread::sleep(Duration::from_millis(1));
            }
            seen.store(true, Ordering::Release);
        })
        .unwrap();
        drop(w);
        assert!(done.load(Ordering::Acquire), "the thread had not ended");
    }
}
