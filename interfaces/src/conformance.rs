//! The conformance suites every transport and every component must pass. Plain functions that
//! return what went wrong, so that each implementation's tests call them.

use crate::lifecycle::{Causality, Component, LifecycleError, Lifecycled, State};
use crate::ports::{Header, Vec3};
use crate::transport::{Loan, Publisher, Subscriber, Transport, WriteFn};
use std::time::Duration;

/// Slice lengths the transport suite sends, from one element to the largest marker count.
pub const LENGTHS: [usize; 8] = [1, 2, 17, 85, 1000, 65_536, 293_775, 300_000];

/// The value element j of message k carries.
fn pattern(k: usize, j: usize) -> Vec3 {
    let b = (k * 1_000_003 + j) as f64;
    Vec3 {
        v: [b, -b - 0.5, b * 0.25],
    }
}

/// Send one message of each of [`LENGTHS`] (twice over), each acknowledged before the next
/// (lockstep), from a thread with its own transport to one with another; check every header and
/// element, the order, and that nothing is skipped or repeated. Loans are written element by
/// element and by copying a slice, once or twice over (the second write wins); a loan never
/// written, or given a slice of another length, is refused, and nothing of it arrives.
pub fn transport<T, F>(make: F, prefix: &str) -> Result<(), String>
where
    T: Transport,
    F: Fn() -> T + Send + Sync + Clone + 'static,
{
    let data = format!("{prefix}/data");
    let ack = format!("{prefix}/ack");
    let timeout = Duration::from_secs(20);
    let max = *LENGTHS.iter().max().expect("lengths");
    let messages: Vec<usize> = LENGTHS.iter().chain(LENGTHS.iter()).copied().collect();
    let count = messages.len();
    let sizes = messages.clone();
    let (make_rx, data_rx, ack_tx) = (make.clone(), data.clone(), ack.clone());
    // Both sides open their ports before either sends.
    let (ready_tx, ready_rx) = std::sync::mpsc::channel();
    let receiver = std::thread::spawn(move || -> Result<(), String> {
        let t = make_rx();
        let mut sub = t.subscriber::<Vec3>(&data_rx).map_err(|e| e.to_string())?;
        let mut back = t.publisher::<Vec3>(&ack_tx, 1).map_err(|e| e.to_string())?;
        ready_tx.send(()).map_err(|e| e.to_string())?;
        for k in 0..count {
            let problem = sub
                .receive_with(timeout, |h, s| {
                    if h.step != k as u64 {
                        return Some(format!("message {k} arrived as step {}", h.step));
                    }
                    if h.count as usize != s.len() || s.len() != sizes[k] {
                        return Some(format!(
                            "message {k}: header count {}, slice {}, sent {}",
                            h.count,
                            s.len(),
                            sizes[k]
                        ));
                    }
                    s.iter()
                        .enumerate()
                        .find(|(j, v)| **v != pattern(k, *j))
                        .map(|(j, v)| format!("message {k} element {j} is {v:?}"))
                })
                .map_err(|e| e.to_string())?;
            if let Some(p) = problem {
                return Err(p);
            }
            let header = Header {
                step: k as u64,
                ..Header::default()
            };
            // An empty acknowledgement: a loan of nothing, written (with nothing) and sent.
            let mut empty = back.loan(0).map_err(|e| e.to_string())?;
            if !empty.is_empty() || empty.len() != 0 {
                return Err(format!("a loan of 0 holds {}", empty.len()));
            }
            empty.write_slice(&[]).map_err(|e| e.to_string())?;
            back.send(empty, header).map_err(|e| e.to_string())?;
        }
        Ok(())
    });
    let t = make();
    let mut tx = t.publisher::<Vec3>(&data, max).map_err(|e| e.to_string())?;
    let mut acks = t.subscriber::<Vec3>(&ack).map_err(|e| e.to_string())?;
    ready_rx
        .recv_timeout(timeout)
        .map_err(|_| "receiver never got ready".to_string())?;
    let mut unwritten = tx.loan(5).map_err(|e| e.to_string())?;
    if unwritten.write_slice(&[Vec3::default(); 4]).is_ok() {
        return Err("a loan of 5 took a slice of 4".into());
    }
    if tx.send(unwritten, Header::default()).is_ok() {
        return Err("a loan never written was sent".into());
    }
    for (k, &len) in messages.iter().enumerate() {
        let header = Header {
            run_id: 7,
            step: k as u64,
            time: k as f64 * 0.5,
            dt: 0.5,
            ..Header::default()
        };
        let data: Vec<Vec3> = (0..len).map(|j| pattern(k, j)).collect();
        match k % 4 {
            0 => tx.publish_fn(header, len, |j| pattern(k, j)),
            1 => tx.publish_slice(header, &data),
            // As a component writes: through `dyn Loan`, by chunks, each asked for in order,
            // inside the loan, once.
            2 => {
                let mut loan = tx.loan(len).map_err(|e| e.to_string())?;
                let lent: &mut dyn Loan<Vec3> = &mut loan;
                if lent.len() != len || lent.is_empty() != (len == 0) || lent.written().is_some() {
                    return Err(format!(
                        "a new loan of {len}: len {}, written {:?}",
                        lent.len(),
                        lent.written().map(<[Vec3]>::len)
                    ));
                }
                let mut next = 0;
                let mut problem = None;
                lent.write_chunks(&mut |start, chunk| {
                    if start != next || chunk.is_empty() || start + chunk.len() > len {
                        problem.get_or_insert(format!(
                            "loan of {len}: chunk {start}..{} after {next}",
                            start + chunk.len()
                        ));
                    }
                    for (j, v) in chunk.iter_mut().enumerate() {
                        *v = pattern(k, start + j);
                    }
                    next = start + chunk.len();
                });
                if next != len {
                    problem.get_or_insert(format!("loan of {len}: chunks ended at {next}"));
                }
                if let Some(p) = problem {
                    return Err(p);
                }
                if lent.written() != Some(&data[..]) {
                    return Err(format!("loan of {len}: written() is not what was written"));
                }
                tx.send(loan, header)
            }
            // Written twice over, element-wise and by copy: the second write wins.
            _ => {
                let mut loan = tx.loan(len).map_err(|e| e.to_string())?;
                let other: Vec<Vec3> = (0..len).map(|j| pattern(k + 1, j)).collect();
                if k % 8 == 3 {
                    loan.write_fn(|j| pattern(k + 1, j));
                    loan.write_slice(&data).map_err(|e| e.to_string())?;
                } else {
                    loan.write_slice(&other).map_err(|e| e.to_string())?;
                    loan.write_fn(|j| pattern(k, j));
                }
                tx.send(loan, header)
            }
        }
        .map_err(|e| e.to_string())?;
        let step = acks
            .receive_with(timeout, |h, _| h.step)
            .map_err(|e| e.to_string())?;
        if step != k as u64 {
            return Err(format!("acknowledgement {step} for message {k}"));
        }
    }
    if tx
        .publish_fn(Header::default(), max + 1, |_| Vec3::default())
        .is_ok()
    {
        return Err("a message longer than the port's maximum was accepted".into());
    }
    receiver
        .join()
        .map_err(|_| "receiver panicked".to_string())?
}

/// One step k of `dt` of a component, returning a fingerprint of its outputs. With
/// `Some(port)` the step is given other values on that input port (any change that a
/// component reading the port must answer differently, e.g. every value scaled or shifted).
pub type StepFn<'a, C> =
    dyn FnMut(&mut Lifecycled<C>, u64, f64, Option<&str>) -> Result<Vec<u64>, LifecycleError> + 'a;

/// Lifecycle order, state round trip, determinism and use of every input of a component. The
/// caller owns the port buffers: `exit` leaves initialisation with them, `step` takes step k
/// (from t = k dt) and returns a fingerprint of everything the step output (slices and
/// report), for example the bits of every output value; given an input port's name, it takes
/// the step with other values on that port, and the outputs must change.
pub fn component<C: Component>(
    make: impl Fn() -> C,
    exit: &mut dyn FnMut(&mut Lifecycled<C>) -> Result<(), LifecycleError>,
    step: &mut StepFn<'_, C>,
) -> Result<(), String> {
    let mut c = Lifecycled::new(make());
    let text = |e: LifecycleError| e.to_string();
    let dt = 0.01;
    // Out of order: stepping, state and leaving initialisation before entering it.
    if step(&mut c, 0, dt, None).is_ok() {
        return Err("do_step accepted before initialisation".into());
    }
    if c.get_state().is_ok() || exit(&mut c).is_ok() {
        return Err("get_state or exit_initialization_mode accepted before initialisation".into());
    }
    c.enter_initialization_mode().map_err(text)?;
    if c.enter_initialization_mode().is_ok() {
        return Err("enter_initialization_mode accepted twice".into());
    }
    exit(&mut c).map_err(text)?;
    if c.state() != State::StepMode {
        return Err(format!("in {:?} after initialisation", c.state()));
    }
    // Two steps, a checkpoint, two more; restored, the same two again bit for bit.
    for k in 0..2 {
        step(&mut c, k, dt, None).map_err(text)?;
    }
    let state = c.get_state().map_err(text)?;
    let first: Vec<Vec<u64>> = (2..4)
        .map(|k| step(&mut c, k, dt, None).map_err(text))
        .collect::<Result<_, _>>()?;
    c.set_state(&state).map_err(text)?;
    let again: Vec<Vec<u64>> = (2..4)
        .map(|k| step(&mut c, k, dt, None).map_err(text))
        .collect::<Result<_, _>>()?;
    if first != again {
        return Err("after set_state the same steps gave other outputs".into());
    }
    // Every input is read: other values on one input port, the same state, other outputs.
    let inputs: Vec<String> = c
        .model_description()
        .ports
        .into_iter()
        .filter(|p| p.causality == Causality::Input)
        .map(|p| p.name)
        .collect();
    for port in &inputs {
        c.set_state(&state).map_err(text)?;
        let other = step(&mut c, 2, dt, Some(port)).map_err(text)?;
        if other == first[0] {
            return Err(format!(
                "the outputs ignore input port `{port}`: other values there gave the same step"
            ));
        }
    }
    if c.set_state(&state[..state.len() / 2]).is_ok() {
        return Err("a truncated state was accepted".into());
    }
    c.terminate().map_err(text)?;
    if step(&mut c, 9, dt, None).is_ok() || c.terminate().is_ok() {
        return Err("do_step or terminate accepted after terminate".into());
    }
    Ok(())
}
