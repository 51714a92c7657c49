//! The real-time detector worker: a thread that takes the newest frame offered to it from a one-frame
//! mailbox ([`LatestSlot`]: a newer offer replaces a waiting one) and sends its answers back through a
//! bounded channel, which the frame loop polls without waiting. The thread catches a panic of the
//! detector, keeps the answer's boxes inside the frame ([`sanitize_detections`]), and says which
//! inference is in progress since when, so that the frame loop can tell a hung detector.

use super::detectors::DetectorSource;
use super::faults::sanitize_detections;
use crate::error::{Error, Result};
use crate::types::Detection;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::mpsc::{Receiver, RecvTimeoutError, TryRecvError, sync_channel};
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

/// A frame offered to the detector (its image only when the detector reads pixels) and the frame's size,
/// to keep the answer's boxes inside it.
struct Job {
    frame: usize,
    image: Option<Arc<image::RgbImage>>,
    size: (u32, u32),
}

/// What an inference gave.
pub(crate) enum Outcome {
    /// Boxes, after [`sanitize_detections`].
    Boxes(Vec<Detection>),
    /// The detector's error.
    Failed(Error),
    /// The detector panicked, with the panic's message; the thread ends after sending this.
    Panicked(String),
}

/// The detector's answer for a frame.
pub(crate) struct Answer {
    /// The frame the detector looked at.
    pub frame: usize,
    /// What it gave.
    pub outcome: Outcome,
    /// Boxes [`sanitize_detections`] dropped and clipped.
    pub dropped: usize,
    /// See `dropped`.
    pub clipped: usize,
    /// The inference's time (padding included), ms.
    pub ms: f64,
}

/// How [`DetectorWorker::close`] ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Closed {
    /// The thread finished.
    Joined,
    /// The thread had died of a panic that was not caught (in the detector's `Drop`, say).
    Died,
    /// The thread was still in an inference when the wait ran out: it is left behind, detached.
    Detached,
}

/// The inference in progress: its frame and start.
type Busy = Mutex<Option<(usize, Instant)>>;

/// The detector thread, its mailbox and its answers.
pub(crate) struct DetectorWorker {
    slot: Arc<LatestSlot<Job>>,
    answers: Receiver<Answer>,
    busy: Arc<Busy>,
    thread: JoinHandle<()>,
}

/// The message of a caught panic.
fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        s.to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "a panic without a message".into()
    }
}

impl DetectorWorker {
    /// Starts the thread. With `pad_ms`, every inference takes at least that long (the thread sleeps the
    /// rest), to stand in for a slow detector with a detection file.
    ///
    /// A panic in the detector is caught in the thread and sent as [`Outcome::Panicked`]; the thread then
    /// ends and drops the detector, whose state a panic may have left half-changed.
    pub fn spawn(detector: Box<dyn DetectorSource>, pad_ms: Option<f64>) -> Result<Self> {
        let slot = Arc::new(LatestSlot::<Job>::new());
        let busy = Arc::new(Busy::new(None));
        let (tx, answers) = sync_channel::<Answer>(4);
        let thread = {
            let slot = slot.clone();
            let busy = busy.clone();
            let mut detector = detector;
            std::thread::Builder::new()
                .name("kestrel-detector".into())
                .spawn(move || {
                    let empty = image::RgbImage::new(0, 0);
                    while let Some(job) = slot.take() {
                        let t0 = Instant::now();
                        *busy.lock().unwrap_or_else(|e| e.into_inner()) = Some((job.frame, t0));
                        let img = job.image.as_deref().unwrap_or(&empty);
                        let res =
                            catch_unwind(AssertUnwindSafe(|| detector.detect(job.frame, img)));
                        if let Some(ms) = pad_ms {
                            let target = t0 + Duration::from_secs_f64(ms / 1000.0);
                            let now = Instant::now();
                            if target > now {
                                std::thread::sleep(target - now);
                            }
                        }
                        let (mut dropped, mut clipped) = (0, 0);
                        let outcome = match res {
                            Ok(Ok(mut dets)) => {
                                let (w, h) = job.size;
                                (dropped, clipped) =
                                    sanitize_detections(&mut dets, w as f64, h as f64);
                                Outcome::Boxes(dets)
                            }
                            Ok(Err(e)) => Outcome::Failed(e),
                            Err(p) => Outcome::Panicked(panic_message(p.as_ref())),
                        };
                        let ms = t0.elapsed().as_secs_f64() * 1000.0;
                        *busy.lock().unwrap_or_else(|e| e.into_inner()) = None;
                        let panicked = matches!(outcome, Outcome::Panicked(_));
                        let answer = Answer {
                            frame: job.frame,
                            outcome,
                            dropped,
                            clipped,
                            ms,
                        };
                        if tx.send(answer).is_err() || panicked {
                            break;
                        }
                    }
                })
                .map_err(|e| Error::caused("cannot start the detector thread", e))?
        };
        Ok(DetectorWorker {
            slot,
            answers,
            busy,
            thread,
        })
    }

    /// Offers frame `frame` (of `size` pixels); returns the frame it replaced in the mailbox, which the
    /// detector will never take.
    pub fn offer(
        &self,
        frame: usize,
        size: (u32, u32),
        image: Option<Arc<image::RgbImage>>,
    ) -> Option<usize> {
        self.slot
            .put(Job { frame, image, size })
            .map(|old| old.frame)
    }

    /// The inference in progress: its frame and how long it has run.
    pub fn in_progress(&self) -> Option<(usize, Duration)> {
        self.busy
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .map(|(f, t)| (f, t.elapsed()))
    }

    /// The next answer if one is in.
    pub fn try_recv(&self) -> std::result::Result<Answer, TryRecvError> {
        self.answers.try_recv()
    }

    /// The next answer, waiting at most `timeout`.
    pub fn recv_timeout(&self, timeout: Duration) -> std::result::Result<Answer, RecvTimeoutError> {
        self.answers.recv_timeout(timeout)
    }

    /// Stops the thread: it ends after the inference in hand, whose answer (with any others not yet
    /// received) is returned. Waits at most `wait` for that; a thread still in an inference then (a hung
    /// detector) is left behind, detached: it holds its detector and the frame it was given until the
    /// inference returns, if ever, and then ends at once (its answer has nowhere to go) and drops them.
    /// A process that exits first ends it.
    pub fn close(self, wait: Duration) -> (Closed, Vec<Answer>) {
        self.slot.close();
        let end = Instant::now() + wait;
        let mut late = Vec::new();
        loop {
            let left = end.saturating_duration_since(Instant::now());
            match self.answers.recv_timeout(left) {
                Ok(a) => late.push(a),
                Err(RecvTimeoutError::Disconnected) => break,
                Err(RecvTimeoutError::Timeout) => return (Closed::Detached, late),
            }
        }
        let closed = if self.thread.join().is_ok() {
            Closed::Joined
        } else {
            Closed::Died
        };
        (closed, late)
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
