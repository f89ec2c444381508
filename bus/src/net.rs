//! The network over iceoryx2: the runner that binds a controller to its
//! services, and the plant's side of the lockstep barrier. Generic over the
//! iceoryx2 service type: `ipc::Service` between processes, `local::Service`
//! between threads (the tests).
//!
//! Topology: a star around the plant, as a gateway on a vehicle bus. Services,
//! under the run's prefix: `bus` (the plant's [`BusFrames`] of each tick:
//! `Sensors(k)` and the five controller frames of `k - 1`, exactly a
//! controller's [`crate::Inputs`]), one publish-subscribe service per
//! controller frame (`driver`, `hvc`, `engine`, `mg1`, `mg2`; the plant
//! subscribes), `announce` (each unit's [`Announce`] before tick 0),
//! `progress` (the plant's, for the launcher), and two events: `tick` (the
//! plant tells the controllers the bus frame of `k` is out, or that the run
//! has ended) and `done` (a controller tells the plant its frame of `k` is
//! out). Ten deliveries a tick, where a mesh of subscriptions would need 30.
//!
//! A tick: the plant publishes `BusFrames(k)` and notifies `tick`; each
//! controller steps on it, publishes its frame tagged `k` and notifies
//! `done`; the plant waits for all five frames of `k`, records, steps, and
//! publishes the next. Every frame carries its tick and every receiver checks
//! it, so a lost or stale frame is an error, never a silently wrong number.
//!
//! Waiting: publish first, then notify; after a wake-up, drain every queue.
//! With [`WaitStrategy::spin_us`] > 0 a waiter first polls, yielding the CPU
//! between polls, before it blocks on the event.

use std::fmt::Debug;
use std::path::Path;
use std::time::{Duration, Instant};

use iceoryx2::node::Node;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::publish_subscribe::{PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError};

use crate::run::WaitStrategy;
use crate::{
    Announce, BusFrames, Controller, DriverCmd, EngineCmd, FRAME_HASHES, FRAME_NAMES, Frame, HvcCmd, INTERFACE_HASH,
    Mg1Cmd, Mg2Cmd, Progress, Roster, Sensors, SwapReply, SwapRequest, UnitDown, UnitId,
};

/// Event id: `Sensors(k)` is out.
pub const TICK_EVENT: usize = 1;
/// Event id: the run is over.
pub const END_EVENT: usize = 2;
/// How long one blocking wait lasts before the waiter checks for a
/// termination request and its stall timeout.
const WAIT_SLICE: Duration = Duration::from_millis(50);
/// How often a unit repeats its announcement until tick 0.
const ANNOUNCE_EVERY: Duration = Duration::from_millis(100);
/// The plant publishes its progress every this many ticks.
const PROGRESS_EVERY: u64 = 4096;
/// A controller replaced in a swap goes silent at the hand-over and leaves
/// this many ticks later.
const LEAVE_AFTER_TICKS: u64 = 250;
/// How often a running loop checks for a termination request.
const TERMINATION_CHECK_EVERY: u64 = 1024;

/// Why a run could not go on.
#[derive(Debug, thiserror::Error)]
pub enum NetError {
    #[error("setting up {what}: {detail}")]
    Setup { what: String, detail: String },
    /// A service's payload layout differs from this build's.
    #[error(
        "service `{service}` carries a different payload layout than this build's `{type_name}` \
         (iceoryx2: IncompatibleTypes): this unit was built with interface hash {hash:016x}, \
         the network with another"
    )]
    IncompatibleTypes { service: String, type_name: &'static str, hash: u64 },
    /// The plant refused a unit before tick 0.
    #[error("{0}")]
    Refused(String),
    #[error("protocol error: {0}")]
    Protocol(String),
    #[error("stalled: {0}")]
    Stalled(String),
    #[error("termination requested")]
    Terminated,
}

fn setup(what: impl Into<String>, e: impl Debug) -> NetError {
    NetError::Setup { what: what.into(), detail: format!("{e:?}") }
}

/// The iceoryx2 configuration of a run: its prefix and root directory.
pub fn config(prefix: &str, root: &Path) -> Result<Config, NetError> {
    let mut cfg = Config::default();
    cfg.global.prefix = FileName::new(prefix.as_bytes()).map_err(|e| setup(format!("the run prefix `{prefix}`"), e))?;
    let mut root_s = root.to_string_lossy().into_owned();
    if !root_s.ends_with('/') {
        root_s.push('/');
    }
    let root_path =
        iceoryx2::prelude::Path::new(root_s.as_bytes()).map_err(|e| setup(format!("the root path `{root_s}`"), e))?;
    cfg.global.set_root_path(&root_path);
    Ok(cfg)
}

/// Creates this process's node of the run. SIGINT and SIGTERM become
/// termination requests the loops here check.
pub fn node<S: Service>(cfg: &Config, name: &str) -> Result<Node<S>, NetError> {
    node_with(cfg, name, SignalHandlingMode::HandleTerminationRequests)
}

fn node_with<S: Service>(cfg: &Config, name: &str, mode: SignalHandlingMode) -> Result<Node<S>, NetError> {
    let n = NodeName::new(name).map_err(|e| setup(format!("node name `{name}`"), e))?;
    NodeBuilder::new()
        .name(&n)
        .config(cfg)
        .signal_handling_mode(mode)
        .create::<S>()
        .map_err(|e| setup(format!("the iceoryx2 node `{name}`"), e))
}

/// A node of a run for a process outside the lockstep (the launcher, `launch
/// swap`): it leaves signal handling to its process.
fn outside_node<S: Service>(prefix: &str, root: &Path, name: &str) -> Result<Node<S>, NetError> {
    node_with::<S>(&config(prefix, root)?, name, SignalHandlingMode::Disabled)
}

/// Watches a run's progress from outside the lockstep (the launcher). Its
/// node leaves signal handling to its process.
pub struct ProgressWatch<S: Service> {
    _node: Node<S>,
    sub: Subscriber<S, Progress, ()>,
}

impl<S: Service> Debug for ProgressWatch<S> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("ProgressWatch")
    }
}

impl<S: Service> ProgressWatch<S> {
    pub fn open(prefix: &str, root: &Path, name: &str) -> Result<ProgressWatch<S>, NetError> {
        let node = outside_node::<S>(prefix, root, name)?;
        let sub = pubsub::<S, Progress>(&node, "progress", 1, "bus::Progress.v1")?
            .subscriber_builder()
            .buffer_size(8)
            .create()
            .map_err(|e| setup("progress subscriber", e))?;
        Ok(ProgressWatch { _node: node, sub })
    }

    /// The newest progress report, if one came since the last call.
    pub fn latest(&self) -> Option<Progress> {
        let mut last = None;
        while let Ok(Some(s)) = self.sub.receive() {
            last = Some(*s);
        }
        last
    }
}

/// The launcher's view of the units' announcements before tick 0 (the plant
/// checks them too; the launcher knows which process it started as which
/// unit, so it can say which binary is wrong).
pub struct AnnounceWatch<S: Service> {
    _node: Node<S>,
    sub: Subscriber<S, Announce, ()>,
}

impl<S: Service> Debug for AnnounceWatch<S> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("AnnounceWatch")
    }
}

impl<S: Service> AnnounceWatch<S> {
    pub fn open(prefix: &str, root: &Path, name: &str) -> Result<AnnounceWatch<S>, NetError> {
        let node = outside_node::<S>(prefix, root, name)?;
        let sub = pubsub::<S, Announce>(&node, "announce", 0, "bus::Announce.v2")?
            .subscriber_builder()
            .buffer_size(8)
            .create()
            .map_err(|e| setup("announce subscriber", e))?;
        Ok(AnnounceWatch { _node: node, sub })
    }

    /// Every announcement since the last call.
    pub fn drain(&self) -> Vec<Announce> {
        let mut out = Vec::new();
        while let Ok(Some(s)) = self.sub.receive() {
            out.push(*s);
        }
        out
    }
}

/// The launcher's side of unit liveness: it tells the plant of a unit whose
/// process has ended (see [`UnitDown`]).
pub struct DownNotices<S: Service> {
    _node: Node<S>,
    publisher: Publisher<S, UnitDown, ()>,
}

impl<S: Service> Debug for DownNotices<S> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("DownNotices")
    }
}

impl<S: Service> DownNotices<S> {
    pub fn open(prefix: &str, root: &Path, name: &str) -> Result<DownNotices<S>, NetError> {
        let node = outside_node::<S>(prefix, root, name)?;
        let publisher =
            down_service::<S>(&node)?.publisher_builder().create().map_err(|e| setup("publisher `down`", e))?;
        Ok(DownNotices { _node: node, publisher })
    }

    pub fn send(&self, d: UnitDown) -> Result<(), NetError> {
        self.publisher.send_copy(d).map(|_| ()).map_err(|e| NetError::Protocol(format!("publishing `down`: {e:?}")))
    }
}

fn roster_service<S: Service>(
    node: &Node<S>,
) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<S, Roster, ()>, NetError> {
    pubsub::<S, Roster>(node, "roster", 1, "bus::Roster.v1")
}

/// The launcher's control of a running real-time session: it publishes the
/// [`Roster`], takes `launch swap`'s [`SwapRequest`]s and answers them.
pub struct Control<S: Service> {
    _node: Node<S>,
    roster: Publisher<S, Roster, ()>,
    requests: Subscriber<S, SwapRequest, ()>,
    replies: Publisher<S, SwapReply, ()>,
}

impl<S: Service> Debug for Control<S> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Control")
    }
}

impl<S: Service> Control<S> {
    pub fn open(prefix: &str, root: &Path, name: &str) -> Result<Control<S>, NetError> {
        let node = outside_node::<S>(prefix, root, name)?;
        let roster =
            roster_service::<S>(&node)?.publisher_builder().create().map_err(|e| setup("publisher `roster`", e))?;
        let requests = pubsub::<S, SwapRequest>(&node, "swap", 0, "bus::SwapRequest.v1")?
            .subscriber_builder()
            .buffer_size(8)
            .create()
            .map_err(|e| setup("subscriber `swap`", e))?;
        let replies = pubsub::<S, SwapReply>(&node, "swap_reply", 0, "bus::SwapReply.v1")?
            .publisher_builder()
            .create()
            .map_err(|e| setup("publisher `swap_reply`", e))?;
        Ok(Control { _node: node, roster, requests, replies })
    }

    pub fn publish_roster(&self, r: &Roster) -> Result<(), NetError> {
        self.roster.send_copy(*r).map(|_| ()).map_err(|e| NetError::Protocol(format!("publishing `roster`: {e:?}")))
    }

    /// Every swap request since the last call.
    pub fn requests(&self) -> Vec<SwapRequest> {
        let mut out = Vec::new();
        while let Ok(Some(s)) = self.requests.receive() {
            out.push(*s);
        }
        out
    }

    pub fn reply(&self, r: SwapReply) {
        let _ = self.replies.send_copy(r);
    }
}

/// `launch swap`'s side: sends a [`SwapRequest`] and reads the answers.
pub struct SwapClient<S: Service> {
    _node: Node<S>,
    requests: Publisher<S, SwapRequest, ()>,
    replies: Subscriber<S, SwapReply, ()>,
}

impl<S: Service> Debug for SwapClient<S> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("SwapClient")
    }
}

impl<S: Service> SwapClient<S> {
    pub fn open(prefix: &str, root: &Path, name: &str) -> Result<SwapClient<S>, NetError> {
        let node = outside_node::<S>(prefix, root, name)?;
        let replies = pubsub::<S, SwapReply>(&node, "swap_reply", 0, "bus::SwapReply.v1")?
            .subscriber_builder()
            .buffer_size(8)
            .create()
            .map_err(|e| setup("subscriber `swap_reply`", e))?;
        let requests = pubsub::<S, SwapRequest>(&node, "swap", 0, "bus::SwapRequest.v1")?
            .publisher_builder()
            .create()
            .map_err(|e| setup("publisher `swap`", e))?;
        Ok(SwapClient { _node: node, requests, replies })
    }

    pub fn send(&self, r: &SwapRequest) -> Result<(), NetError> {
        self.requests.send_copy(*r).map(|_| ()).map_err(|e| NetError::Protocol(format!("publishing `swap`: {e:?}")))
    }

    /// Every answer since the last call.
    pub fn replies(&self) -> Vec<SwapReply> {
        let mut out = Vec::new();
        while let Ok(Some(s)) = self.replies.receive() {
            out.push(*s);
        }
        out
    }
}

fn down_service<S: Service>(
    node: &Node<S>,
) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<S, UnitDown, ()>, NetError> {
    pubsub::<S, UnitDown>(node, "down", 0, "bus::UnitDown.v1")
}

/// Removes the stale resources of every dead node of a run (its processes
/// were killed). Returns how many nodes were cleaned.
pub fn cleanup_dead_nodes(prefix: &str, root: &Path) -> Result<usize, NetError> {
    let cfg = config(prefix, root)?;
    let mut cleaned = 0;
    Node::<iceoryx2::prelude::ipc::Service>::list(&cfg, |state| {
        if let NodeState::Dead(dead) = state
            && dead.try_remove_stale_resources().is_ok()
        {
            cleaned += 1;
        }
        CallbackProgression::Continue
    })
    .map_err(|e| setup(format!("listing the nodes of run `{prefix}`"), e))?;
    Ok(cleaned)
}

fn service_name(name: &str) -> Result<ServiceName, NetError> {
    ServiceName::new(name).map_err(|e| setup(format!("service name `{name}`"), e))
}

/// Opens (or creates) a frame's publish-subscribe service, with the same
/// settings everywhere (iceoryx2 refuses a mismatch).
fn frame_service<S: Service, T: Frame>(
    node: &Node<S>,
    name: &str,
) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<S, T, ()>, NetError> {
    pubsub::<S, T>(node, name, 0, T::TYPE_NAME)
}

/// Opens (or creates) a publish-subscribe service with the network's
/// settings (the latency baselines use it too).
pub fn pubsub<S: Service, T: Debug + ZeroCopySend + Copy + 'static>(
    node: &Node<S>,
    name: &str,
    history: usize,
    type_name: &'static str,
) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<S, T, ()>, NetError> {
    node.service_builder(&service_name(name)?)
        .publish_subscribe::<T>()
        .max_publishers(8)
        .max_subscribers(8)
        .max_nodes(16)
        .history_size(history)
        .subscriber_max_buffer_size(8)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| match e {
            PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(
                PublishSubscribeOpenError::IncompatibleTypes,
            ) => NetError::IncompatibleTypes { service: name.to_string(), type_name, hash: INTERFACE_HASH },
            other => setup(format!("service `{name}`"), other),
        })
}

/// Opens (or creates) an event service with the network's settings.
pub fn event<S: Service>(
    node: &Node<S>,
    name: &str,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<S>, NetError> {
    node.service_builder(&service_name(name)?)
        .event()
        .max_notifiers(8)
        .max_listeners(8)
        .max_nodes(16)
        .event_id_max_value(4)
        .open_or_create()
        .map_err(|e| setup(format!("event `{name}`"), e))
}

fn publisher<S: Service, T: Frame>(node: &Node<S>) -> Result<Publisher<S, T, ()>, NetError> {
    frame_service::<S, T>(node, T::NAME)?
        .publisher_builder()
        .create()
        .map_err(|e| setup(format!("publisher `{}`", T::NAME), e))
}

fn subscriber<S: Service, T: Frame>(node: &Node<S>) -> Result<Subscriber<S, T, ()>, NetError> {
    frame_service::<S, T>(node, T::NAME)?
        .subscriber_builder()
        .buffer_size(8)
        .create()
        .map_err(|e| setup(format!("subscriber `{}`", T::NAME), e))
}

/// Receives every queued sample; returns the last one (and how many came).
fn drain<S: Service, T: Debug + ZeroCopySend + Copy>(
    sub: &Subscriber<S, T, ()>,
) -> Result<(Option<T>, usize), NetError> {
    let mut last = None;
    let mut n = 0;
    loop {
        match sub.receive() {
            Ok(Some(s)) => {
                last = Some(*s);
                n += 1;
            }
            Ok(None) => return Ok((last, n)),
            Err(e) => return Err(NetError::Protocol(format!("receiving: {e:?}"))),
        }
    }
}

/// Notifies with an event id.
pub fn notify<S: Service>(n: &Notifier<S>, id: usize, what: &str) -> Result<(), NetError> {
    n.notify_with_custom_event_id(EventId::new(id))
        .map(|_| ())
        .map_err(|e| NetError::Protocol(format!("notifying `{what}`: {e:?}")))
}

/// What a wait ended with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Woke {
    Ready,
    End,
}

fn terminating<S: Service>(node: &Node<S>) -> bool {
    node.wait(Duration::ZERO).is_err()
}

/// Waits until `ready` holds: polls (yielding) for the spin time, then
/// blocks on the listener in slices, checking for a termination request and
/// the stall timeout between slices. With `busy_poll` it polls without
/// yielding or blocking (and still checks both, every few thousand polls).
pub fn wait_until<S: Service>(
    node: &Node<S>,
    listener: &Listener<S>,
    wait: &WaitStrategy,
    stall: Duration,
    mut ready: impl FnMut() -> Result<bool, NetError>,
    what: impl Fn() -> String,
) -> Result<Woke, NetError> {
    if ready()? {
        return Ok(Woke::Ready);
    }
    let start = Instant::now();
    if wait.busy_poll {
        let mut n: u32 = 0;
        loop {
            std::hint::spin_loop();
            if ready()? {
                return Ok(Woke::Ready);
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
                    return if ready()? { Ok(Woke::Ready) } else { Ok(Woke::End) };
                }
                if terminating(node) {
                    return Err(NetError::Terminated);
                }
                if start.elapsed() > stall {
                    return Err(NetError::Stalled(format!("no {} for {:.1} s", what(), start.elapsed().as_secs_f64())));
                }
            }
        }
    }
    let spin = wait.spin();
    if !spin.is_zero() {
        while start.elapsed() < spin {
            std::thread::yield_now();
            if ready()? {
                return Ok(Woke::Ready);
            }
        }
    }
    loop {
        let mut end = false;
        listener
            .timed_wait(
                |a| {
                    if a.id.as_value() == END_EVENT {
                        end = true;
                    }
                },
                WAIT_SLICE,
            )
            .map_err(|e| NetError::Protocol(format!("waiting for {}: {e:?}", what())))?;
        if ready()? {
            return Ok(Woke::Ready);
        }
        if end {
            return Ok(Woke::End);
        }
        if terminating(node) {
            return Err(NetError::Terminated);
        }
        if start.elapsed() > stall {
            return Err(NetError::Stalled(format!("no {} for {:.1} s", what(), start.elapsed().as_secs_f64())));
        }
    }
}

/// Settings of one unit's connection to a run.
#[derive(Debug, Clone)]
pub struct NetSettings {
    pub prefix: String,
    pub root: std::path::PathBuf,
    pub wait: WaitStrategy,
    pub stall_timeout: Duration,
    pub announce_timeout: Duration,
    /// Record timestamps of the first this many ticks (0: none).
    pub probe_ticks: u64,
    /// The plant ends the run early after this much wall time.
    pub max_wall: Option<Duration>,
    /// Paced at 1 kHz of wall clock, frames late by the next deadline held
    /// (see [`RealtimeStats`]).
    pub realtime: bool,
    /// Real time: a unit is lost after this many consecutive misses of its own.
    pub lost_after_misses: u64,
    /// The faults this unit injects (a controller's; the plant's is none).
    pub fault: crate::run::FaultSpec,
    /// Real time: started during the run, this controller sends nothing
    /// until the launcher's [`Roster`] names it.
    pub wait_to_be_named: bool,
}

impl NetSettings {
    pub fn from_run(r: &crate::run::RunFile) -> NetSettings {
        NetSettings {
            prefix: r.iceoryx_prefix.clone(),
            root: r.iceoryx_root.clone(),
            wait: r.wait,
            stall_timeout: r.stall_timeout(),
            announce_timeout: r.announce_timeout(),
            probe_ticks: r.latency_probe_ticks,
            max_wall: r.max_wall_s.map(|s| Duration::from_secs_f64(s.max(0.0))),
            realtime: r.realtime,
            lost_after_misses: r.lost_after_misses,
            fault: crate::run::FaultSpec::default(),
            wait_to_be_named: false,
        }
    }

    /// A controller's settings: the run's, with the faults it injects.
    pub fn for_unit(r: &crate::run::RunFile, unit: UnitId) -> NetSettings {
        NetSettings { fault: r.fault(unit), ..NetSettings::from_run(r) }
    }
}

/// A controller's timestamps (CLOCK_MONOTONIC, ns), one per tick: when its
/// bus frame of `k` arrived, and when it sent its own frame of `k`.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct ControllerProbe {
    pub bus_in_ns: Vec<u64>,
    pub out_ns: Vec<u64>,
}

/// The plant's timestamps, one per tick: when it sent the bus frame of `k`,
/// when each controller's frame of `k` arrived (driver, hvc_ecu, engine_ecu,
/// mg1_ecu, mg2_ecu), and when the last of them did.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct PlantProbe {
    pub bus_out_ns: Vec<u64>,
    pub in_ns: [Vec<u64>; 5],
    pub all_in_ns: Vec<u64>,
}

/// How a controller's run ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ControllerEnd {
    /// Ticks stepped.
    pub ticks: u64,
    pub probe: Option<ControllerProbe>,
}

/// How the plant's run ended.
#[derive(Debug, Clone)]
pub struct PlantEnd {
    pub announcements: Vec<Announce>,
    pub probe: Option<PlantProbe>,
    /// In a real-time run: its deadline misses and lateness.
    pub realtime: Option<RealtimeStats>,
}

/// A real-time run's timing: per controller (frame order: driver, hvc_ecu,
/// engine_ecu, mg1_ecu, mg2_ecu) the ticks whose frame was not in by its
/// deadline (its last frame was held) and the longest run of such ticks,
/// the ticks it spent lost, how long after the bus frame its frames came;
/// each tick's lateness, how long after its deadline (`t0 + k ms`) the
/// plant sent its bus frame; and what happened to the units.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RealtimeStats {
    pub ticks: u64,
    pub misses: [u64; 5],
    pub longest_miss_run: [u64; 5],
    /// Ticks on which at least one controller (not lost) missed.
    pub ticks_with_a_miss: u64,
    /// Ticks each unit was lost (the plant applied its safe state).
    pub lost_ticks: [u64; 5],
    /// Per unit, per answered tick: its frame's arrival after the bus frame (ns).
    pub response_ns: [Vec<u32>; 5],
    pub lateness_ns: Vec<u64>,
    /// Wall time from tick 0's deadline to the end of the last tick's period.
    pub span_ns: u64,
    pub events: Vec<NetEvent>,
}

/// Something that happened to a unit during a real-time run.
#[derive(Debug, Clone, PartialEq)]
pub struct NetEvent {
    /// The tick it happened on (a loss: the first tick of the safe state; a
    /// rejoin: the first tick of the unit's own frames again).
    pub tick: u64,
    pub unit: UnitId,
    pub kind: NetEventKind,
    pub detail: String,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NetEventKind {
    /// Declared lost: its safe state applies from this tick.
    Lost,
    /// Its frames are back: the safe state ends at this tick.
    Rejoined,
    /// A process announced itself as the unit during the run (a restart or
    /// a swap), with this network's interface.
    Announced,
    /// A process announced itself as the unit during the run and was refused.
    Refused,
    /// The launcher's roster hands the unit to another process from this tick (a swap).
    HandedOver,
}

impl NetEventKind {
    pub fn name(self) -> &'static str {
        match self {
            NetEventKind::Lost => "lost",
            NetEventKind::Rejoined => "rejoined",
            NetEventKind::Announced => "announced",
            NetEventKind::Refused => "refused",
            NetEventKind::HandedOver => "handover",
        }
    }
}

/// A real-time plant gives every unit at least this long after the bus frame
/// (when the plant itself is late, the deadline may already have passed:
/// that is the plant's lateness, not the units' miss).
pub const MIN_ANSWER_WINDOW: Duration = Duration::from_micros(500);

impl RealtimeStats {
    /// The `q` quantile (0..1) of the lateness, ns (nearest rank).
    pub fn lateness_quantile_ns(&self, q: f64) -> u64 {
        let mut v = self.lateness_ns.clone();
        v.sort_unstable();
        if v.is_empty() {
            return 0;
        }
        let i = ((q.clamp(0.0, 1.0) * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1;
        v[i]
    }
}

/// Sleeps until `deadline` (a short yielding spin for the last stretch, so
/// the wake-up is not a scheduler tick late).
fn sleep_until(deadline: Instant) {
    const SPIN: Duration = Duration::from_micros(150);
    let now = Instant::now();
    if deadline > now + SPIN {
        std::thread::sleep(deadline - now - SPIN);
    }
    while Instant::now() < deadline {
        std::thread::yield_now();
    }
}

type ControllerPorts<S, O> = (Subscriber<S, BusFrames, ()>, Publisher<S, O, ()>, Listener<S>, Notifier<S>);

fn bus_service<S: Service>(
    node: &Node<S>,
) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<S, BusFrames, ()>, NetError> {
    pubsub::<S, BusFrames>(node, "bus", 0, "bus::BusFrames")
}

fn controller_ports<S: Service, O: Frame>(node: &Node<S>) -> Result<ControllerPorts<S, O>, NetError> {
    Ok((
        bus_service::<S>(node)?
            .subscriber_builder()
            .buffer_size(8)
            .create()
            .map_err(|e| setup("subscriber `bus`", e))?,
        publisher::<S, O>(node)?,
        event::<S>(node, "tick")?.listener_builder().create().map_err(|e| setup("tick listener", e))?,
        event::<S>(node, "done")?.notifier_builder().create().map_err(|e| setup("done notifier", e))?,
    ))
}

/// Checks that a bus frame is the plant's of tick `k`.
fn check_bus(f: &BusFrames, k: u64, n: usize) -> Result<(), NetError> {
    let prev = k.saturating_sub(1);
    let ticks = [f.driver.tick, f.hvc.tick, f.engine.tick, f.mg1.tick, f.mg2.tick];
    if n != 1 || f.sensors.tick != k || ticks.iter().any(|&t| t != prev) {
        return Err(NetError::Protocol(format!(
            "expected the bus frame of tick {k} (controller frames of {prev}), got {n} frame(s), the last with Sensors({}) and controller ticks {ticks:?}",
            f.sensors.tick
        )));
    }
    Ok(())
}

/// Runs a controller in a network: announces it, then steps it once per
/// tick until the plant ends the run. Returns when the run is over.
pub fn run_controller<S: Service, C: Controller>(
    ctl: &mut C,
    net: &NetSettings,
    identity: &Announce,
) -> Result<ControllerEnd, NetError> {
    let cfg = config(&net.prefix, &net.root)?;
    let node = node::<S>(&cfg, C::UNIT.name())?;
    // the announcement goes out first, so that a unit of another build can
    // still say who it is before its frame services refuse it
    let announce = pubsub::<S, Announce>(&node, "announce", 0, "bus::Announce.v2")?
        .publisher_builder()
        .create()
        .map_err(|e| setup("announce publisher", e))?;
    announce.send_copy(*identity).map_err(|e| setup("announcing", e))?;
    // keep announcing for a moment when refused, so the plant hears it
    let (bus, out, tick_listener, done) = match controller_ports::<S, C::Output>(&node) {
        Ok(v) => v,
        Err(e) => {
            let t0 = Instant::now();
            while t0.elapsed() < Duration::from_secs(1) {
                let _ = announce.send_copy(*identity);
                std::thread::sleep(ANNOUNCE_EVERY);
            }
            return Err(e);
        }
    };

    let mut identity = *identity;
    // connected now, so that the first frames are not the slow ones
    let _ = out.update_connections();
    let _ = bus.update_connections();
    let _ = done.update_connections();
    identity.state = Announce::READY;
    let identity = &identity;
    announce.send_copy(*identity).map_err(|e| setup("announcing", e))?;

    // real time: who speaks for this unit (see `Roster`)
    let roster_sub = if net.realtime {
        Some(
            roster_service::<S>(&node)?
                .subscriber_builder()
                .buffer_size(2)
                .create()
                .map_err(|e| setup("subscriber `roster`", e))?,
        )
    } else {
        None
    };
    let mut roster = Roster::default();
    let me = identity.pid;
    let mut spoke = false;
    let mut k: u64 = 0;
    let mut frozen = false;
    let mut last_announce = Instant::now();
    let start = Instant::now();
    let probe_n = net.probe_ticks as usize;
    let mut probe = (probe_n > 0)
        .then(|| ControllerProbe { bus_in_ns: Vec::with_capacity(probe_n), out_ns: Vec::with_capacity(probe_n) });
    loop {
        // the bus frame of k; before tick 0, keep announcing until the plant starts
        let mut frame: Option<BusFrames> = None;
        let stall = if k == 0 { net.announce_timeout + net.stall_timeout } else { net.stall_timeout };
        let woke = wait_until(
            &node,
            &tick_listener,
            &net.wait,
            stall,
            || {
                if k == 0 && last_announce.elapsed() >= ANNOUNCE_EVERY {
                    let _ = announce.send_copy(*identity);
                    last_announce = Instant::now();
                }
                let (f, n) = drain(&bus)?;
                if let Some(f) = f {
                    if let Some(p) = probe.as_mut()
                        && p.bus_in_ns.len() < probe_n
                    {
                        p.bus_in_ns.push(crate::clock::monotonic_ns());
                    }
                    if net.realtime {
                        // the newest bus frame: a late unit skips the ticks it missed
                        if f.sensors.tick < k {
                            return Err(NetError::Protocol(format!(
                                "expected the bus frame of tick {k} or later, got Sensors({})",
                                f.sensors.tick
                            )));
                        }
                    } else {
                        check_bus(&f, k, n)?;
                    }
                    frame = Some(f);
                }
                Ok(frame.is_some())
            },
            || format!("bus frame of tick {k} (after {:.1} s)", start.elapsed().as_secs_f64()),
        )?;
        let Some(f) = frame else {
            match woke {
                Woke::End => return Ok(ControllerEnd { ticks: k, probe }),
                Woke::Ready => return Err(NetError::Protocol("woke without a frame".into())),
            }
        };
        k = f.sensors.tick;
        let fault = &net.fault;
        if fault.kill_at_tick.is_some_and(|t| k >= t) {
            eprintln!("{}: killing itself at tick {k} (fault injection: kill_at_tick)", C::UNIT.name());
            let _ = nix::sys::signal::raise(nix::sys::signal::Signal::SIGKILL);
        }
        if !frozen && fault.freeze_at_tick.is_some_and(|t| k >= t) {
            frozen = true;
            eprintln!("{}: freezing for {} ms at tick {k} (fault injection)", C::UNIT.name(), fault.freeze_ms);
            // then the frame of k goes out late (a real-time plant drops it),
            // and the next wait takes the newest bus frame
            std::thread::sleep(Duration::from_millis(fault.freeze_ms));
        }
        let mine = ctl.step(&f.inputs(&f.sensors));
        if fault.delay_us > 0 {
            sleep_until(Instant::now() + Duration::from_micros(fault.delay_us));
        }
        if let Some(p) = probe.as_mut()
            && p.out_ns.len() < probe_n
        {
            p.out_ns.push(crate::clock::monotonic_ns());
        }
        // not named yet: it steps in the shadow of the unit that speaks, sending nothing
        let mut speak = true;
        if let Some(sub) = &roster_sub {
            while let Ok(Some(r)) = sub.receive() {
                roster = *r;
            }
            let named = roster.named(C::UNIT.index(), k);
            if named != me && (named != 0 || net.wait_to_be_named) {
                if spoke {
                    // silent from here; it leaves a little later, so that tearing the
                    // process down does not fall on the new one's first ticks
                    let since = roster.since_tick[C::UNIT.index()];
                    if k >= since + LEAVE_AFTER_TICKS {
                        eprintln!("{}: replaced by pid {named} from tick {since}; leaving", C::UNIT.name());
                        crate::clock::set_idle_priority();
                        return Ok(ControllerEnd { ticks: k, probe });
                    }
                }
                speak = false;
                // connected before its first frame, so that one is not late
                let _ = out.update_connections();
                let _ = done.update_connections();
            }
        }
        if speak && !fault.drops(k) {
            spoke = true;
            out.send_copy(mine).map_err(|e| NetError::Protocol(format!("publishing `{}`: {e:?}", C::Output::NAME)))?;
            notify(&done, TICK_EVENT, "done")?;
        }
        k += 1;
        if k.is_multiple_of(TERMINATION_CHECK_EVERY) && terminating(&node) {
            return Err(NetError::Terminated);
        }
    }
}

/// The plant's side of a run.
pub trait PlantSide {
    /// `Sensors(k)` for the current tick.
    fn sensors(&self) -> Sensors;
    /// Applies the controllers' frames of tick `k` and advances to `k + 1`.
    fn step(&mut self, frames: &BusFrames);
    /// Makes the bus frame of the current tick `k` in `row`, which holds the
    /// controller frames of `k - 1`: by default it sets `Sensors(k)`. A
    /// replay puts the recorded frames there instead.
    fn bus_frame(&mut self, row: &mut BusFrames) {
        row.sensors = self.sensors();
    }
    /// Real time: puts the frames of the lost units (frame order) in their
    /// safe state, in place, before they are recorded and applied. By
    /// default nothing changes (their last frames are held).
    fn safe_state(&self, _row: &mut BusFrames, _lost: [bool; 5]) {}
}

/// Every controller, in frame order (driver, hvc_ecu, engine_ecu, mg1_ecu,
/// mg2_ecu), is a live process.
pub const ALL_LIVE: [bool; 5] = [true; 5];

/// Which frames differ between an announcement and this build.
pub fn differing_frames(a: &Announce) -> Vec<&'static str> {
    FRAME_NAMES
        .iter()
        .zip(a.frame_hashes.iter().zip(FRAME_HASHES.iter()))
        .filter(|(_, (x, y))| x != y)
        .map(|(n, _)| *n)
        .collect()
}

/// Checks an announcement against this build: `Err` with the message that
/// refuses the unit.
pub fn check_announcement(a: &Announce) -> Result<UnitId, NetError> {
    let Some(unit) = a.unit_id() else {
        return Err(NetError::Refused(format!(
            "a process (pid {}, binary {}) announced unit number {}, which this network does not have",
            a.pid,
            a.binary(),
            a.unit
        )));
    };
    if a.interface_hash != INTERFACE_HASH {
        let diff = differing_frames(a);
        let frames = if diff.is_empty() {
            "the frame layouts differ".to_string()
        } else {
            format!("frames that differ: {}", diff.join(", "))
        };
        return Err(NetError::Refused(format!(
            "refusing {} (pid {}, binary {}, build {}): its interface hash is {:016x}, this network's is {:016x}; {frames}",
            unit.name(),
            a.pid,
            a.binary(),
            a.build(),
            a.interface_hash,
            INTERFACE_HASH
        )));
    }
    Ok(unit)
}

/// Runs the plant's side: waits for every controller's announcement and
/// checks its interface hash, then holds the lockstep barrier for `ticks`
/// ticks, calling `observe` with every tick's frames (before stepping), and
/// ends the run. `ready` is called once the plant's ports exist (before it
/// waits for the announcements). Returns the announcements.
pub fn run_plant<S: Service, P: PlantSide>(
    plant: &mut P,
    net: &NetSettings,
    ticks: u64,
    ready: impl FnOnce(),
    observe: impl FnMut(&BusFrames) -> Result<(), NetError>,
) -> Result<PlantEnd, NetError> {
    run_plant_with::<S, P>(plant, net, ticks, ALL_LIVE, ready, observe)
}

/// [`run_plant`] with only the controllers marked in `live` (frame order)
/// as processes; the others' frames are whatever
/// [`PlantSide::bus_frame`] puts in the row (a replay: the recorded ones),
/// and a process that announces one of them is refused.
pub fn run_plant_with<S: Service, P: PlantSide>(
    plant: &mut P,
    net: &NetSettings,
    ticks: u64,
    live: [bool; 5],
    ready: impl FnOnce(),
    mut observe: impl FnMut(&BusFrames) -> Result<(), NetError>,
) -> Result<PlantEnd, NetError> {
    let is_live = |u: UnitId| u != UnitId::Plant && live[u.index() - 1];
    let cfg = config(&net.prefix, &net.root)?;
    let node = node::<S>(&cfg, UnitId::Plant.name())?;
    let announce = pubsub::<S, Announce>(&node, "announce", 0, "bus::Announce.v2")?
        .subscriber_builder()
        .buffer_size(8)
        .create()
        .map_err(|e| setup("announce subscriber", e))?;
    let progress = pubsub::<S, Progress>(&node, "progress", 1, "bus::Progress.v1")?
        .publisher_builder()
        .create()
        .map_err(|e| setup("progress publisher", e))?;
    let bus_pub = bus_service::<S>(&node)?.publisher_builder().create().map_err(|e| setup("publisher `bus`", e))?;
    let driver = subscriber::<S, DriverCmd>(&node)?;
    let hvc = subscriber::<S, HvcCmd>(&node)?;
    let engine = subscriber::<S, EngineCmd>(&node)?;
    let mg1 = subscriber::<S, Mg1Cmd>(&node)?;
    let mg2 = subscriber::<S, Mg2Cmd>(&node)?;
    let tick = event::<S>(&node, "tick")?.notifier_builder().create().map_err(|e| setup("tick notifier", e))?;
    let done = event::<S>(&node, "done")?.listener_builder().create().map_err(|e| setup("done listener", e))?;
    let down = down_service::<S>(&node)?
        .subscriber_builder()
        .buffer_size(8)
        .create()
        .map_err(|e| setup("subscriber `down`", e))?;
    let roster_sub = roster_service::<S>(&node)?
        .subscriber_builder()
        .buffer_size(2)
        .create()
        .map_err(|e| setup("subscriber `roster`", e))?;
    let mut roster = Roster::default();
    // per unit: the hand-over last reported (pid, tick)
    let mut handed = [(0u32, 0u64); 6];
    ready();

    // announcements
    let mut heard: Vec<Option<Announce>> = vec![None; UnitId::ALL.len()];
    let t0 = Instant::now();
    loop {
        loop {
            match announce.receive() {
                Ok(Some(sample)) => {
                    let a: Announce = *sample;
                    let unit = check_announcement(&a)?;
                    if unit == UnitId::Plant {
                        return Err(NetError::Refused(format!(
                            "a second plant announced itself (pid {}, binary {})",
                            a.pid,
                            a.binary()
                        )));
                    }
                    if !is_live(unit) {
                        let expected: Vec<&str> =
                            UnitId::ALL.iter().filter(|u| is_live(**u)).map(|u| u.name()).collect();
                        return Err(NetError::Refused(format!(
                            "{} announced itself (pid {}, binary {}, build {}), but this run expects only {}",
                            unit.name(),
                            a.pid,
                            a.binary(),
                            a.build(),
                            expected.join(", ")
                        )));
                    }
                    if let Some(prev) = &heard[unit.index()]
                        && prev.pid != a.pid
                    {
                        return Err(NetError::Refused(format!(
                            "two processes claim {}: pid {} ({}) and pid {} ({})",
                            unit.name(),
                            prev.pid,
                            prev.binary(),
                            a.pid,
                            a.binary()
                        )));
                    }
                    heard[unit.index()] = Some(a);
                }
                Ok(None) => break,
                Err(e) => return Err(NetError::Protocol(format!("receiving announcements: {e:?}"))),
            }
        }
        let missing: Vec<&str> = UnitId::ALL
            .iter()
            .skip(1)
            .filter(|u| is_live(**u) && heard[u.index()].is_none_or(|a| a.state != Announce::READY))
            .map(|u| u.name())
            .collect();
        if missing.is_empty() {
            break;
        }
        if terminating(&node) {
            return Err(NetError::Terminated);
        }
        if t0.elapsed() > net.announce_timeout {
            return Err(NetError::Stalled(format!(
                "{} did not announce itself ready within {:.1} s",
                missing.join(", "),
                net.announce_timeout.as_secs_f64()
            )));
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    // every unit is ready: connected now, so that tick 0 is not the slow one
    let _ = bus_pub.update_connections();
    let _ = tick.update_connections();
    for c in [&driver as &dyn UpdateConnections, &hvc, &engine, &mg1, &mg2] {
        let _ = c.update_connections();
    }
    // tick 0 is next: the launcher stops judging announcements
    let _ = progress.send_copy(Progress { tick: 0, ticks_total: ticks });
    // row: the frames of tick k; before tick 0 the controller frames are the zero defaults
    let mut row = BusFrames::default();
    let probe_n = net.probe_ticks.min(ticks) as usize;
    let mut probe = (probe_n > 0).then(|| PlantProbe {
        bus_out_ns: Vec::with_capacity(probe_n),
        in_ns: std::array::from_fn(|_| Vec::with_capacity(probe_n)),
        all_in_ns: Vec::with_capacity(probe_n),
    });
    let t_start = Instant::now();
    // real time: tick k starts at t0 + k ms
    let t0 = Instant::now() + Duration::from_millis(2);
    let mut rt = net.realtime.then(|| RealtimeStats {
        lateness_ns: Vec::with_capacity(ticks as usize),
        response_ns: std::array::from_fn(|_| Vec::with_capacity(ticks as usize)),
        ..Default::default()
    });
    let names = UnitId::CONTROLLERS.map(UnitId::name);
    // real time: often enough that the launcher can say when a unit ended
    let progress_every = if net.realtime { 100 } else { PROGRESS_EVERY };
    let lost_after = net.lost_after_misses.max(1);
    // per unit: consecutive misses (all of them, and those of its own: see `answered` below)
    let mut miss_run = [0u64; 5];
    let mut own_miss_run = [0u64; 5];
    // ticks in a row on which no unit that is not lost answered
    let mut silent_run = 0u64;
    // the tick each lost unit was lost at
    let mut lost: [Option<u64>; 5] = [None; 5];
    // what Sensors(k) says about tick k - 1
    let mut net_bits = (0u32, 0u32);
    // processes that announced themselves during the run (restarts, swaps)
    let mut later: Vec<Announce> = Vec::new();
    for k in 0..ticks {
        if k % 64 == 0
            && let Some(limit) = net.max_wall
            && t_start.elapsed() > limit
        {
            break;
        }
        let probing = (k as usize) < probe_n;
        if let Some(rt) = rt.as_mut() {
            let deadline = t0 + Duration::from_millis(k);
            sleep_until(deadline);
            rt.lateness_ns.push(Instant::now().saturating_duration_since(deadline).as_nanos() as u64);
            // a unit restarted or swapped in says who it is first
            loop {
                match announce.receive() {
                    Ok(Some(sample)) => {
                        let a: Announce = *sample;
                        later_announcement(&a, k, &heard, &mut later, rt, &is_live);
                    }
                    Ok(None) => break,
                    Err(e) => return Err(NetError::Protocol(format!("receiving announcements: {e:?}"))),
                }
            }
            // a swap: the roster names another process from a tick on
            while let Ok(Some(r)) = roster_sub.receive() {
                roster = *r;
            }
            for u in UnitId::CONTROLLERS.iter() {
                let i = u.index();
                let (pid, prev, since) = (roster.pid[i], roster.prev_pid[i], roster.since_tick[i]);
                if prev != 0 && pid != 0 && k >= since && handed[i] != (pid, since) {
                    handed[i] = (pid, since);
                    let msg = format!("from pid {prev} to pid {pid} from tick {since}");
                    eprintln!("plant: {} handed over {msg}", u.name());
                    rt.events.push(NetEvent { tick: since, unit: *u, kind: NetEventKind::HandedOver, detail: msg });
                }
            }
            // the launcher saw a unit's process end: lost now, not after its misses
            while let Ok(Some(sample)) = down.receive() {
                let d: UnitDown = *sample;
                let Some(u) = UnitId::ALL.get(d.unit as usize).copied().filter(|u| is_live(*u)) else {
                    continue;
                };
                let i = u.index() - 1;
                let current = later.iter().rev().chain(heard.iter().flatten()).find(|a| a.unit_id() == Some(u));
                if lost[i].is_some() || current.is_some_and(|a| a.pid != d.pid) {
                    continue;
                }
                let how = if d.signal != 0 {
                    format!("was killed by signal {}", d.signal)
                } else {
                    format!("exited with status {}", d.exit_code)
                };
                let msg = format!("its process (pid {}) {how}", d.pid);
                eprintln!("plant: {} lost at tick {k}: {msg}; its safe state applies", u.name());
                rt.events.push(NetEvent { tick: k, unit: u, kind: NetEventKind::Lost, detail: msg });
                lost[i] = Some(k);
            }
        }
        // the bus frame: Sensors(k) and the controller frames of k - 1 (still in `row`)
        plant.bus_frame(&mut row);
        if rt.is_some() {
            (row.sensors.net_held_units_bits, row.sensors.net_lost_units_bits) = net_bits;
        }
        if probing && let Some(p) = probe.as_mut() {
            p.bus_out_ns.push(crate::clock::monotonic_ns());
        }
        bus_pub
            .send_copy(row)
            .map_err(|e| NetError::Protocol(format!("publishing the bus frame of tick {k}: {e:?}")))?;
        let sent = Instant::now();
        notify(&tick, TICK_EVENT, "tick")?;
        // which frames of k are in; not waited for: controllers that are not
        // live, and (real time) lost ones, whose frames are still taken
        let got = std::cell::Cell::new([false; 5]);
        let waived: [bool; 5] = std::array::from_fn(|i| !live[i] || lost[i].is_some());
        let rejoinable: [bool; 5] = std::array::from_fn(|i| live[i] && lost[i].is_some());
        let nominal = t0 + Duration::from_millis(k + 1);
        let realtime = rt.is_some();
        let arrived = std::cell::Cell::new([0u32; 5]);
        let collect_all = || {
            let before = got.get();
            let mut g = before;
            if live[0] {
                collect(&driver, k, &mut row.driver, &mut g[0], realtime)?;
            }
            if live[1] {
                collect(&hvc, k, &mut row.hvc, &mut g[1], realtime)?;
            }
            if live[2] {
                collect(&engine, k, &mut row.engine, &mut g[2], realtime)?;
            }
            if live[3] {
                collect(&mg1, k, &mut row.mg1, &mut g[3], realtime)?;
            }
            if live[4] {
                collect(&mg2, k, &mut row.mg2, &mut g[4], realtime)?;
            }
            got.set(g);
            let all = (0..5).all(|i| g[i] || waived[i]);
            // a lost unit may rejoin: its frame is waited for until the
            // tick's deadline (no longer: a late plant catching up gives it nothing)
            let all = all && ((0..5).all(|i| g[i] || !rejoinable[i]) || Instant::now() >= nominal);
            if g != before {
                if realtime {
                    let dt = sent.elapsed().as_nanos().min(u32::MAX as u128) as u32;
                    let mut a = arrived.get();
                    for i in 0..5 {
                        if g[i] && !before[i] {
                            a[i] = dt;
                        }
                    }
                    arrived.set(a);
                }
                if probing && let Some(p) = probe.as_mut() {
                    let now = crate::clock::monotonic_ns();
                    for i in 0..5 {
                        if g[i] && !before[i] {
                            p.in_ns[i].push(now);
                        }
                    }
                    if all {
                        p.all_in_ns.push(now);
                    }
                }
            }
            Ok(all)
        };
        let missing = || {
            let g = got.get();
            let missing: Vec<&str> = (0..5).filter(|&i| !g[i] && !waived[i]).map(|i| names[i]).collect();
            format!("frame of tick {k} from {}", missing.join(", "))
        };
        match rt.as_mut() {
            None => {
                wait_until(&node, &done, &net.wait, net.stall_timeout, collect_all, missing)?;
            }
            Some(rt) => {
                // until the next tick's deadline (and at least the answer
                // window); what is not in by then is held
                let next = (t0 + Duration::from_millis(k + 1)).max(sent + MIN_ANSWER_WINDOW);
                wait_until_deadline(&node, &done, next, collect_all)?;
                let g = got.get();
                let arrived = arrived.get();
                rt.ticks += 1;
                // a miss is a unit's own when the plant was on time and most of
                // the other units (not lost) answered: several missing together,
                // or a late plant, is the machine stalling
                let lost_before = lost;
                let on_time = rt.lateness_ns.last().is_some_and(|&l| l <= MIN_ANSWER_WINDOW.as_nanos() as u64);
                let answered = |i: usize| {
                    let others = (0..5).filter(|&j| j != i && live[j] && lost_before[j].is_none());
                    let (n, yes) = others.fold((0, 0), |(n, y), j| (n + 1, y + g[j] as u32));
                    on_time && n > 0 && 2 * yes > n
                };
                let mut any_miss = false;
                let mut held = 0u32;
                for i in 0..5 {
                    if !live[i] {
                        continue;
                    }
                    if g[i] {
                        if let Some(at) = lost[i].take() {
                            let msg = format!("its frames are back after {} ticks lost", k - at);
                            eprintln!("plant: {} rejoined at tick {k}: {msg}", names[i]);
                            rt.events.push(NetEvent {
                                tick: k,
                                unit: UnitId::CONTROLLERS[i],
                                kind: NetEventKind::Rejoined,
                                detail: msg,
                            });
                        }
                        miss_run[i] = 0;
                        own_miss_run[i] = 0;
                        rt.response_ns[i].push(arrived[i]);
                        continue;
                    }
                    held |= 1 << i;
                    if lost[i].is_some() {
                        rt.lost_ticks[i] += 1;
                        continue;
                    }
                    any_miss = true;
                    rt.misses[i] += 1;
                    miss_run[i] += 1;
                    rt.longest_miss_run[i] = rt.longest_miss_run[i].max(miss_run[i]);
                    if answered(i) {
                        own_miss_run[i] += 1;
                    }
                    if own_miss_run[i] >= lost_after {
                        let msg = format!(
                            "{} consecutive deadlines missed while the plant was on time and most others answered",
                            own_miss_run[i]
                        );
                        eprintln!("plant: {} lost at tick {k}: {msg}; its safe state applies", names[i]);
                        rt.events.push(NetEvent {
                            tick: k,
                            unit: UnitId::CONTROLLERS[i],
                            kind: NetEventKind::Lost,
                            detail: msg,
                        });
                        lost[i] = Some(k);
                        rt.lost_ticks[i] += 1;
                    }
                }
                if any_miss {
                    rt.ticks_with_a_miss += 1;
                }
                let alive = (0..5).any(|i| live[i] && lost[i].is_none());
                silent_run =
                    if alive && (0..5).all(|i| !live[i] || lost[i].is_some() || !g[i]) { silent_run + 1 } else { 0 };
                if silent_run as f64 * 1e-3 > net.stall_timeout.as_secs_f64() {
                    return Err(NetError::Stalled(format!(
                        "no {} for {:.1} s",
                        missing(),
                        net.stall_timeout.as_secs_f64()
                    )));
                }
                let lost_now: [bool; 5] = std::array::from_fn(|i| lost[i].is_some());
                plant.safe_state(&mut row, lost_now);
                let lost_bits = (0..5).filter(|&i| lost_now[i]).fold(0u32, |b, i| b | 1 << i);
                net_bits = (held, lost_bits);
            }
        }
        observe(&row)?;
        plant.step(&row);
        if (k + 1) % progress_every == 0 {
            let _ = progress.send_copy(Progress { tick: k + 1, ticks_total: ticks });
            if terminating(&node) {
                return Err(NetError::Terminated);
            }
        }
    }
    if let Some(rt) = rt.as_mut() {
        // the last tick lasts its full period too: n ticks take n ms
        let end = t0 + Duration::from_millis(rt.ticks);
        sleep_until(end);
        rt.span_ns = Instant::now().saturating_duration_since(t0).as_nanos() as u64;
    }
    let _ = progress.send_copy(Progress { tick: ticks, ticks_total: ticks });
    notify(&tick, END_EVENT, "tick")?;
    let mut announcements: Vec<Announce> = heard.into_iter().flatten().collect();
    announcements.extend(later);
    Ok(PlantEnd { announcements, probe, realtime: rt })
}

/// An announcement heard during a real-time run: a restarted or swapped-in
/// process of a live unit, checked like one before tick 0 (an event either
/// way; a refused process's frames cannot reach the plant: its frame
/// services refuse it, iceoryx2's `IncompatibleTypes`).
fn later_announcement(
    a: &Announce,
    k: u64,
    heard: &[Option<Announce>],
    later: &mut Vec<Announce>,
    rt: &mut RealtimeStats,
    is_live: &impl Fn(UnitId) -> bool,
) {
    let known = |pid: u32| heard.iter().flatten().chain(later.iter()).any(|h| h.pid == pid);
    if known(a.pid) || a.state != Announce::READY {
        return;
    }
    let (unit, kind, detail) = match check_announcement(a) {
        Ok(u) if u != UnitId::Plant && is_live(u) => (
            u,
            NetEventKind::Announced,
            format!(
                "pid {}, binary {}, build {}, interface {:016x} (this network's)",
                a.pid,
                a.binary(),
                a.build(),
                a.interface_hash
            ),
        ),
        Ok(u) => (u, NetEventKind::Refused, format!("pid {} ({}): not a unit this run has live", a.pid, a.binary())),
        Err(e) => (a.unit_id().unwrap_or(UnitId::Plant), NetEventKind::Refused, e.to_string()),
    };
    eprintln!("plant: {} {} at tick {k}: {detail}", unit.name(), kind.name());
    rt.events.push(NetEvent { tick: k, unit, kind, detail });
    later.push(*a);
}

/// Waits (polling, yielding, or blocking in slices) until `ready` holds or
/// `deadline` passes; `Ok(false)` when it passed.
fn wait_until_deadline<S: Service>(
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

fn collect<S: Service, T: Frame>(
    sub: &Subscriber<S, T, ()>,
    tick: u64,
    slot: &mut T,
    got: &mut bool,
    realtime: bool,
) -> Result<(), NetError> {
    loop {
        match sub.receive() {
            Ok(Some(f)) => {
                let f = *f;
                // real time: a frame of an earlier tick came after its deadline; it was held, this one goes
                if realtime && f.tick() < tick {
                    continue;
                }
                if f.tick() != tick || *got {
                    return Err(NetError::Protocol(format!(
                        "unexpected `{}` frame of tick {} while collecting tick {tick}",
                        T::NAME,
                        f.tick()
                    )));
                }
                *slot = f;
                *got = true;
            }
            Ok(None) => return Ok(()),
            Err(e) => return Err(NetError::Protocol(format!("receiving `{}`: {e:?}", T::NAME))),
        }
    }
}

#[cfg(test)]
mod tests;
