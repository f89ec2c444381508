//! The plant's side of the full-rate views (the browser desk): every
//! tick's frames go out in batches of [`ROWS`] on the `rows` service, with
//! the calibration events applied in them. An observer of the plant's loop
//! like the others: while nobody subscribes it only looks, every
//! [`LOOK_EVERY`] ticks, whether someone has; a reader costs the run a
//! copy of each row, and a reader too slow nothing more (the service
//! overwrites the oldest batch a subscriber has not taken).

use iceoryx2::node::Node;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::PortFactory as _;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;

use crate::NetError;
use crate::messages::{ROWS, ROWS_CALIBRATIONS, Rows};
use crate::observe::{Observer, Tick};
use crate::service::{self, setup};

/// How often (ticks) the plant looks whether a view subscribes to the rows.
const LOOK_EVERY: u64 = 512;

/// Real time: a batch goes out every this many ticks (a view sees a tick
/// within 16 ms), a full one in lockstep.
const REALTIME_BATCH: usize = ROWS / 2;

pub(crate) struct Streamer<S: Service> {
    service: PortFactory<S, Rows, ()>,
    publisher: Publisher<S, Rows, ()>,
    batch: Box<Rows>,
    realtime: bool,
    /// A view subscribes (as of the last look).
    watched: bool,
    /// Tick 0 waits this long at most for a view to subscribe.
    hold: std::time::Duration,
}

impl<S: Service> Streamer<S> {
    pub fn open(node: &Node<S>, realtime: bool, hold: std::time::Duration) -> Result<Streamer<S>, NetError> {
        let service = service::pubsub(node, &service::ROWS)?;
        let publisher = service.publisher_builder().create().map_err(|e| setup("publisher `rows`", e))?;
        let batch = Box::new(Rows { realtime_flag: realtime as u32, ..Rows::default() });
        Ok(Streamer { service, publisher, batch, realtime, watched: false, hold })
    }

    fn send(&mut self) {
        // a reader gone: the run does not care
        let _ = self.publisher.send_copy(*self.batch);
        let b = &mut self.batch;
        (b.rows_count, b.calibrations_count) = (0, 0);
    }
}

impl<S: Service> Observer for Streamer<S> {
    fn before_start(&mut self, terminating: &dyn Fn() -> bool) -> Result<(), NetError> {
        if self.hold.is_zero() {
            return Ok(());
        }
        let t0 = std::time::Instant::now();
        while self.service.dynamic_config().number_of_subscribers() == 0 {
            if terminating() {
                return Err(NetError::Terminated);
            }
            if t0.elapsed() > self.hold {
                tracing::warn!("no view subscribed to the rows within {:?}: the run starts without", self.hold);
                return Ok(());
            }
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
        self.watched = true;
        Ok(())
    }

    fn tick(&mut self, t: &Tick<'_>) -> Result<(), NetError> {
        if t.k.is_multiple_of(LOOK_EVERY) {
            self.watched = self.service.dynamic_config().number_of_subscribers() > 0;
        }
        if !self.watched {
            return Ok(());
        }
        let b = &mut self.batch;
        let n = b.rows_count as usize;
        if n == 0 {
            b.first_tick = t.k;
        }
        b.rows[n] = *t.row;
        b.rows_count += 1;
        for e in t.calibrations {
            if let Some(slot) = b.calibrations.get_mut(b.calibrations_count as usize) {
                *slot = *e;
            }
            b.calibrations_count = b.calibrations_count.saturating_add(1);
        }
        let full = if self.realtime { REALTIME_BATCH } else { ROWS };
        // out before another tick's events could overflow it
        let crowded = b.calibrations_count as usize > ROWS_CALIBRATIONS - bus::calibration::MAX_PER_TICK;
        if n + 1 >= full || crowded {
            self.send();
        }
        Ok(())
    }

    fn finish(&mut self, _last: &bus::BusFrames) {
        if self.service.dynamic_config().number_of_subscribers() == 0 {
            return;
        }
        self.batch.final_flag = 1;
        self.send();
    }
}
