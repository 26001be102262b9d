//! The transport a node talks through: one publisher or subscriber per port, each message a
//! [`Header`] and a slice of elements. Publishers lend slices of the transport's memory, not
//! initialised, that the numerics write once in place (`write_fn`, [`Loan::write_chunks`],
//! [`Loan::write_slice`]);
//! subscribers hand out the received ones in place, so the numerics write and read straight in
//! shared memory (for iceoryx2) and never see the transport: a message of n elements costs one
//! write of n elements. Messages of a port arrive in order, none skipped or repeated;
//! `receive_with` waits for the next one up to a timeout (how it waits is the transport's:
//! iceoryx2 polls briefly, then sleeps on an event).
//!
//! [`InProcess`] implements it for nodes that are threads of one process: for tests, and to
//! measure what the process boundary costs.

use crate::ports::Header;
use iceoryx2::prelude::ZeroCopySend;
use std::any::Any;
use std::collections::{HashMap, VecDeque};
use std::fmt::Debug;
use std::ops::Deref;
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
    #[error("port {port}: a loan was sent without being written")]
    Unwritten { port: String },
    #[error("port {port}: {why}")]
    Failed { port: String, why: String },
}

/// A slice of `len()` elements lent for writing: its memory is not initialised until written,
/// and it is written whole, once (a second write replaces the first).
pub trait Loan<T: Element> {
    fn len(&self) -> usize;
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Write the elements a chunk at a time, in order: `fill(start, chunk)` sets the elements
    /// `start .. start + chunk.len()` (a chunk holds what it held before; its length is up to
    /// [`CHUNK`], or the whole loan where the loan is plain memory). One call per chunk keeps
    /// the per-element work inlined; the chunk lives in cache, and the loan's memory is
    /// written once.
    fn write_chunks(&mut self, fill: &mut dyn FnMut(usize, &mut [T]));
    /// Copy `data` in; it must hold exactly `len()` elements.
    fn write_slice(&mut self, data: &[T]) -> Result<(), LoanLengthError>;
    /// The elements written, or `None` while the loan is not written.
    fn written(&self) -> Option<&[T]>;
}

/// Elements per chunk of [`Loan::write_chunks`] where the loan's memory is not initialised:
/// 12 KiB of Vec3, well inside a core's L1 cache.
pub const CHUNK: usize = 512;

/// Element-wise writing of any loan, through its chunks.
pub trait WriteFn<T: Element>: Loan<T> {
    /// Write element k as `value(k)`, for k = 0, 1, … `len() − 1` in order.
    fn write_fn(&mut self, mut value: impl FnMut(usize) -> T) {
        self.write_chunks(&mut |start, chunk| {
            for (j, v) in chunk.iter_mut().enumerate() {
                *v = value(start + j);
            }
        });
    }
}
impl<T: Element, L: Loan<T> + ?Sized> WriteFn<T> for L {}

/// A slice written into a loan of another length.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("{given} elements written into a loan of {len}")]
pub struct LoanLengthError {
    pub given: usize,
    pub len: usize,
}

/// Vectors and arrays are loans of their length, always written (for components run without a
/// transport: tests and the in-process harness).
macro_rules! owned_loan {
    ($($t:ty, $($n:ident)?;)*) => {$(
        impl<T: Element, $(const $n: usize)?> Loan<T> for $t {
            fn len(&self) -> usize {
                self[..].len()
            }
            fn write_chunks(&mut self, fill: &mut dyn FnMut(usize, &mut [T])) {
                if !self[..].is_empty() {
                    fill(0, &mut self[..]);
                }
            }
            fn write_slice(&mut self, data: &[T]) -> Result<(), LoanLengthError> {
                check_length(data.len(), self[..].len())?;
                self.copy_from_slice(data);
                Ok(())
            }
            fn written(&self) -> Option<&[T]> {
                Some(&self[..])
            }
        }
    )*};
}
owned_loan!(Vec<T>, ; [T; N], N;);

fn check_length(given: usize, len: usize) -> Result<(), LoanLengthError> {
    if given == len {
        Ok(())
    } else {
        Err(LoanLengthError { given, len })
    }
}

pub trait Publisher<T: Element> {
    /// A slice of the transport's memory, lent until it is sent or dropped.
    type Loan: Loan<T>;
    /// Lend a slice of `len` elements, not initialised.
    fn loan(&mut self, len: usize) -> Result<Self::Loan, TransportError>;
    /// Publish a written loan with `header` (its `count` set to the slice's length); a loan
    /// never written is refused ([`TransportError::Unwritten`]).
    fn send(&mut self, loan: Self::Loan, header: Header) -> Result<(), TransportError>;

    /// Loan, write element k as `value(k)` and send, in one call, the elements written
    /// straight in (without the chunk of [`Loan::write_chunks`]).
    fn publish_fn(
        &mut self,
        header: Header,
        len: usize,
        value: impl FnMut(usize) -> T,
    ) -> Result<(), TransportError>;

    /// Loan, copy `data` in and send, in one call.
    fn publish_slice(&mut self, header: Header, data: &[T]) -> Result<(), TransportError> {
        let mut loan = self.loan(data.len())?;
        loan.write_slice(data)
            .expect("a loan of the data's own length takes it");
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

/// A buffer of an in-process port (reused, emptied), lent to the publisher.
#[derive(Debug)]
pub struct InProcessLoan<T> {
    buffer: Vec<T>,
    len: usize,
}

impl<T: Element> Loan<T> for InProcessLoan<T> {
    fn len(&self) -> usize {
        self.len
    }
    fn write_chunks(&mut self, fill: &mut dyn FnMut(usize, &mut [T])) {
        self.buffer.clear();
        let buffer = &mut self.buffer;
        let mut chunk = [T::default(); CHUNK];
        let mut start = 0;
        while start < self.len {
            let n = CHUNK.min(self.len - start);
            fill(start, &mut chunk[..n]);
            buffer.extend_from_slice(&chunk[..n]);
            start += n;
        }
    }
    fn write_slice(&mut self, data: &[T]) -> Result<(), LoanLengthError> {
        check_length(data.len(), self.len)?;
        self.buffer.clear();
        self.buffer.extend_from_slice(data);
        Ok(())
    }
    fn written(&self) -> Option<&[T]> {
        (self.buffer.len() == self.len).then_some(&self.buffer[..])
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
        buffer.reserve(len);
        Ok(InProcessLoan { buffer, len })
    }

    fn publish_fn(
        &mut self,
        header: Header,
        len: usize,
        value: impl FnMut(usize) -> T,
    ) -> Result<(), TransportError> {
        let mut loan = self.loan(len)?;
        loan.buffer.extend((0..len).map(value));
        self.send(loan, header)
    }

    fn send(&mut self, loan: InProcessLoan<T>, mut header: Header) -> Result<(), TransportError> {
        if loan.written().is_none() {
            return Err(TransportError::Unwritten {
                port: self.port.clone(),
            });
        }
        header.count = loan.len as u64;
        let mut q = self
            .channel
            .state
            .lock()
            .map_err(|_| poisoned(&self.port))?;
        q.messages.push_back((header, loan.buffer));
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
