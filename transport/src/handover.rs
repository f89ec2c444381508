//! The hand-over of tick snapshots from the plant's loop to a thread that
//! serves them (XCP's slave today; any observer whose clients may be slow):
//! the plant pushes one snapshot a tick, in batches, into a bounded queue;
//! the serving thread takes the batches in order and gives the emptied
//! ones back to be filled again (no allocation per batch once the queue
//! has the batches it needs).
//!
//! What a full queue does is the caller's to say, push by push: in
//! lockstep the plant waits (nothing is lost; the waits and their time are
//! counted), in real time the batch is dropped (and counted). The queue is
//! deep enough for a serving thread that is merely late: about a second of
//! lockstep at the rates it runs at here (see [`Depth`]).

use std::sync::mpsc::{self, Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::time::{Duration, Instant};

/// How deep a hand-over is: snapshots a batch, batches in the queue.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Depth {
    pub batch: usize,
    pub batches: usize,
}

impl Depth {
    /// About a second of a lockstep run here (60,000 to 100,000 ticks/s):
    /// 64 batches of 1,024 rows (a wake-up of the serving thread per 1,024
    /// ticks: each of its turns on a CPU is one the units' do not get). In
    /// real time each tick is its own hand-over, so the 64 are 64 ms at 1 kHz.
    pub const LOCKSTEP_SECOND: Depth = Depth { batch: 1024, batches: 64 };
}

/// What the plant's side did over a run.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct HandoverStats {
    /// Snapshots not handed over because the queue was full (dropping pushes).
    pub dropped: u64,
    /// Hand-overs that found the queue full and waited, and how long in all.
    pub waits: u64,
    pub waited_s: f64,
}

/// The plant's side.
#[derive(Debug)]
pub struct Handover<T> {
    tx: Option<SyncSender<Vec<T>>>,
    recycled: Receiver<Vec<T>>,
    batch: Vec<T>,
    batch_len: usize,
    stats: HandoverStats,
}

/// The serving thread's side.
#[derive(Debug)]
pub struct Taker<T> {
    rx: Receiver<Vec<T>>,
    back: mpsc::Sender<Vec<T>>,
}

/// A hand-over of `depth`: the plant's side and the serving thread's.
pub fn handover<T>(depth: Depth) -> (Handover<T>, Taker<T>) {
    let (tx, rx) = mpsc::sync_channel(depth.batches.max(1));
    let (back, recycled) = mpsc::channel();
    let batch_len = depth.batch.max(1);
    let h =
        Handover { tx: Some(tx), recycled, batch: Vec::with_capacity(batch_len), batch_len, stats: Default::default() };
    (h, Taker { rx, back })
}

/// What [`Taker::take`] got.
#[derive(Debug, PartialEq, Eq)]
pub enum Taken<T> {
    Batch(Vec<T>),
    /// Nothing within the timeout.
    Nothing,
    /// The plant's side is gone and everything it handed over was taken.
    Closed,
}

impl<T> Handover<T> {
    /// Snapshots pushed but not handed over yet.
    pub fn pending(&self) -> usize {
        self.batch.len()
    }

    /// Whether the serving thread is still there.
    pub fn open(&self) -> bool {
        self.tx.is_some()
    }

    /// Adds this tick's snapshot; hands the batch over when it is full or
    /// when `now` (real time: every tick). With `lossless`, a full queue
    /// waits; without, the batch is dropped. `false` once the serving thread
    /// is gone (then nothing is kept).
    pub fn push(&mut self, item: T, now: bool, lossless: bool) -> bool {
        if self.tx.is_none() {
            return false;
        }
        self.batch.push(item);
        if now || self.batch.len() >= self.batch_len {
            return self.flush(lossless);
        }
        true
    }

    /// Hands over what is pushed. `false` once the serving thread is gone.
    pub fn flush(&mut self, lossless: bool) -> bool {
        let Some(tx) = &self.tx else { return false };
        if self.batch.is_empty() {
            return true;
        }
        let next = self.recycled.try_recv().unwrap_or_else(|_| Vec::with_capacity(self.batch_len));
        let batch = std::mem::replace(&mut self.batch, next);
        let n = batch.len() as u64;
        let sent = match tx.try_send(batch) {
            Err(TrySendError::Full(b)) if lossless => {
                self.stats.waits += 1;
                let t0 = Instant::now();
                let r = tx.send(b).is_ok();
                self.stats.waited_s += t0.elapsed().as_secs_f64();
                r
            }
            Err(TrySendError::Full(_)) => {
                self.stats.dropped += n;
                true
            }
            Err(TrySendError::Disconnected(_)) => false,
            Ok(()) => true,
        };
        if !sent {
            self.tx = None;
        }
        sent
    }

    /// Closes the plant's side (the serving thread takes what is queued,
    /// then sees [`Taken::Closed`]) and says what it did.
    pub fn close(&mut self, lossless: bool) -> HandoverStats {
        self.flush(lossless);
        self.tx = None;
        self.stats
    }
}

impl<T> Taker<T> {
    /// The next batch, in the order pushed, waiting at most `timeout`.
    pub fn take(&self, timeout: Duration) -> Taken<T> {
        match self.rx.recv_timeout(timeout) {
            Ok(b) => Taken::Batch(b),
            Err(RecvTimeoutError::Timeout) => Taken::Nothing,
            Err(RecvTimeoutError::Disconnected) => Taken::Closed,
        }
    }

    /// The next batch if one is there now.
    pub fn try_take(&self) -> Option<Vec<T>> {
        self.rx.try_recv().ok()
    }

    /// An emptied batch, to be filled again.
    pub fn give_back(&self, mut batch: Vec<T>) {
        batch.clear();
        let _ = self.back.send(batch);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SMALL: Depth = Depth { batch: 4, batches: 2 };

    #[test]
    fn every_snapshot_arrives_once_in_order_and_batches_are_reused() {
        let (mut h, t) = handover::<u64>(SMALL);
        let server = std::thread::spawn(move || {
            let mut got = Vec::new();
            loop {
                match t.take(Duration::from_millis(100)) {
                    Taken::Batch(b) => {
                        got.extend_from_slice(&b);
                        t.give_back(b);
                    }
                    Taken::Nothing => {}
                    Taken::Closed => return got,
                }
            }
        });
        for k in 0..10_000 {
            assert!(h.push(k, false, true));
        }
        let s = h.close(true);
        assert_eq!(s.dropped, 0);
        assert_eq!(server.join().unwrap(), (0..10_000).collect::<Vec<u64>>());
    }

    #[test]
    fn a_full_queue_waits_when_lossless_and_drops_otherwise_counting_both() {
        let (mut h, t) = handover::<u64>(SMALL);
        // nobody takes: two batches fill the queue
        for k in 0..8 {
            assert!(h.push(k, false, false));
        }
        assert!(h.push(8, true, false), "a dropping push never waits");
        assert_eq!(h.stats.dropped, 1);
        // a lossless push into the full queue waits until a batch is taken
        let taker = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(50));
            let first = t.try_take().unwrap();
            (first, t)
        });
        for k in 9..13 {
            assert!(h.push(k, false, true));
        }
        let (first, t) = taker.join().unwrap();
        assert_eq!(first, vec![0, 1, 2, 3]);
        assert_eq!(h.stats.waits, 1);
        assert!(h.stats.waited_s >= 0.03, "{}", h.stats.waited_s);
        let s = h.close(true);
        let rest: Vec<u64> = std::iter::from_fn(|| t.try_take()).flatten().collect();
        assert_eq!(rest, vec![4, 5, 6, 7, 9, 10, 11, 12], "dropped 8 only, the rest in order");
        assert_eq!((s.dropped, s.waits), (1, 1));
    }

    #[test]
    fn a_gone_server_ends_the_hand_over_without_waiting() {
        let (mut h, t) = handover::<u64>(SMALL);
        drop(t);
        assert!(!h.push(1, true, true));
        assert!(!h.open());
        assert!(!h.push(2, true, true));
    }
}
