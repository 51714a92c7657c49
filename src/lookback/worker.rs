//! The real-time detector worker: a thread that takes the newest frame offered to it from a one-frame
//! mailbox ([`LatestSlot`]: a newer offer replaces a waiting one) and sends its answers back through a
//! bounded channel, which the frame loop polls without waiting.

use super::detectors::DetectorSource;
use crate::error::{Error, Result};
use crate::types::Detection;
use std::sync::mpsc::{Receiver, RecvError, RecvTimeoutError, TryRecvError, sync_channel};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// A one-frame mailbox: `put` replaces what is waiting and returns it (the detector always takes the
/// newest frame), `take` blocks until a frame or `close`.
struct LatestSlot<T> {
    state: Mutex<(Option<T>, bool)>,
    ready: Condvar,
}

impl<T> LatestSlot<T> {
    fn new() -> Self {
        LatestSlot {
            state: Mutex::new((None, false)),
            ready: Condvar::new(),
        }
    }
    fn put(&self, v: T) -> Option<T> {
        let mut s = self.state.lock().unwrap_or_else(|e| e.into_inner());
        let old = s.0.replace(v);
        self.ready.notify_one();
        old
    }
    fn take(&self) -> Option<T> {
        let mut s = self.state.lock().unwrap_or_else(|e| e.into_inner());
        loop {
            if let Some(v) = s.0.take() {
                return Some(v);
            }
            if s.1 {
                return None;
            }
            s = self.ready.wait(s).unwrap_or_else(|e| e.into_inner());
        }
    }
    fn close(&self) {
        let mut s = self.state.lock().unwrap_or_else(|e| e.into_inner());
        s.1 = true;
        s.0 = None;
        self.ready.notify_all();
    }
}

/// A frame offered to the detector (its image only when the detector reads pixels).
struct Job {
    frame: usize,
    image: Option<Arc<image::RgbImage>>,
}

/// The detector's answer for a frame.
pub(crate) type Answer = (usize, Result<Vec<Detection>>);

/// The detector thread, its mailbox and its answers.
pub(crate) struct DetectorWorker {
    slot: Arc<LatestSlot<Job>>,
    answers: Receiver<Answer>,
    thread: JoinHandle<()>,
}

impl DetectorWorker {
    /// Starts the thread. With `pad_ms`, every inference takes at least that long (the thread sleeps the
    /// rest), to stand in for a slow detector with a detection file.
    pub fn spawn(detector: Box<dyn DetectorSource>, pad_ms: Option<f64>) -> Result<Self> {
        let slot = Arc::new(LatestSlot::<Job>::new());
        let (tx, answers) = sync_channel::<Answer>(4);
        let thread = {
            let slot = slot.clone();
            let mut detector = detector;
            std::thread::Builder::new()
                .name("kestrel-detector".into())
                .spawn(move || {
                    let empty = image::RgbImage::new(0, 0);
                    while let Some(job) = slot.take() {
                        let t0 = Instant::now();
                        let img = job.image.as_deref().unwrap_or(&empty);
                        let res = detector.detect(job.frame, img);
                        if let Some(ms) = pad_ms {
                            let target = t0 + Duration::from_secs_f64(ms / 1000.0);
                            let now = Instant::now();
                            if target > now {
                                std::thread::sleep(target - now);
                            }
                        }
                        if tx.send((job.frame, res)).is_err() {
                            break;
                        }
                    }
                })
                .map_err(|e| Error::caused("cannot start the detector thread", e))?
        };
        Ok(DetectorWorker {
            slot,
            answers,
            thread,
        })
    }

    /// Offers frame `frame`; returns the frame it replaced in the mailbox, which the detector will never
    /// take.
    pub fn offer(&self, frame: usize, image: Option<Arc<image::RgbImage>>) -> Option<usize> {
        self.slot.put(Job { frame, image }).map(|old| old.frame)
    }

    /// The next answer, waiting for it.
    pub fn recv(&self) -> std::result::Result<Answer, RecvError> {
        self.answers.recv()
    }

    /// The next answer if one is in.
    pub fn try_recv(&self) -> std::result::Result<Answer, TryRecvError> {
        self.answers.try_recv()
    }

    /// The next answer, waiting at most `timeout`.
    pub fn recv_timeout(&self, timeout: Duration) -> std::result::Result<Answer, RecvTimeoutError> {
        self.answers.recv_timeout(timeout)
    }

    /// Stops the thread (after the inference in hand) and waits for it; `false` when it panicked.
    pub fn close(self) -> bool {
        self.slot.close();
        drop(self.answers);
        self.thread.join().is_ok()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mailbox_holds_the_newest_offer() {
        let slot = LatestSlot::new();
        assert_eq!(slot.put(1), None);
        assert_eq!(slot.put(2), Some(1));
        assert_eq!(slot.take(), Some(2));
        slot.close();
        assert_eq!(slot.take(), None);
    }
}
