//! A run's iceoryx2 plumbing: its configuration (prefix and root), nodes,
//! and the services with the network's settings, each named once as a
//! [`Topic`] with its payload, history and type name.
//!
//! Services, under the run's prefix: `bus` (the plant's [`BusFrames`] of
//! each tick), one per controller frame (`driver`, `hvc`, `engine`, `mg1`,
//! `mg2`; the plant subscribes), `announce` (each unit's [`Announce`] before
//! tick 0, and a restarted one's during a run), `progress` (the plant's,
//! for the launcher), real time only: `down` (launcher -> plant: a unit's
//! process ended), `roster` (launcher -> units: who speaks), `swap` and
//! `swap_reply` (`launch swap` <-> launcher); for the views: `monitor`
//! (the plant's snapshots), `rows` (every tick's frames, in batches) and
//! `calibrate_in` (a view's calibrations, to the plant), `override_in`
//! (frame fields a CAN client sends, to the plant); and two events:
//! `tick` (the bus frame of `k` is out, or the run has ended) and `done` (a
//! controller's frame of `k` is out).

use std::fmt::Debug;
use std::marker::PhantomData;
use std::path::Path;

use bus::calibration::{BUFFER, HISTORY};
use bus::{Announce, BusFrames, CalEvent, Frame, INTERFACE_HASH};
use iceoryx2::node::Node;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::publish_subscribe::{PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError};
use iceoryx2::service::port_factory::{event as event_factory, publish_subscribe as pubsub_factory};

use crate::NetError;
use crate::messages::{Progress, Roster, Rows, Snapshot, SwapReply, SwapRequest, UnitDown};

/// Event id: `Sensors(k)` is out (on `tick`), a frame of `k` is out (on `done`).
pub const TICK_EVENT: usize = 1;
/// Event id: the run is over.
pub const END_EVENT: usize = 2;

pub(crate) fn setup(what: impl Into<String>, e: impl Debug) -> NetError {
    NetError::Setup { what: what.into(), detail: format!("{e:?}") }
}

/// A publish-subscribe service of the network: its name, history and
/// payload type name (iceoryx2 refuses a service opened with another).
#[derive(Debug)]
pub struct Topic<T> {
    pub name: &'static str,
    pub history: usize,
    pub type_name: &'static str,
    /// The most samples a subscriber may hold (and so the most history).
    pub max_buffer: usize,
    /// The most subscribers.
    pub max_subscribers: usize,
    payload: PhantomData<fn() -> T>,
}

impl<T> Topic<T> {
    pub const fn new(name: &'static str, history: usize, type_name: &'static str) -> Topic<T> {
        Topic { name, history, type_name, max_buffer: 8, max_subscribers: 8, payload: PhantomData }
    }

    /// The topic with subscribers holding up to `max_buffer` samples.
    pub const fn with_buffer(self, max_buffer: usize) -> Topic<T> {
        Topic { max_buffer, ..self }
    }

    /// The topic with at most `max_subscribers` subscribers (a large payload's).
    pub const fn with_subscribers(self, max_subscribers: usize) -> Topic<T> {
        Topic { max_subscribers, ..self }
    }
}

pub const BUS: Topic<BusFrames> = Topic::new("bus", 0, "bus::BusFrames");
pub const ANNOUNCE: Topic<Announce> = Topic::new("announce", 0, "bus::Announce.v2");
/// History 1: a late watcher reads the latest.
pub const PROGRESS: Topic<Progress> = Topic::new("progress", 1, "bus::Progress.v1");
pub const DOWN: Topic<UnitDown> = Topic::new("down", 0, "bus::UnitDown.v1");
/// History 1: a process that starts late reads the latest.
pub const ROSTER: Topic<Roster> = Topic::new("roster", 1, "bus::Roster.v1");
pub const SWAP: Topic<SwapRequest> = Topic::new("swap", 0, "bus::SwapRequest.v1");
pub const SWAP_REPLY: Topic<SwapReply> = Topic::new("swap_reply", 0, "bus::SwapReply.v1");
/// History 1: a watcher that comes late reads the latest.
pub const MONITOR: Topic<Snapshot> = Topic::new("monitor", 1, "transport::MonitorSnapshot.v1");
/// The plant's calibration events (history: a unit started during a run
/// catches up on the latest [`HISTORY`]).
pub const CALIBRATE: Topic<CalEvent> = Topic::new("calibrate", HISTORY, "bus::CalEvent.v1").with_buffer(BUFFER);

/// Every tick's frames in batches (the browser desk). Subscribers hold
/// 64 batches (2 s of real time, 2048 ticks); at most 4 of them.
pub const ROWS: Topic<Rows> = Topic::new("rows", 0, "transport::Rows.v1").with_buffer(ROWS_BUFFER).with_subscribers(4);
/// The batches a [`ROWS`] subscriber holds.
pub const ROWS_BUFFER: usize = 64;
/// Calibration events a view outside the plant asks for (the browser
/// desk's sliders), to the plant, which checks them against the run's
/// characteristics and applies them at the next tick boundary, as XCP's.
pub const CALIBRATE_IN: Topic<CalEvent> =
    Topic::new("calibrate_in", 0, "bus::CalEvent.v1").with_buffer(bus::calibration::BUFFER);

/// Frame fields a CAN client sends (`launch run --can-server`), to the plant, applied at the next tick.
pub const OVERRIDE_IN: Topic<crate::messages::FrameOverride> =
    Topic::new("override_in", 0, "transport::FrameOverride.v1").with_buffer(OVERRIDE_BUFFER);
/// The overrides the plant's inbox holds between two ticks (more are dropped, by the service).
pub const OVERRIDE_BUFFER: usize = 64;

/// A controller frame's service: the frame's short name and type name.
pub const fn frame_topic<F: Frame>() -> Topic<F> {
    Topic::new(F::NAME, 0, F::TYPE_NAME)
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
    // No scan for dead nodes when a node is created or dropped: iceoryx2
    // 0.10 waits forever on a shared-memory segment its creator was killed
    // before sizing (seen: a launcher hung in its nodes' drop after a
    // refused unit was stopped). A run's dead nodes are the launcher's to
    // clean, explicitly (`cleanup_dead_nodes`, and its files at the end).
    cfg.global.node.cleanup_dead_nodes_on_creation = false;
    cfg.global.node.cleanup_dead_nodes_on_destruction = false;
    Ok(cfg)
}

/// Creates this process's node of the run. SIGINT and SIGTERM become
/// termination requests the loops check.
pub fn node<S: Service>(cfg: &Config, name: &str) -> Result<Node<S>, NetError> {
    node_with(cfg, name, SignalHandlingMode::HandleTerminationRequests)
}

/// A node of a run for a process outside the lockstep (the launcher, `launch
/// swap`): it leaves signal handling to its process.
pub fn outside_node<S: Service>(prefix: &str, root: &Path, name: &str) -> Result<Node<S>, NetError> {
    node_with::<S>(&config(prefix, root)?, name, SignalHandlingMode::Disabled)
}

fn node_with<S: Service>(cfg: &Config, name: &str, mode: SignalHandlingMode) -> Result<Node<S>, NetError> {
    let n = NodeName::new(name).map_err(|e| setup(format!("node name `{name}`"), e))?;
    let node = NodeBuilder::new()
        .name(&n)
        .config(cfg)
        .signal_handling_mode(mode)
        .create::<S>()
        .map_err(|e| setup(format!("the iceoryx2 node `{name}`"), e))?;
    close_global_segment(&cfg.global.prefix.to_string());
    Ok(node)
}

/// iceoryx2 0.10 makes a prefix's global management segment (the node
/// registry in `/dev/shm`) readable and writable by every user, by design
/// (`GlobalManagementSegment::open_or_create`, global access): a run's
/// processes are all one user's, so each one closes it to others (0600)
/// as soon as its node is made, the first one within microseconds of its
/// creation.
fn close_global_segment(prefix: &str) {
    use std::os::unix::fs::PermissionsExt;
    let Ok(dir) = std::fs::read_dir("/dev/shm") else { return };
    for e in dir.filter_map(|e| e.ok()) {
        let n = e.file_name();
        let n = n.to_string_lossy();
        if n.starts_with(prefix)
            && n.ends_with(".global_mgmt")
            && e.metadata().is_ok_and(|m| m.permissions().mode() & 0o077 != 0)
        {
            let _ = std::fs::set_permissions(e.path(), std::fs::Permissions::from_mode(0o600));
        }
    }
}

fn service_name(name: &str) -> Result<ServiceName, NetError> {
    ServiceName::new(name).map_err(|e| setup(format!("service name `{name}`"), e))
}

/// Opens (or creates) a topic's service with the network's settings.
pub fn pubsub<S: Service, T: Debug + ZeroCopySend + Copy + 'static>(
    node: &Node<S>,
    topic: &Topic<T>,
) -> Result<pubsub_factory::PortFactory<S, T, ()>, NetError> {
    node.service_builder(&service_name(topic.name)?)
        .publish_subscribe::<T>()
        .max_publishers(8)
        .max_subscribers(topic.max_subscribers)
        .max_nodes(16)
        .history_size(topic.history)
        .subscriber_max_buffer_size(topic.max_buffer)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| match e {
            PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(
                PublishSubscribeOpenError::IncompatibleTypes,
            ) => NetError::IncompatibleTypes {
                service: topic.name.to_string(),
                type_name: topic.type_name,
                hash: INTERFACE_HASH,
            },
            other => setup(format!("service `{}`", topic.name), other),
        })
}

/// Opens (or creates) an event service with the network's settings.
pub fn event<S: Service>(node: &Node<S>, name: &str) -> Result<event_factory::PortFactory<S>, NetError> {
    node.service_builder(&service_name(name)?)
        .event()
        .max_notifiers(8)
        .max_listeners(8)
        .max_nodes(16)
        .event_id_max_value(4)
        .open_or_create()
        .map_err(|e| setup(format!("event `{name}`"), e))
}

/// A listener on an event service (created with the network's settings).
pub fn listener<S: Service>(node: &Node<S>, name: &str) -> Result<Listener<S>, NetError> {
    event::<S>(node, name)?.listener_builder().create().map_err(|e| setup(format!("listener `{name}`"), e))
}

/// A notifier on an event service (created with the network's settings).
pub fn notifier<S: Service>(node: &Node<S>, name: &str) -> Result<Notifier<S>, NetError> {
    event::<S>(node, name)?.notifier_builder().create().map_err(|e| setup(format!("notifier `{name}`"), e))
}

/// Notifies with an event id.
pub fn notify<S: Service>(n: &Notifier<S>, id: usize, what: &str) -> Result<(), NetError> {
    n.notify_with_custom_event_id(EventId::new(id))
        .map(|_| ())
        .map_err(|e| NetError::Protocol(format!("notifying `{what}`: {e:?}")))
}

/// Removes the stale resources of every dead node of a run (its processes
/// were killed). Returns how many nodes were cleaned.
pub fn cleanup_dead_nodes(prefix: &str, root: &Path) -> Result<usize, NetError> {
    let cfg = config(prefix, root)?;
    let mut cleaned = 0;
    Node::<ipc::Service>::list(&cfg, |state| {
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
