//! The iceoryx2 transport: zero-copy publish-subscribe of dynamically sized slices in shared
//! memory between processes. Every port of a run is the service `cosim/<run id>/<port>`, with
//! the [`Header`] as iceoryx2 user header, and an event service `cosim/<run id>/<port>/sent` that
//! the publisher notifies after each send, so a waiting subscriber sleeps (event mode) instead
//! of polling. Event mode first polls for a short, bounded time ([`DEFAULT_SPIN`]) before it
//! sleeps, so that a reply that comes at once costs no wake-up (a hybrid wait); spin mode polls
//! without end, for the lowest latency on a dedicated core.
//!
//! Nothing is dropped or overwritten: safe overflow is off and a full subscriber buffer blocks
//! the publisher, so under lockstep every message arrives once, in order.

use crate::ports::Header;
use crate::transport::{
    Element, Loan, LoanLengthError, Publisher, Subscriber, Transport, TransportError, CHUNK,
};
use iceoryx2::node::CleanupState;
use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher as IcePublisher;
use iceoryx2::port::subscriber::Subscriber as IceSubscriber;
use iceoryx2::prelude::*;
use iceoryx2::sample::Sample;
use iceoryx2::sample_mut::SampleMut;
use iceoryx2::sample_mut_uninit::SampleMutUninit;
use std::mem::MaybeUninit;
use std::ops::Deref;
use std::rc::Rc;
use std::time::{Duration, Instant};

/// How a subscriber waits for the next message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WaitMode {
    /// Poll for up to `spin`, then sleep on an event until the publisher notifies.
    Event { spin: Duration },
    /// Poll without sleeping.
    Spin,
}

/// How long event mode polls before it sleeps, unless told otherwise: far above a round trip
/// between two waiting processes (a few µs) and above a sleeping process's wake-up (30–70 µs
/// on the 2-core VM), so that two sides that both fell asleep once do not keep waking each
/// other (measured: with 50 µs a third of the table's rows stayed at ≈ 120 µs, with 100 and
/// 200 µs none; validation/runtime/README.md); far below a step's computation, so a wait
/// costs at most this much CPU beyond what sleeping would.
pub const DEFAULT_SPIN: Duration = Duration::from_micros(200);

impl WaitMode {
    /// Spin mode, or event mode polling `spin_us` µs first.
    pub fn new(spin: bool, spin_us: u64) -> WaitMode {
        if spin {
            WaitMode::Spin
        } else {
            WaitMode::Event {
                spin: Duration::from_micros(spin_us),
            }
        }
    }
}

impl Default for WaitMode {
    fn default() -> WaitMode {
        WaitMode::Event { spin: DEFAULT_SPIN }
    }
}

/// Messages a subscriber can hold before the publisher blocks.
const BUFFER: usize = 4;
/// Subscribers a port can have: its consumer node and the coordinator's recorder.
const SUBSCRIBERS: usize = 2;
/// Samples a subscriber holds at once, and loans a publisher holds at once: one per port.
const HELD: usize = 1;

/// The shared memory a port of messages of up to `max_len` elements of `element_bytes` takes:
/// iceoryx2 preallocates max subscribers × (buffer + borrowed) + history + loans samples per
/// publisher's data segment (`required_amount_of_samples_per_data_segment`), each with its
/// user header ([`Header`]).
pub fn port_bytes(max_len: usize, element_bytes: usize) -> u64 {
    let samples = SUBSCRIBERS * (BUFFER + HELD) + HELD;
    samples as u64 * sample_bytes(max_len, element_bytes) + SEGMENT_BYTES
}

/// What a data segment holds besides its samples (measured: iceoryx2 0.10.0 on Linux).
const SEGMENT_BYTES: u64 = 18;

/// One sample of such a port, its header and iceoryx2's 64 bytes of its own (measured): what a
/// process that writes or reads the port keeps resident,
/// since under lockstep the publisher takes the same sample again each step (iceoryx2 lends
/// the last one returned).
pub fn sample_bytes(max_len: usize, element_bytes: usize) -> u64 {
    (max_len.max(1) * element_bytes + std::mem::size_of::<Header>() + 64) as u64
}

fn failed(port: &str, e: impl std::fmt::Debug) -> TransportError {
    TransportError::Failed {
        port: port.into(),
        why: format!("{e:?}"),
    }
}

/// One process's (or thread's) access to the ports of the run `run_id`.
#[derive(Debug, Clone)]
pub struct Iceoryx2 {
    node: Rc<Node<ipc::Service>>,
    run_id: u64,
    mode: WaitMode,
}

impl Iceoryx2 {
    /// Join the run `run_id` as the participant `who` (a node name).
    pub fn new(run_id: u64, who: &str, mode: WaitMode) -> Result<Iceoryx2, TransportError> {
        // iceoryx2 reports a missing config file (defaults are right here) as a warning.
        set_log_level(LogLevel::Error);
        let name =
            NodeName::new(&format!("cosim-{run_id:016x}-{who}")).map_err(|e| failed(who, e))?;
        let node = NodeBuilder::new()
            .name(&name)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| failed(who, e))?;
        Ok(Iceoryx2 {
            node: Rc::new(node),
            run_id,
            mode,
        })
    }

    fn service_name(&self, port: &str, suffix: &str) -> Result<ServiceName, TransportError> {
        let name = format!("cosim/{:016x}/{port}{suffix}", self.run_id);
        ServiceName::new(&name).map_err(|e| failed(port, e))
    }

    fn event(
        &self,
        port: &str,
    ) -> Result<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>, TransportError>
    {
        self.node
            .service_builder(&self.service_name(port, "/sent")?)
            .event()
            .open_or_create()
            .map_err(|e| failed(port, e))
    }

    fn service<T: Element>(
        &self,
        port: &str,
    ) -> Result<
        iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, [T], Header>,
        TransportError,
    > {
        self.node
            .service_builder(&self.service_name(port, "")?)
            .publish_subscribe::<[T]>()
            .user_header::<Header>()
            .enable_safe_overflow(false)
            .subscriber_max_buffer_size(BUFFER)
            .history_size(0)
            .max_publishers(1)
            .max_subscribers(SUBSCRIBERS)
            .subscriber_max_borrowed_samples(HELD)
            .open_or_create()
            .map_err(|e| failed(port, e))
    }
}

/// The dead nodes (of crashed processes) iceoryx2 lists now.
fn dead_nodes() -> u64 {
    let mut dead = 0;
    let _ = Node::<ipc::Service>::list(Config::global_config(), |state| {
        if let NodeState::Dead(_) = state {
            dead += 1;
        }
        CallbackProgression::Continue
    });
    dead
}

/// Remove what crashed processes left in shared memory; returns how many dead nodes were
/// cleaned (counted as the dead nodes listed before less those after: iceoryx2's own count
/// leaves out the ones whose removal another node's cleanup completed) and how many could not
/// be.
pub fn cleanup_stale() -> Result<(u64, u64), TransportError> {
    set_log_level(LogLevel::Error);
    let before = dead_nodes();
    let node = NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| failed("(cleanup)", e))?;
    let CleanupState {
        cleanups,
        failed_cleanups,
    } = node.try_cleanup_dead_nodes();
    let after = dead_nodes();
    Ok((
        cleanups.max(before.saturating_sub(after)),
        failed_cleanups.min(after),
    ))
}

pub struct IcePub<T: Element> {
    port: String,
    publisher: IcePublisher<ipc::Service, [T], Header>,
    notifier: Notifier<ipc::Service>,
    max_len: usize,
}

pub struct IceSub<T: Element> {
    port: String,
    subscriber: IceSubscriber<ipc::Service, [T], Header>,
    listener: Listener<ipc::Service>,
    mode: WaitMode,
}

/// A slice of shared memory lent for writing: uninitialised until written in place through
/// iceoryx2's safe `write_from_fn` / `write_from_slice`, so the payload is written once.
pub struct IceLoan<T: Element> {
    len: usize,
    sample: Lent<T>,
}

enum Lent<T: Element> {
    Uninit(SampleMutUninit<ipc::Service, [MaybeUninit<T>], Header>),
    Written(SampleMut<ipc::Service, [T], Header>),
    /// Only while a write is in progress.
    Moving,
}

impl<T: Element> IceLoan<T> {
    fn write(&mut self, write: impl FnOnce(Lent<T>) -> SampleMut<ipc::Service, [T], Header>) {
        let lent = std::mem::replace(&mut self.sample, Lent::Moving);
        self.sample = Lent::Written(write(lent));
    }
}

impl<T: Element> Loan<T> for IceLoan<T> {
    fn len(&self) -> usize {
        self.len
    }
    fn write_chunks(&mut self, fill: &mut dyn FnMut(usize, &mut [T])) {
        let len = self.len;
        self.write(|lent| match lent {
            Lent::Uninit(s) => {
                // Each element of the chunk in cache, once into shared memory.
                let mut chunk = [T::default(); CHUNK];
                s.write_from_fn(|k| {
                    let j = k % CHUNK;
                    if j == 0 {
                        let n = CHUNK.min(len - k);
                        fill(k, &mut chunk[..n]);
                    }
                    chunk[j]
                })
            }
            Lent::Written(mut s) => {
                if len > 0 {
                    fill(0, s.payload_mut());
                }
                s
            }
            Lent::Moving => unreachable!("a write completes before the next"),
        });
    }
    fn write_slice(&mut self, data: &[T]) -> Result<(), LoanLengthError> {
        if data.len() != self.len {
            return Err(LoanLengthError {
                given: data.len(),
                len: self.len,
            });
        }
        self.write(|lent| match lent {
            Lent::Uninit(s) => s.write_from_slice(data),
            Lent::Written(mut s) => {
                s.payload_mut().copy_from_slice(data);
                s
            }
            Lent::Moving => unreachable!("a write completes before the next"),
        });
        Ok(())
    }
    fn written(&self) -> Option<&[T]> {
        match &self.sample {
            Lent::Written(s) => Some(s.payload()),
            _ => None,
        }
    }
}

/// A received slice, read in place in shared memory.
pub struct IceSample<T: Element>(Sample<ipc::Service, [T], Header>);

impl<T: Element> Deref for IceSample<T> {
    type Target = [T];
    fn deref(&self) -> &[T] {
        self.0.payload()
    }
}

impl<T: Element> Publisher<T> for IcePub<T> {
    type Loan = IceLoan<T>;

    fn loan(&mut self, len: usize) -> Result<IceLoan<T>, TransportError> {
        if len > self.max_len {
            return Err(TransportError::TooLong {
                port: self.port.clone(),
                len,
                max: self.max_len,
            });
        }
        let sample = self
            .publisher
            .loan_slice_uninit(len)
            .map_err(|e| failed(&self.port, e))?;
        // A loan of nothing is written as it is made, as an empty vector is.
        let sample = if len == 0 {
            Lent::Written(sample.write_from_slice(&[]))
        } else {
            Lent::Uninit(sample)
        };
        Ok(IceLoan { len, sample })
    }

    fn publish_fn(
        &mut self,
        header: Header,
        len: usize,
        value: impl FnMut(usize) -> T,
    ) -> Result<(), TransportError> {
        let mut loan = self.loan(len)?;
        loan.write(|lent| match lent {
            Lent::Uninit(s) => s.write_from_fn(value),
            // Only a loan of nothing is written as it is made.
            Lent::Written(s) => s,
            Lent::Moving => unreachable!("a write completes before the next"),
        });
        self.send(loan, header)
    }

    fn send(&mut self, loan: IceLoan<T>, mut header: Header) -> Result<(), TransportError> {
        let Lent::Written(mut sample) = loan.sample else {
            return Err(TransportError::Unwritten {
                port: self.port.clone(),
            });
        };
        header.count = loan.len as u64;
        *sample.user_header_mut() = header;
        sample.send().map_err(|e| failed(&self.port, e))?;
        self.notifier.notify().map_err(|e| failed(&self.port, e))?;
        Ok(())
    }
}

impl<T: Element> Subscriber<T> for IceSub<T> {
    type Sample = IceSample<T>;

    fn receive(&mut self, timeout: Duration) -> Result<(Header, IceSample<T>), TransportError> {
        let started = Instant::now();
        let deadline = started + timeout;
        loop {
            if let Some(sample) = self
                .subscriber
                .receive()
                .map_err(|e| failed(&self.port, e))?
            {
                let header = *sample.user_header();
                return Ok((header, IceSample(sample)));
            }
            let now = Instant::now();
            if now >= deadline {
                return Err(TransportError::Timeout {
                    port: self.port.clone(),
                    waited: timeout,
                });
            }
            match self.mode {
                WaitMode::Event { spin } if now - started < spin => std::hint::spin_loop(),
                WaitMode::Event { .. } => {
                    // Wake on the publisher's notification (or recheck after a while: a
                    // notification sent before this listener existed is not replayed).
                    let nap = (deadline - now).min(Duration::from_millis(50));
                    match self.listener.timed_wait(|_| {}, nap) {
                        // A signal interrupted the wait: the caller decides what the signal
                        // means (the loop checks the deadline and receives again).
                        Ok(_) | Err(ListenerWaitError::InterruptSignal) => {}
                        Err(e) => return Err(failed(&self.port, e)),
                    }
                }
                WaitMode::Spin => std::hint::spin_loop(),
            }
        }
    }
}

impl Transport for Iceoryx2 {
    type Pub<T: Element> = IcePub<T>;
    type Sub<T: Element> = IceSub<T>;

    fn publisher<T: Element>(
        &self,
        port: &str,
        max_len: usize,
    ) -> Result<IcePub<T>, TransportError> {
        let publisher = self
            .service::<T>(port)?
            .publisher_builder()
            .initial_max_slice_len(max_len.max(1))
            .max_loaned_samples(HELD)
            .allocation_strategy(AllocationStrategy::Static)
            .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
            .create()
            .map_err(|e| failed(port, e))?;
        let notifier = self
            .event(port)?
            .notifier_builder()
            .create()
            .map_err(|e| failed(port, e))?;
        Ok(IcePub {
            port: port.into(),
            publisher,
            notifier,
            max_len,
        })
    }

    fn subscriber<T: Element>(&self, port: &str) -> Result<IceSub<T>, TransportError> {
        let subscriber = self
            .service::<T>(port)?
            .subscriber_builder()
            .create()
            .map_err(|e| failed(port, e))?;
        let listener = self
            .event(port)?
            .listener_builder()
            .create()
            .map_err(|e| failed(port, e))?;
        Ok(IceSub {
            port: port.into(),
            subscriber,
            listener,
            mode: self.mode,
        })
    }
}
