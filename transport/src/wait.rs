//! How a unit waits: for a frame in lockstep (poll, yielding the CPU, for
//! the spin time, then block on the event in slices), for a frame until a
//! real-time deadline, and until an instant. Every wait checks for a
//! termination request and gives up after its stall timeout.
//!
//! Publish first, then notify; after a wake-up, drain every queue (events
//! coalesce: a notification may stand for several samples).

use std::time::{Duration, Instant};

use iceoryx2::node::Node;
use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::prelude::*;

use crate::NetError;
use crate::run::WaitStrategy;
use crate::service::END_EVENT;

/// How long one blocking wait lasts before the waiter checks for a
/// termination request and its stall timeout.
const WAIT_SLICE: Duration = Duration::from_millis(50);

/// What a wait ended with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Waited {
    Ready,
    /// The run is over (the plant's end event).
    End,
    /// Nothing came for the stall timeout: this long.
    Stalled(Duration),
}

/// Whether SIGINT or SIGTERM asked this process to end.
pub fn terminating<S: Service>(node: &Node<S>) -> bool {
    node.wait(Duration::ZERO).is_err()
}

/// Waits until `ready` holds: polls (yielding) for the spin time, then
/// blocks on the listener in slices, checking for a termination request and
/// the stall timeout between slices. With `busy_poll` it polls without
/// yielding or blocking (and still checks both, every few thousand polls).
/// A stall is the caller's to name (it knows what it waited for).
pub fn wait_until<S: Service>(
    node: &Node<S>,
    listener: &Listener<S>,
    wait: &WaitStrategy,
    stall: Duration,
    mut ready: impl FnMut() -> Result<bool, NetError>,
) -> Result<Waited, NetError> {
    if ready()? {
        return Ok(Waited::Ready);
    }
    let start = Instant::now();
    if wait.busy_poll {
        let mut n: u32 = 0;
        loop {
            std::hint::spin_loop();
            if ready()? {
                return Ok(Waited::Ready);
            }
            n = n.wrapping_add(1);
            if n.is_multiple_of(4096) {
                let mut end = false;
                let _ = listener.try_wait(|a| {
                    if a.id.as_value() == END_EVENT {
                        end = true;
                    }
                });
                if end {
                    return if ready()? { Ok(Waited::Ready) } else { Ok(Waited::End) };
                }
                if terminating(node) {
                    return Err(NetError::Terminated);
                }
                if start.elapsed() > stall {
                    return Ok(Waited::Stalled(start.elapsed()));
                }
            }
        }
    }
    let spin = wait.spin();
    if !spin.is_zero() {
        while start.elapsed() < spin {
            std::thread::yield_now();
            if ready()? {
                return Ok(Waited::Ready);
            }
        }
    }
    loop {
        let mut end = false;
        let waited = listener.timed_wait(
            |a| {
                if a.id.as_value() == END_EVENT {
                    end = true;
                }
            },
            WAIT_SLICE,
        );
        match waited {
            Ok(_) => {}
            // a signal cut the wait short: SIGINT or SIGTERM is a termination
            // request (checked below), any other (SIGCHLD, say) is nothing
            Err(ListenerWaitError::InterruptSignal) => {}
            Err(e) => return Err(NetError::Protocol(format!("waiting for the next frame: {e:?}"))),
        }
        if ready()? {
            return Ok(Waited::Ready);
        }
        if end {
            return Ok(Waited::End);
        }
        if terminating(node) {
            return Err(NetError::Terminated);
        }
        if start.elapsed() > stall {
            return Ok(Waited::Stalled(start.elapsed()));
        }
    }
}

/// Waits (polling, yielding, or blocking in slices) until `ready` holds or
/// `deadline` passes; `Ok(false)` when it passed.
pub fn wait_until_deadline<S: Service>(
    node: &Node<S>,
    listener: &Listener<S>,
    deadline: Instant,
    mut ready: impl FnMut() -> Result<bool, NetError>,
) -> Result<bool, NetError> {
    // Not the listener's timed wait: its timeout is the socket's
    // SO_RCVTIMEO, which the kernel keeps in scheduler ticks (milliseconds
    // late on this kind of machine). Short high-resolution sleeps instead,
    // draining the listener's wake-ups between them.
    const SPIN: Duration = Duration::from_micros(100);
    const NAP: Duration = Duration::from_micros(40);
    let mut naps: u32 = 0;
    loop {
        if ready()? {
            return Ok(true);
        }
        let now = Instant::now();
        if now >= deadline {
            return Ok(false);
        }
        let left = deadline - now;
        let _ = listener.try_wait(|_| {});
        if left > SPIN {
            std::thread::sleep((left - SPIN).min(NAP));
            naps = naps.wrapping_add(1);
            if naps.is_multiple_of(256) && terminating(node) {
                return Err(NetError::Terminated);
            }
        } else {
            std::thread::yield_now();
        }
    }
}

/// Sleeps until `deadline` (a short yielding spin for the last stretch, so
/// the wake-up is not a scheduler tick late).
pub fn sleep_until(deadline: Instant) {
    const SPIN: Duration = Duration::from_micros(150);
    let now = Instant::now();
    if deadline > now + SPIN {
        std::thread::sleep(deadline - now - SPIN);
    }
    while Instant::now() < deadline {
        std::thread::yield_now();
    }
}
