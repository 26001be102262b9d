//! The transport a node talks through: one publisher or subscriber per port, each message a
//! [`Header`] and a slice of elements. Writing and reading go through closures on slices the
//! transport lends, so the numerics write straight into the transport's memory (shared memory
//! for iceoryx2) and never see the transport. Messages of a port arrive in order, none skipped
//! or repeated; `receive_with` waits for the next one without spinning, up to a timeout.
//!
//! [`InProcess`] implements it for nodes that are threads of one process: for tests, and to
//! measure what the process boundary costs.

use crate::ports::Header;
use iceoryx2::prelude::ZeroCopySend;
use std::any::Any;
use std::collections::{HashMap, VecDeque};
use std::fmt::Debug;
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

/// What a port can carry.
pub trait Element: Copy + Default + Debug + Send + Sync + ZeroCopySend + 'static {}
impl<T: Copy + Default + Debug + Send + Sync + ZeroCopySend + 'static> Element for T {}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TransportError {
    #[error("port {port}: nothing arrived within {waited:?}")]
    Timeout { port: String, waited: Duration },
    #[error("port {port}: message of {len} elements exceeds the port's maximum {max}")]
    TooLong {
        port: String,
        len: usize,
        max: usize,
    },
    #[error("port {port}: {why}")]
    Failed { port: String, why: String },
}

pub trait Publisher<T: Element> {
    /// Lend a slice of `len` elements to `fill`, then publish it with `header` (its `count` set
    /// to `len`).
    fn publish_with(
        &mut self,
        header: Header,
        len: usize,
        fill: &mut dyn FnMut(&mut [T]),
    ) -> Result<(), TransportError>;
}

pub trait Subscriber<T: Element> {
    /// Wait up to `timeout` for the next message and lend it to `read`.
    fn receive_with<R>(
        &mut self,
        timeout: Duration,
        read: impl FnOnce(&Header, &[T]) -> R,
    ) -> Result<R, TransportError>;
}

pub trait Transport {
    type Pub<T: Element>: Publisher<T>;
    type Sub<T: Element>: Subscriber<T>;
    /// A publisher on `port` for messages of at most `max_len` elements.
    fn publisher<T: Element>(
        &self,
        port: &str,
        max_len: usize,
    ) -> Result<Self::Pub<T>, TransportError>;
    fn subscriber<T: Element>(&self, port: &str) -> Result<Self::Sub<T>, TransportError>;
}

/// One port's queue of messages, with the buffers of consumed ones kept for reuse.
#[derive(Debug)]
struct Channel<T> {
    state: Mutex<Queue<T>>,
    arrived: Condvar,
}

#[derive(Debug)]
struct Queue<T> {
    messages: VecDeque<(Header, Vec<T>)>,
    free: Vec<Vec<T>>,
}

/// Ports of threads in one process. Cloning shares the ports.
#[derive(Debug, Clone, Default)]
pub struct InProcess {
    ports: Arc<Mutex<HashMap<String, Arc<dyn Any + Send + Sync>>>>,
}

impl InProcess {
    pub fn new() -> InProcess {
        InProcess::default()
    }

    fn channel<T: Element>(&self, port: &str) -> Result<Arc<Channel<T>>, TransportError> {
        let mut ports = self.ports.lock().map_err(|_| TransportError::Failed {
            port: port.into(),
            why: "port table poisoned by a panicked thread".into(),
        })?;
        let entry = ports.entry(port.to_string()).or_insert_with(|| {
            Arc::new(Channel::<T> {
                state: Mutex::new(Queue {
                    messages: VecDeque::new(),
                    free: Vec::new(),
                }),
                arrived: Condvar::new(),
            })
        });
        entry
            .clone()
            .downcast::<Channel<T>>()
            .map_err(|_| TransportError::Failed {
                port: port.into(),
                why: "opened with another element type".into(),
            })
    }
}

#[derive(Debug)]
pub struct InProcessPublisher<T> {
    port: String,
    max_len: usize,
    channel: Arc<Channel<T>>,
}

#[derive(Debug)]
pub struct InProcessSubscriber<T> {
    port: String,
    channel: Arc<Channel<T>>,
}

fn poisoned(port: &str) -> TransportError {
    TransportError::Failed {
        port: port.into(),
        why: "queue poisoned by a panicked thread".into(),
    }
}

impl<T: Element> Publisher<T> for InProcessPublisher<T> {
    fn publish_with(
        &mut self,
        mut header: Header,
        len: usize,
        fill: &mut dyn FnMut(&mut [T]),
    ) -> Result<(), TransportError> {
        if len > self.max_len {
            return Err(TransportError::TooLong {
                port: self.port.clone(),
                len,
                max: self.max_len,
            });
        }
        let mut buffer = {
            let mut q = self
                .channel
                .state
                .lock()
                .map_err(|_| poisoned(&self.port))?;
            q.free.pop().unwrap_or_default()
        };
        buffer.clear();
        buffer.resize(len, T::default());
        fill(&mut buffer);
        header.count = len as u64;
        let mut q = self
            .channel
            .state
            .lock()
            .map_err(|_| poisoned(&self.port))?;
        q.messages.push_back((header, buffer));
        drop(q);
        self.channel.arrived.notify_all();
        Ok(())
    }
}

impl<T: Element> Subscriber<T> for InProcessSubscriber<T> {
    fn receive_with<R>(
        &mut self,
        timeout: Duration,
        read: impl FnOnce(&Header, &[T]) -> R,
    ) -> Result<R, TransportError> {
        let deadline = Instant::now() + timeout;
        let mut q = self
            .channel
            .state
            .lock()
            .map_err(|_| poisoned(&self.port))?;
        loop {
            if let Some((header, buffer)) = q.messages.pop_front() {
                drop(q);
                let r = read(&header, &buffer);
                let mut q = self
                    .channel
                    .state
                    .lock()
                    .map_err(|_| poisoned(&self.port))?;
                q.free.push(buffer);
                return Ok(r);
            }
            let now = Instant::now();
            if now >= deadline {
                return Err(TransportError::Timeout {
                    port: self.port.clone(),
                    waited: timeout,
                });
            }
            q = self
                .channel
                .arrived
                .wait_timeout(q, deadline - now)
                .map_err(|_| poisoned(&self.port))?
                .0;
        }
    }
}

impl Transport for InProcess {
    type Pub<T: Element> = InProcessPublisher<T>;
    type Sub<T: Element> = InProcessSubscriber<T>;

    fn publisher<T: Element>(
        &self,
        port: &str,
        max_len: usize,
    ) -> Result<InProcessPublisher<T>, TransportError> {
        Ok(InProcessPublisher {
            port: port.into(),
            max_len,
            channel: self.channel::<T>(port)?,
        })
    }

    fn subscriber<T: Element>(&self, port: &str) -> Result<InProcessSubscriber<T>, TransportError> {
        Ok(InProcessSubscriber {
            port: port.into(),
            channel: self.channel::<T>(port)?,
        })
    }
}
