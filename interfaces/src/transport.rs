//! The transport a node talks through: one publisher or subscriber per port, each message a
//! [`Header`] and a slice of elements. Publishers lend slices of the transport's memory and
//! subscribers hand out the received ones in place, so the numerics write and read straight in
//! shared memory (for iceoryx2) and never see the transport. Messages of a port arrive in order, none skipped
//! or repeated; `receive_with` waits for the next one without spinning, up to a timeout.
//!
//! [`InProcess`] implements it for nodes that are threads of one process: for tests, and to
//! measure what the process boundary costs.

use crate::ports::Header;
use iceoryx2::prelude::ZeroCopySend;
use std::any::Any;
use std::collections::{HashMap, VecDeque};
use std::fmt::Debug;
use std::ops::{Deref, DerefMut};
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
    /// A slice of the transport's memory, lent until it is sent.
    type Loan: DerefMut<Target = [T]>;
    /// Lend a slice of `len` elements (default-initialised).
    fn loan(&mut self, len: usize) -> Result<Self::Loan, TransportError>;
    /// Publish a lent slice with `header` (its `count` set to the slice's length).
    fn send(&mut self, loan: Self::Loan, header: Header) -> Result<(), TransportError>;

    /// Loan, fill and send in one call.
    fn publish_with(
        &mut self,
        header: Header,
        len: usize,
        fill: &mut dyn FnMut(&mut [T]),
    ) -> Result<(), TransportError> {
        let mut loan = self.loan(len)?;
        fill(&mut loan);
        self.send(loan, header)
    }
}

pub trait Subscriber<T: Element> {
    /// A received slice, held in the transport's memory until dropped.
    type Sample: Deref<Target = [T]>;
    /// Wait up to `timeout` for the next message.
    fn receive(&mut self, timeout: Duration) -> Result<(Header, Self::Sample), TransportError>;

    /// Receive and lend the message to `read`.
    fn receive_with<R>(
        &mut self,
        timeout: Duration,
        read: impl FnOnce(&Header, &[T]) -> R,
    ) -> Result<R, TransportError> {
        let (header, sample) = self.receive(timeout)?;
        Ok(read(&header, &sample))
    }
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

/// A buffer of an in-process port, lent to the publisher.
#[derive(Debug)]
pub struct InProcessLoan<T>(Vec<T>);

impl<T> Deref for InProcessLoan<T> {
    type Target = [T];
    fn deref(&self) -> &[T] {
        &self.0
    }
}
impl<T> DerefMut for InProcessLoan<T> {
    fn deref_mut(&mut self) -> &mut [T] {
        &mut self.0
    }
}

/// A received in-process message; its buffer goes back to the port when dropped.
#[derive(Debug)]
pub struct InProcessSample<T> {
    buffer: Vec<T>,
    channel: Arc<Channel<T>>,
}

impl<T> Deref for InProcessSample<T> {
    type Target = [T];
    fn deref(&self) -> &[T] {
        &self.buffer
    }
}

impl<T> Drop for InProcessSample<T> {
    fn drop(&mut self) {
        if let Ok(mut q) = self.channel.state.lock() {
            q.free.push(std::mem::take(&mut self.buffer));
        }
    }
}

impl<T: Element> Publisher<T> for InProcessPublisher<T> {
    type Loan = InProcessLoan<T>;

    fn loan(&mut self, len: usize) -> Result<InProcessLoan<T>, TransportError> {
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
        Ok(InProcessLoan(buffer))
    }

    fn send(&mut self, loan: InProcessLoan<T>, mut header: Header) -> Result<(), TransportError> {
        header.count = loan.0.len() as u64;
        let mut q = self
            .channel
            .state
            .lock()
            .map_err(|_| poisoned(&self.port))?;
        q.messages.push_back((header, loan.0));
        drop(q);
        self.channel.arrived.notify_all();
        Ok(())
    }
}

impl<T: Element> Subscriber<T> for InProcessSubscriber<T> {
    type Sample = InProcessSample<T>;

    fn receive(
        &mut self,
        timeout: Duration,
    ) -> Result<(Header, InProcessSample<T>), TransportError> {
        let deadline = Instant::now() + timeout;
        let mut q = self
            .channel
            .state
            .lock()
            .map_err(|_| poisoned(&self.port))?;
        loop {
            if let Some((header, buffer)) = q.messages.pop_front() {
                return Ok((
                    header,
                    InProcessSample {
                        buffer,
                        channel: self.channel.clone(),
                    },
                ));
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
