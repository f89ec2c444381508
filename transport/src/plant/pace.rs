//! Real time's side of the plant loop: the ticks paced at 1 kHz of wall
//! clock (tick `k` starts at `t0 + k` ms), what is late held, and the
//! account of misses, losses and rejoins ([`Liveness`]) with the news
//! between ticks (a unit restarted or swapped in, the launcher's roster, a
//! unit's process gone). Lockstep never comes here.

use std::time::{Duration, Instant};

use bus::lockstep::{Live, Liveness, NetEvent, NetEventKind, RealtimeStats, complete};
use bus::{Announce, BusFrames, PerUnit, Sensors, UnitId};
use iceoryx2::prelude::*;

use super::ports::{Arrivals, MIN_ANSWER_WINDOW, Ports};
use crate::NetError;
use crate::messages::Roster;
use crate::settings::NetSettings;
use crate::wait::{sleep_until, wait_until_deadline};

/// The real-time account of a run in progress.
pub(crate) struct Realtime {
    live: Live,
    /// Tick 0's deadline.
    t0: Instant,
    liveness: Liveness,
    roster: Roster,
    /// Events already logged.
    logged: usize,
    /// What `Sensors(k)` says about tick `k - 1`: frames held, units lost.
    net_bits: (u32, u32),
    stall_s: f64,
}

impl Realtime {
    pub fn new(live: Live, net: &NetSettings, heard: Vec<Announce>) -> Realtime {
        Realtime {
            live,
            t0: Instant::now() + Duration::from_millis(2),
            liveness: Liveness::new(live, net.lost_after_misses, heard),
            roster: Roster::default(),
            logged: 0,
            net_bits: (0, 0),
            stall_s: net.stall_timeout.as_secs_f64(),
        }
    }

    /// The account so far.
    pub fn account(&self) -> &RealtimeStats {
        &self.liveness.stats
    }

    /// Sleeps to tick `k`'s deadline, notes how late it woke, and takes the
    /// news between ticks.
    pub fn before_tick<S: Service>(&mut self, ports: &Ports<S>, k: u64) -> Result<(), NetError> {
        let deadline = self.t0 + Duration::from_millis(k);
        sleep_until(deadline);
        self.liveness.stats.lateness_ns.record(Instant::now().saturating_duration_since(deadline).as_nanos() as u64);
        self.news(ports, k)?;
        self.log_events();
        Ok(())
    }

    /// Between ticks: a unit restarted or swapped in says who it is; the
    /// roster names another process from a tick on; the launcher saw a
    /// unit's process end (lost now, not after its misses).
    fn news<S: Service>(&mut self, ports: &Ports<S>, k: u64) -> Result<(), NetError> {
        while let Some(a) = ports.announce.next()? {
            self.liveness.announced(&a, k);
        }
        if let (Some(r), _) = ports.roster.latest()? {
            self.roster = r;
        }
        let r = &self.roster;
        for u in UnitId::CONTROLLERS {
            let i = u.index();
            self.liveness.hand_over(u, r.prev_pid[i], r.pid[i], r.since_tick[i], k);
        }
        while let Some(d) = ports.down.next()? {
            let how = if d.signal != 0 {
                format!("was killed by signal {}", d.signal)
            } else {
                format!("exited with status {}", d.exit_code)
            };
            self.liveness.down(d.unit, d.pid, &how, k);
        }
        Ok(())
    }

    /// Puts what the last tick held and lost into `Sensors(k)`.
    pub fn stamp(&self, s: &mut Sensors) {
        (s.net_held_units_bits, s.net_lost_units_bits) = self.net_bits;
    }

    /// Collects tick `k`'s frames until the next tick's deadline (and at
    /// least the answer window after the bus frame went out at `sent`);
    /// what is not in by then is held. Returns the units lost now (their
    /// safe state applies).
    pub fn collect<S: Service>(
        &mut self,
        ports: &Ports<S>,
        k: u64,
        sent: Instant,
        row: &mut BusFrames,
        arrivals: &mut Arrivals<'_>,
    ) -> Result<PerUnit<bool>, NetError> {
        // not waited for: lost units, whose frames are still taken until the
        // deadline (a lost unit may rejoin; no longer: a late plant catching
        // up gives it nothing)
        let (waived, rejoinable) = (self.liveness.waived(), self.liveness.rejoinable());
        let nominal = self.t0 + Duration::from_millis(k + 1);
        let live = self.live;
        let mut arrived_ns = PerUnit::<u32>::default();
        let poll = || -> Result<bool, NetError> {
            let before = arrivals.got;
            ports.frames.collect(k, row, &mut arrivals.got, &live, true)?;
            let all = complete(&arrivals.got, &waived, &rejoinable, Instant::now() >= nominal);
            if arrivals.got != before {
                let dt = sent.elapsed().as_nanos().min(u32::MAX as u128) as u32;
                for u in UnitId::CONTROLLERS.into_iter().filter(|&u| arrivals.got[u] && !before[u]) {
                    arrived_ns[u] = dt;
                }
            }
            arrivals.note(&before, all);
            Ok(all)
        };
        wait_until_deadline(&ports.node, &ports.done, nominal.max(sent + MIN_ANSWER_WINDOW), poll)?;
        let on_time = self.liveness.stats.lateness_ns.last().is_some_and(|v| v <= MIN_ANSWER_WINDOW.as_nanos() as u64);
        let end = self.liveness.end_tick(k, &arrivals.got, &arrived_ns, on_time);
        if end.silent_ticks as f64 * 1e-3 > self.stall_s {
            return Err(NetError::Stalled(format!("no {} for {:.1} s", arrivals.missing(&waived, k), self.stall_s)));
        }
        self.log_events();
        self.net_bits = (end.held_bits, end.lost.bits());
        Ok(end.lost)
    }

    /// Logs the account's events not logged yet.
    fn log_events(&mut self) {
        let events = &self.liveness.stats.events;
        for e in &events[self.logged..] {
            log_event(e);
        }
        self.logged = events.len();
    }

    /// The last tick lasts its full period too (n ticks take n ms from tick
    /// 0's deadline); the account, with who announced themselves adding to
    /// `announcements`.
    pub fn finish(self, announcements: &mut Vec<Announce>) -> RealtimeStats {
        let t0 = self.t0;
        let (mut stats, later) = self.liveness.finish();
        sleep_until(t0 + Duration::from_millis(stats.ticks));
        stats.span_ns = Instant::now().saturating_duration_since(t0).as_nanos() as u64;
        announcements.extend(later);
        stats
    }
}

fn log_event(e: &NetEvent) {
    match e.kind {
        NetEventKind::Lost | NetEventKind::Refused => tracing::warn!("{e}"),
        _ => tracing::info!("{e}"),
    }
}
