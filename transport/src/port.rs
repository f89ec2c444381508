//! Ports: an [`Outbox`] publishes a topic, an [`Inbox`] receives it, and an
//! [`Endpoint`] is the node of a process outside the lockstep (the
//! launcher, `launch swap`) that opens them.

use std::fmt::Debug;
use std::path::Path;

use iceoryx2::node::Node;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;

use crate::NetError;
use crate::service::{Topic, outside_node, pubsub, setup};

/// Publishes one topic.
pub struct Outbox<S: Service, T: Debug + ZeroCopySend + Copy + 'static> {
    publisher: Publisher<S, T, ()>,
    name: &'static str,
}

impl<S: Service, T: Debug + ZeroCopySend + Copy + 'static> Debug for Outbox<S, T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Outbox({})", self.name)
    }
}

impl<S: Service, T: Debug + ZeroCopySend + Copy + 'static> Outbox<S, T> {
    pub fn create(node: &Node<S>, topic: &Topic<T>) -> Result<Outbox<S, T>, NetError> {
        let publisher = pubsub(node, topic)?
            .publisher_builder()
            .create()
            .map_err(|e| setup(format!("publisher `{}`", topic.name), e))?;
        Ok(Outbox { publisher, name: topic.name })
    }

    pub fn send(&self, value: T) -> Result<(), NetError> {
        self.publisher
            .send_copy(value)
            .map(|_| ())
            .map_err(|e| NetError::Protocol(format!("publishing `{}`: {e:?}", self.name)))
    }

    /// Connects to subscribers that came since (so the next send is not the slow one).
    pub fn connect(&self) {
        let _ = self.publisher.update_connections();
    }
}

/// Receives one topic.
pub struct Inbox<S: Service, T: Debug + ZeroCopySend + Copy + 'static> {
    subscriber: Subscriber<S, T, ()>,
    name: &'static str,
}

impl<S: Service, T: Debug + ZeroCopySend + Copy + 'static> Debug for Inbox<S, T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Inbox({})", self.name)
    }
}

impl<S: Service, T: Debug + ZeroCopySend + Copy + 'static> Inbox<S, T> {
    /// Holds up to `buffer` samples not yet received.
    pub fn create(node: &Node<S>, topic: &Topic<T>, buffer: usize) -> Result<Inbox<S, T>, NetError> {
        let subscriber = pubsub(node, topic)?
            .subscriber_builder()
            .buffer_size(buffer)
            .create()
            .map_err(|e| setup(format!("subscriber `{}`", topic.name), e))?;
        Ok(Inbox { subscriber, name: topic.name })
    }

    /// The next sample, if one is queued.
    pub fn next(&self) -> Result<Option<T>, NetError> {
        self.subscriber
            .receive()
            .map(|s| s.map(|s| *s))
            .map_err(|e| NetError::Protocol(format!("receiving `{}`: {e:?}", self.name)))
    }

    /// Every queued sample.
    pub fn drain(&self) -> Result<Vec<T>, NetError> {
        let mut out = Vec::new();
        while let Some(v) = self.next()? {
            out.push(v);
        }
        Ok(out)
    }

    /// The last queued sample, and how many there were.
    pub fn latest(&self) -> Result<(Option<T>, usize), NetError> {
        let (mut last, mut n) = (None, 0);
        while let Some(v) = self.next()? {
            last = Some(v);
            n += 1;
        }
        Ok((last, n))
    }

    pub fn connect(&self) {
        let _ = self.subscriber.update_connections();
    }
}

/// The node of a process outside the lockstep, with which it opens inboxes
/// and outboxes on a run's topics. It leaves signal handling to its process.
pub struct Endpoint<S: Service> {
    node: Node<S>,
}

impl<S: Service> Debug for Endpoint<S> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Endpoint")
    }
}

impl<S: Service> Endpoint<S> {
    pub fn open(prefix: &str, root: &Path, name: &str) -> Result<Endpoint<S>, NetError> {
        Ok(Endpoint { node: outside_node::<S>(prefix, root, name)? })
    }

    pub fn inbox<T: Debug + ZeroCopySend + Copy + 'static>(&self, topic: &Topic<T>) -> Result<Inbox<S, T>, NetError> {
        Inbox::create(&self.node, topic, 8)
    }

    /// An inbox holding up to the topic's most samples (a reader that takes them in bursts).
    pub fn inbox_buffered<T: Debug + ZeroCopySend + Copy + 'static>(
        &self,
        topic: &Topic<T>,
    ) -> Result<Inbox<S, T>, NetError> {
        Inbox::create(&self.node, topic, topic.max_buffer)
    }

    pub fn outbox<T: Debug + ZeroCopySend + Copy + 'static>(&self, topic: &Topic<T>) -> Result<Outbox<S, T>, NetError> {
        Outbox::create(&self.node, topic)
    }
}
