//! One FMU instance without the C interface: the filament component, the FMU's variables'
//! values, and FMI 3.0's co-simulation states (Instantiated → Initialization → Step mode →
//! Terminated). Every refusal is an [`FmiError`] in words; [`crate::ffi`] logs it and returns
//! `fmi3Error`.
//!
//! The FMU state is everything a DoStep reads or a Get returns: the component's state bytes,
//! the inputs as last set, the outputs and diagnostics of the last step, the step and the time.
//! Set → DoStep therefore repeats a step exactly, which is how a host iterates a step. With the
//! parameter `iterated` true, a DoStep is one iteration of the implicit scheme for a host that
//! iterates ([`FilamentComponent::set_external_iteration`]), and `structure-velocities` is
//! x + τ F (x the marker velocities given, F the forces sent, τ the forcing's time scale).

use crate::description::{Layout, Slot};
use filament_node::component::FilamentComponent;
use interfaces::lifecycle::{Causality, Component, Io, PortSlice, PortSliceMut};
use interfaces::ports::{ElementType, Marker, Vec3};

/// Why a call was refused or failed, in words.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FmiError(pub String);

impl std::fmt::Display for FmiError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

fn fail<T>(why: impl Into<String>) -> Result<T, FmiError> {
    Err(FmiError(why.into()))
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    Instantiated,
    Initialization,
    Step,
    Terminated,
    /// A step failed (a fault or an error): only Get, Set FMU state, Reset and Free remain.
    Failed,
}

/// One port's values.
#[derive(Debug, Clone)]
enum Buffer {
    Vec3(Vec<Vec3>),
    Marker(Vec<Marker>),
}

impl Buffer {
    fn new(element: ElementType, count: usize) -> Buffer {
        match element {
            ElementType::Vec3 => Buffer::Vec3(vec![Vec3::default(); count]),
            ElementType::Marker => Buffer::Marker(vec![Marker::default(); count]),
        }
    }
    fn read(&self, out: &mut [f64]) {
        match self {
            Buffer::Vec3(v) => out.copy_from_slice(Vec3::arrays(v).as_flattened()),
            Buffer::Marker(m) => {
                for (o, m) in out.chunks_exact_mut(4).zip(m) {
                    o[..3].copy_from_slice(&m.position);
                    o[3] = m.weight;
                }
            }
        }
    }
    fn write(&mut self, values: &[f64]) {
        match self {
            Buffer::Vec3(v) => {
                for (v, x) in v.iter_mut().zip(values.chunks_exact(3)) {
                    v.v.copy_from_slice(x);
                }
            }
            Buffer::Marker(m) => {
                for (m, x) in m.iter_mut().zip(values.chunks_exact(4)) {
                    m.position.copy_from_slice(&x[..3]);
                    m.weight = x[3];
                }
            }
        }
    }
    fn values(&self) -> usize {
        match self {
            Buffer::Vec3(v) => 3 * v.len(),
            Buffer::Marker(m) => 4 * m.len(),
        }
    }
}

pub struct Instance {
    pub layout: Layout,
    component: FilamentComponent,
    pool: rayon::ThreadPool,
    mode: Mode,
    step: u64,
    time: f64,
    ports: Vec<Buffer>,
    diagnostics: Vec<f64>,
    /// The parameter `iterated`, and the forcing's time scale per Δt it gives.
    iterated: bool,
    tau_per_dt: f64,
    /// `structure-velocities` of the last step (3 values a marker; empty when uncoupled).
    structure: Vec<f64>,
}

/// The FMU state's first bytes (and its layout's version).
const STATE_TAG: &[u8; 16] = b"filament-fmu/2\0\0";

impl Instance {
    /// An instance of the FMU of `scene_text`, given the token the host read from the FMU's
    /// model description (refused when it is not this scene's).
    pub fn new(scene_text: &str, token: &str) -> Result<Instance, FmiError> {
        let layout = Layout::new(scene_text).map_err(FmiError)?;
        if token != layout.token {
            return fail(format!(
                "instantiation token {token} is not this FMU's ({}): the binary and the scene \
                 in resources/ are not the ones the model description was made for",
                layout.token
            ));
        }
        let threads = layout.scene.filaments.as_ref().map_or(1, |f| f.threads);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| FmiError(format!("{threads} threads: {e}")))?;
        let component =
            FilamentComponent::new(&layout.scene).map_err(|e| FmiError(e.to_string()))?;
        let ports = layout
            .description
            .ports
            .iter()
            .map(|p| Buffer::new(p.element, p.count))
            .collect();
        let diagnostics = vec![f64::NAN; layout.description.diagnostics.len()];
        let structure = structure_buffer(&layout);
        Ok(Instance {
            layout,
            component,
            pool,
            mode: Mode::Instantiated,
            step: 0,
            time: 0.0,
            ports,
            diagnostics,
            iterated: false,
            tau_per_dt: 1.0,
            structure,
        })
    }

    pub fn mode(&self) -> Mode {
        self.mode
    }

    pub fn time(&self) -> f64 {
        self.time
    }

    fn expect(&self, call: &str, allowed: &[Mode]) -> Result<(), FmiError> {
        if allowed.contains(&self.mode) {
            Ok(())
        } else {
            fail(format!("{call} is not allowed in {:?} mode", self.mode))
        }
    }

    /// Back to the instance as instantiated (fmi3Reset).
    pub fn reset(&mut self) -> Result<(), FmiError> {
        self.component =
            FilamentComponent::new(&self.layout.scene).map_err(|e| FmiError(e.to_string()))?;
        for (b, p) in self.ports.iter_mut().zip(&self.layout.description.ports) {
            *b = Buffer::new(p.element, p.count);
        }
        self.diagnostics.fill(f64::NAN);
        self.structure.fill(0.0);
        self.iterated = false;
        self.tau_per_dt = 1.0;
        self.step = 0;
        self.time = 0.0;
        self.mode = Mode::Instantiated;
        Ok(())
    }

    /// The parameter `iterated` (fixed: set before ExitInitializationMode).
    pub fn set_iterated(&mut self, on: bool) -> Result<(), FmiError> {
        self.expect(
            "fmi3SetBoolean",
            &[Mode::Instantiated, Mode::Initialization],
        )?;
        self.tau_per_dt = self
            .component
            .set_external_iteration(on)
            .map_err(|e| FmiError(format!("{}: {e}", crate::description::ITERATED)))?;
        self.iterated = on;
        Ok(())
    }

    /// The Boolean variables of `refs` (only `iterated`) into `values`.
    pub fn get_boolean(&self, refs: &[u32], values: &mut [bool]) -> Result<(), FmiError> {
        self.booleans(refs, values.len())?;
        values.fill(self.iterated);
        Ok(())
    }

    /// Set the Boolean variables of `refs` (only `iterated`).
    pub fn set_boolean(&mut self, refs: &[u32], values: &[bool]) -> Result<(), FmiError> {
        self.booleans(refs, values.len())?;
        match values.first() {
            Some(&on) if values.iter().all(|&v| v == on) => self.set_iterated(on),
            Some(_) => fail(format!(
                "{}: given both true and false in one call",
                crate::description::ITERATED
            )),
            None => Ok(()),
        }
    }

    fn booleans(&self, refs: &[u32], n_values: usize) -> Result<(), FmiError> {
        for &r in refs {
            match self.layout.variables.get(r as usize) {
                Some(v) if v.slot == Slot::Iterated => {}
                _ => {
                    return fail(format!(
                        "value reference {r}: not a Boolean variable (the only one is {})",
                        crate::description::ITERATED
                    ))
                }
            }
        }
        if n_values != refs.len() {
            return fail(format!(
                "nValues = {n_values}: the value references {refs:?} hold {} values",
                refs.len()
            ));
        }
        Ok(())
    }

    /// The component leaves its initialisation at once and writes its initial outputs (the
    /// nodes and the markers of step 0), so that a host can read them during Initialization
    /// Mode (every output is an InitialUnknown); no input is read before the first step.
    pub fn enter_initialization_mode(&mut self, start_time: f64) -> Result<(), FmiError> {
        self.expect("fmi3EnterInitializationMode", &[Mode::Instantiated])?;
        if start_time != 0.0 {
            return fail(format!(
                "startTime = {start_time}: this FMU starts at t = 0 (the scene's step 0; to \
                 go on from a later time, set a saved FMU state in Step Mode)"
            ));
        }
        let Instance {
            layout,
            component,
            pool,
            ports,
            ..
        } = self;
        component
            .enter_initialization_mode()
            .map_err(|e| FmiError(e.to_string()))?;
        pool.install(|| component.exit_initialization_mode(&mut io(layout, ports)))
            .map_err(|e| FmiError(e.to_string()))?;
        self.mode = Mode::Initialization;
        Ok(())
    }

    pub fn exit_initialization_mode(&mut self) -> Result<(), FmiError> {
        self.expect("fmi3ExitInitializationMode", &[Mode::Initialization])?;
        self.mode = Mode::Step;
        Ok(())
    }

    /// One coupled step of the filaments, from `t` by `h` (the scene's Δt: the FMU declares
    /// it as its fixed internal step).
    pub fn do_step(&mut self, t: f64, h: f64) -> Result<(), FmiError> {
        self.expect("fmi3DoStep", &[Mode::Step])?;
        let dt = self.layout.scene.run.dt;
        // A step size computed as t_{n+1} − t_n carries the round-off of t; a time accumulated
        // by the host drifts by far less than a hundredth of a step.
        if (h - dt).abs() > 1e-9 * dt + 1e-12 * t.abs() {
            return fail(format!(
                "communicationStepSize = {h}: this FMU steps by the scene's Δt = {dt} \
                 (fixedInternalStepSize; canHandleVariableCommunicationStepSize is false)"
            ));
        }
        if (t - self.time).abs() > 0.01 * dt {
            return fail(format!(
                "currentCommunicationPoint = {t}: the FMU is at t = {}",
                self.time
            ));
        }
        let n = self.step;
        let Instance {
            layout,
            component,
            pool,
            ports,
            ..
        } = self;
        // The time the coordinator gives the native node for step n.
        let report =
            pool.install(|| component.do_step(n, n as f64 * dt, dt, &mut io(layout, ports)));
        let report = match report {
            Ok(r) => r,
            Err(e) => {
                self.mode = Mode::Failed;
                return fail(format!("step {n}: {e}"));
            }
        };
        if let Some(f) = report.fault {
            self.mode = Mode::Failed;
            return fail(format!("step {n}: fault {:?}: {}", f.code, f.message));
        }
        self.structure_velocities(dt);
        for (value, name) in self
            .diagnostics
            .iter_mut()
            .zip(&self.layout.description.diagnostics)
        {
            *value = report
                .diagnostics
                .iter()
                .find(|(d, _)| d == name)
                .map_or(f64::NAN, |(_, v)| *v);
        }
        self.step = n + 1;
        self.time = self.step as f64 * dt;
        Ok(())
    }

    /// `structure-velocities` = x + τ F from the marker velocities given and the forces sent.
    fn structure_velocities(&mut self, dt: f64) {
        let port = |name: &str| {
            self.layout
                .description
                .ports
                .iter()
                .position(|p| p.name == name)
        };
        let (Some(u), Some(f)) = (
            port(interfaces::ports::names::MARKER_VELOCITIES),
            port(interfaces::ports::names::MARKER_FORCES),
        ) else {
            return;
        };
        let (Buffer::Vec3(u), Buffer::Vec3(f)) = (&self.ports[u], &self.ports[f]) else {
            return;
        };
        let tau = self.tau_per_dt * dt;
        let (u, f) = (
            Vec3::arrays(u).as_flattened(),
            Vec3::arrays(f).as_flattened(),
        );
        for ((s, x), f) in self.structure.iter_mut().zip(u).zip(f) {
            *s = x + tau * f;
        }
    }

    pub fn terminate(&mut self) -> Result<(), FmiError> {
        self.expect("fmi3Terminate", &[Mode::Step])?;
        self.component
            .terminate()
            .map_err(|e| FmiError(e.to_string()))?;
        self.mode = Mode::Terminated;
        Ok(())
    }

    /// The variables' values, one after another; `values` must hold exactly their total.
    pub fn get_float64(&self, refs: &[u32], values: &mut [f64]) -> Result<(), FmiError> {
        let total = self.count(refs)?;
        if total != values.len() {
            return fail(format!(
                "nValues = {}: the value references {refs:?} hold {total} values",
                values.len()
            ));
        }
        let mut at = 0;
        for &r in refs {
            let v = &self.layout.variables[r as usize];
            let out = &mut values[at..at + v.values];
            match v.slot {
                Slot::Time => out[0] = self.time,
                Slot::Port(p) => self.ports[p].read(out),
                Slot::Diagnostic(d) => out[0] = self.diagnostics[d],
                Slot::StructureVelocities => out.copy_from_slice(&self.structure),
                Slot::Iterated => unreachable!("not a Float64 variable: refused by count"),
            }
            at += v.values;
        }
        Ok(())
    }

    /// Set inputs (only inputs can be set), before or between steps.
    pub fn set_float64(&mut self, refs: &[u32], values: &[f64]) -> Result<(), FmiError> {
        self.expect(
            "fmi3SetFloat64",
            &[Mode::Instantiated, Mode::Initialization, Mode::Step],
        )?;
        let total = self.count(refs)?;
        if total != values.len() {
            return fail(format!(
                "nValues = {}: the value references {refs:?} hold {total} values",
                values.len()
            ));
        }
        for &r in refs {
            let v = &self.layout.variables[r as usize];
            if v.slot == Slot::Time || v.causality != Causality::Input {
                return fail(format!(
                    "value reference {r} ({}) is not an input: only inputs can be set",
                    v.name
                ));
            }
        }
        let mut at = 0;
        for &r in refs {
            let v = &self.layout.variables[r as usize];
            if let Slot::Port(p) = v.slot {
                self.ports[p].write(&values[at..at + v.values]);
            }
            at += v.values;
        }
        Ok(())
    }

    fn count(&self, refs: &[u32]) -> Result<usize, FmiError> {
        refs.iter()
            .try_fold(0, |n, &r| match self.layout.variable(r) {
                Some(v) => Ok(n + v.values),
                None => fail(format!(
                    "value reference {r}: no such Float64 variable (0 … {})",
                    self.layout.variables.len() - 1
                )),
            })
    }

    /// The FMU state as bytes (Get and Serialize FMU state).
    pub fn save(&self) -> Result<Vec<u8>, FmiError> {
        self.expect(
            "fmi3GetFMUState",
            &[Mode::Initialization, Mode::Step, Mode::Terminated],
        )?;
        let state = self
            .component
            .get_state()
            .map_err(|e| FmiError(e.to_string()))?;
        let mut b = Vec::with_capacity(state.len() + 64);
        b.extend_from_slice(STATE_TAG);
        put_bytes(&mut b, self.layout.token.as_bytes());
        b.extend_from_slice(&self.step.to_le_bytes());
        b.extend_from_slice(&self.time.to_le_bytes());
        let mut values = vec![];
        for p in &self.ports {
            values.resize(p.values(), 0.0);
            p.read(&mut values);
            put_f64s(&mut b, &values);
        }
        put_f64s(&mut b, &self.diagnostics);
        put_f64s(&mut b, &self.structure);
        b.push(u8::from(self.iterated));
        b.extend_from_slice(&(state.len() as u64).to_le_bytes());
        b.extend_from_slice(&state);
        Ok(b)
    }

    /// Return to a state made by [`Instance::save`] of an instance of the same FMU.
    pub fn restore(&mut self, bytes: &[u8]) -> Result<(), FmiError> {
        self.expect(
            "fmi3SetFMUState",
            &[Mode::Initialization, Mode::Step, Mode::Failed],
        )?;
        let mut r = Reader { bytes, at: 0 };
        if r.take(STATE_TAG.len())? != STATE_TAG {
            return fail("the FMU state is not one of this FMU's (its first bytes differ)");
        }
        let n = r.u64()? as usize;
        if r.take(n)? != self.layout.token.as_bytes() {
            return fail(
                "the FMU state was saved by an FMU of another scene (its instantiation token \
                 differs)",
            );
        }
        let step = r.u64()?;
        let time = f64::from_le_bytes(r.take(8)?.try_into().expect("8 bytes"));
        let mut ports = self.ports.clone();
        for (p, d) in ports.iter_mut().zip(&self.layout.description.ports) {
            let values = r.f64s()?;
            if values.len() != p.values() {
                return fail(format!(
                    "the FMU state holds {} values of port {}, this FMU {}",
                    values.len(),
                    d.name,
                    p.values()
                ));
            }
            p.write(&values);
        }
        let diagnostics = r.f64s()?;
        if diagnostics.len() != self.diagnostics.len() {
            return fail(format!(
                "the FMU state holds {} diagnostics, this FMU {}",
                diagnostics.len(),
                self.diagnostics.len()
            ));
        }
        let structure = r.f64s()?;
        if structure.len() != self.structure.len() {
            return fail(format!(
                "the FMU state holds {} structure velocities, this FMU {}",
                structure.len(),
                self.structure.len()
            ));
        }
        let iterated = match r.take(1)?[0] {
            0 => false,
            1 => true,
            b => return fail(format!("the FMU state's flag iterated is {b}, not 0 or 1")),
        };
        let n = r.u64()? as usize;
        let state = r.take(n)?;
        if r.at != bytes.len() {
            return fail(format!(
                "the FMU state has {} bytes after its end",
                bytes.len() - r.at
            ));
        }
        self.component
            .set_state(state)
            .map_err(|e| FmiError(e.to_string()))?;
        if iterated != self.iterated {
            self.tau_per_dt = self
                .component
                .set_external_iteration(iterated)
                .map_err(|e| FmiError(e.to_string()))?;
            self.iterated = iterated;
        }
        self.structure = structure;
        self.ports = ports;
        self.diagnostics = diagnostics;
        self.step = step;
        self.time = time;
        // The mode is the instance's, not the state's: a host restoring a checkpoint between
        // EnterInitializationMode and ExitInitializationMode (as the co-simulation's nodes do)
        // leaves Initialization Mode as usual; after a failed step the instance steps again.
        if self.mode == Mode::Failed {
            self.mode = Mode::Step;
        }
        Ok(())
    }
}

/// `structure-velocities`' values, zero until the first step.
fn structure_buffer(layout: &Layout) -> Vec<f64> {
    layout
        .variables
        .iter()
        .find(|v| v.slot == Slot::StructureVelocities)
        .map_or(vec![], |v| vec![0.0; v.values])
}

/// The component's view of the buffers: inputs lent as slices, outputs as loans.
fn io<'a>(layout: &'a Layout, ports: &'a mut [Buffer]) -> Io<'a> {
    let mut io = Io::default();
    for (p, b) in layout.description.ports.iter().zip(ports.iter_mut()) {
        let name = p.name.as_str();
        match (p.causality, b) {
            (Causality::Input, Buffer::Vec3(v)) => io.inputs.push((name, PortSlice::Vec3(v))),
            (Causality::Input, Buffer::Marker(m)) => io.inputs.push((name, PortSlice::Marker(m))),
            (_, Buffer::Vec3(v)) => io.outputs.push((name, PortSliceMut::Vec3(v))),
            (_, Buffer::Marker(m)) => io.outputs.push((name, PortSliceMut::Marker(m))),
        }
    }
    io
}

fn put_bytes(b: &mut Vec<u8>, v: &[u8]) {
    b.extend_from_slice(&(v.len() as u64).to_le_bytes());
    b.extend_from_slice(v);
}

fn put_f64s(b: &mut Vec<u8>, v: &[f64]) {
    b.extend_from_slice(&(v.len() as u64).to_le_bytes());
    for x in v {
        b.extend_from_slice(&x.to_le_bytes());
    }
}

struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], FmiError> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len());
        let Some(end) = end else {
            return fail(format!(
                "the FMU state ends at byte {} of the {} it needs",
                self.bytes.len(),
                self.at.saturating_add(n)
            ));
        };
        let s = &self.bytes[self.at..end];
        self.at = end;
        Ok(s)
    }
    fn u64(&mut self) -> Result<u64, FmiError> {
        Ok(u64::from_le_bytes(
            self.take(8)?.try_into().expect("8 bytes"),
        ))
    }
    fn f64s(&mut self) -> Result<Vec<f64>, FmiError> {
        let n = self.u64()? as usize;
        let b = self.take(
            n.checked_mul(8)
                .ok_or_else(|| FmiError("a length overflows".into()))?,
        )?;
        Ok(b.chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::description::tests::SCENE;
    use filament_node::component::forcing_gain;
    use interfaces::scene::Scene;

    fn started() -> Instance {
        let token = Layout::new(SCENE).unwrap().token;
        let mut i = Instance::new(SCENE, &token).unwrap();
        i.enter_initialization_mode(0.0).unwrap();
        i.exit_initialization_mode().unwrap();
        i
    }

    fn reference(i: &Instance, name: &str) -> u32 {
        i.layout
            .variables
            .iter()
            .find(|v| v.name == name)
            .unwrap()
            .value_reference
    }

    fn get(i: &Instance, name: &str) -> Vec<f64> {
        let r = reference(i, name);
        let mut v = vec![0.0; i.layout.variables[r as usize].values];
        i.get_float64(&[r], &mut v).unwrap();
        v
    }

    /// Marker velocities of a uniform shear u = (y − 1, 0, 0) at the markers given.
    fn shear(i: &mut Instance) {
        let markers = get(i, "markers");
        let u: Vec<f64> = markers
            .chunks_exact(4)
            .flat_map(|m| [m[1] - 1.0, 0.0, 0.0])
            .collect();
        let r = reference(i, "marker-velocities");
        i.set_float64(&[r], &u).unwrap();
    }

    /// `iterated` is the one Boolean: read back as set, refused for another reference, for
    /// nValues other than the references', for true and false in one call, and after
    /// initialisation (a fixed parameter).
    #[test]
    fn the_boolean_iterated_is_read_back_and_bad_calls_are_refused_in_words() {
        let token = Layout::new(SCENE).unwrap().token;
        let mut i = Instance::new(SCENE, &token).unwrap();
        let b = reference(&i, "iterated");
        let f = reference(&i, "nodes");
        let mut v = [true];
        i.get_boolean(&[b], &mut v).unwrap();
        assert_eq!(v, [false]);
        i.set_boolean(&[b], &[true]).unwrap();
        i.get_boolean(&[b], &mut v).unwrap();
        assert_eq!(v, [true]);
        assert_eq!(i.tau_per_dt, 1.0 / forcing_gain(&i.layout.scene));
        let e = i.set_boolean(&[f], &[true]).unwrap_err();
        assert!(e.0.contains("not a Boolean variable"), "{e}");
        let e = i.get_boolean(&[b], &mut [true, true]).unwrap_err();
        assert!(e.0.contains("nValues = 2"), "{e}");
        let e = i.set_boolean(&[b, b], &[true, false]).unwrap_err();
        assert!(e.0.contains("both true and false"), "{e}");
        assert!(i.get_float64(&[b], &mut [0.0]).is_err());
        i.set_boolean(&[b], &[false]).unwrap();
        assert_eq!(i.tau_per_dt, 1.0);
        i.enter_initialization_mode(0.0).unwrap();
        i.exit_initialization_mode().unwrap();
        let e = i.set_boolean(&[b], &[true]).unwrap_err();
        assert!(e.0.contains("not allowed in Step mode"), "{e}");
        // The flag travels with the FMU state: a state of an iterated instance makes an
        // instance iterated, and back.
        let mut j = Instance::new(SCENE, &token).unwrap();
        j.set_boolean(&[b], &[true]).unwrap();
        j.enter_initialization_mode(0.0).unwrap();
        let iterated = j.save().unwrap();
        let plain = i.save().unwrap();
        i.restore(&iterated).unwrap();
        i.get_boolean(&[b], &mut v).unwrap();
        assert_eq!((v, i.tau_per_dt), ([true], j.tau_per_dt));
        i.restore(&plain).unwrap();
        i.get_boolean(&[b], &mut v).unwrap();
        assert_eq!((v, i.tau_per_dt), ([false], 1.0));
    }

    /// One step from the start with the shear plus `squeeze` times each ghost's offset from
    /// its node (a strain of every cross-section: no translation, no rotation), `iterated` on
    /// or off: the forces and the structure velocities.
    fn squeezed_step(iterated: bool, squeeze: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>, f64) {
        let token = Layout::new(SCENE).unwrap().token;
        let mut i = Instance::new(SCENE, &token).unwrap();
        i.set_boolean(&[reference(&i, "iterated")], &[iterated])
            .unwrap();
        i.enter_initialization_mode(0.0).unwrap();
        i.exit_initialization_mode().unwrap();
        let markers = get(&i, "markers");
        let mut u: Vec<f64> = markers
            .chunks_exact(4)
            .flat_map(|m| [m[1] - 1.0, 0.0, 0.0])
            .collect();
        for (k, m) in markers.chunks_exact(4).enumerate() {
            let node = &markers[4 * (k - k % 5)..];
            for c in 0..3 {
                u[3 * k + c] += squeeze * (m[c] - node[c]);
            }
        }
        let r = reference(&i, "marker-velocities");
        i.set_float64(&[r], &u).unwrap();
        let dt = i.layout.scene.run.dt;
        i.do_step(0.0, dt).unwrap();
        let f = get(&i, "marker-forces");
        let largest = f.iter().fold(0.0f64, |a, b| a.max(b.abs()));
        (u, f, get(&i, "structure-velocities"), largest)
    }

    /// With `iterated`, what a cross-section cannot resist (its strain) changes none of the
    /// forces (the projection on the rigid motions), and the structure velocities are x + τ F
    /// with the implicit forcing gain, τ = Δt/(1 + Δt/(Re Δx²)); without it the strain is forced
    /// (the explicit one-shot forcing of every marker) and τ = Δt.
    #[test]
    fn iterated_steps_force_the_cross_sections_rigid_part_and_give_x_plus_tau_f() {
        let scene = Scene::from_toml(SCENE).unwrap();
        let (dt, dx) = (scene.run.dt, scene.dx().unwrap());
        let re = scene.fluid.as_ref().unwrap().reynolds;
        for (iterated, tau) in [(true, dt / (1.0 + dt / (re * dx * dx))), (false, dt)] {
            let (u, f, s, largest) = squeezed_step(iterated, 0.0);
            let (uq, fq, sq, _) = squeezed_step(iterated, 0.3);
            assert!(largest > 0.0);
            let moved = f
                .iter()
                .zip(&fq)
                .fold(0.0f64, |a, (x, y)| a.max((x - y).abs()));
            if iterated {
                assert!(moved < 1e-12 * largest, "{moved} against {largest}");
            } else {
                assert!(moved > 1e-3 * largest, "{moved} against {largest}");
            }
            for (x, f, s) in [(&u, &f, &s), (&uq, &fq, &sq)] {
                for ((x, f), s) in x.iter().zip(f).zip(s) {
                    assert!(
                        (s - (x + tau * f)).abs() <= 1e-14 * (1.0 + s.abs()),
                        "{s} {x} {f}"
                    );
                }
            }
        }
    }

    #[test]
    fn a_step_taken_again_from_its_saved_state_gives_the_same_outputs_bit_for_bit() {
        let mut i = started();
        let dt = i.layout.scene.run.dt;
        for _ in 0..3 {
            shear(&mut i);
            let t = i.time();
            i.do_step(t, dt).unwrap();
        }
        shear(&mut i);
        let saved = i.save().unwrap();
        let t = i.time();
        i.do_step(t, dt).unwrap();
        let (forces, nodes) = (get(&i, "marker-forces"), get(&i, "nodes"));
        i.restore(&saved).unwrap();
        assert_eq!(i.time(), t);
        i.do_step(t, dt).unwrap();
        assert_eq!(get(&i, "marker-forces"), forces);
        assert_eq!(get(&i, "nodes"), nodes);
        // The filaments move: the step did something.
        i.restore(&saved).unwrap();
        assert_ne!(get(&i, "nodes"), nodes);
    }

    #[test]
    fn a_state_restored_during_initialization_continues_as_the_instance_it_came_from() {
        let mut a = started();
        let dt = a.layout.scene.run.dt;
        for _ in 0..3 {
            shear(&mut a);
            let t = a.time();
            a.do_step(t, dt).unwrap();
        }
        let saved = a.save().unwrap();
        // A fresh instance, restored between Enter- and ExitInitializationMode (a restart).
        let token = a.layout.token.clone();
        let mut b = Instance::new(SCENE, &token).unwrap();
        b.enter_initialization_mode(0.0).unwrap();
        b.restore(&saved).unwrap();
        assert_eq!(b.mode(), Mode::Initialization);
        b.exit_initialization_mode().unwrap();
        assert_eq!(b.time(), a.time());
        for i in [&mut a, &mut b] {
            shear(i);
            let t = i.time();
            i.do_step(t, dt).unwrap();
        }
        assert_eq!(get(&a, "nodes"), get(&b, "nodes"));
        assert_eq!(get(&a, "marker-forces"), get(&b, "marker-forces"));
    }

    #[test]
    fn the_fmu_steps_as_the_native_component_under_explicit_coupling() {
        let mut i = started();
        let mut native = FilamentComponent::new(&i.layout.scene).unwrap();
        let m = i.layout.scene.marker_count();
        let n = get(&i, "nodes").len() / 3;
        let (mut nodes, mut markers, mut forces) = (
            vec![Vec3::default(); n],
            vec![Marker::default(); m],
            vec![Vec3::default(); m],
        );
        native.enter_initialization_mode().unwrap();
        let mut io = Io {
            inputs: vec![],
            outputs: vec![
                ("nodes", PortSliceMut::Vec3(&mut nodes)),
                ("markers", PortSliceMut::Marker(&mut markers)),
            ],
        };
        native.exit_initialization_mode(&mut io).unwrap();
        let dt = i.layout.scene.run.dt;
        for step in 0..4u64 {
            let u: Vec<Vec3> = markers
                .iter()
                .map(|k| Vec3 {
                    v: [k.position[1] - 1.0, 0.0, 0.0],
                })
                .collect();
            shear(&mut i);
            assert_eq!(
                get(&i, "marker-velocities"),
                Vec3::arrays(&u).as_flattened()
            );
            let mut io = Io {
                inputs: vec![("marker-velocities", PortSlice::Vec3(&u))],
                outputs: vec![
                    ("nodes", PortSliceMut::Vec3(&mut nodes)),
                    ("marker-forces", PortSliceMut::Vec3(&mut forces)),
                    ("markers", PortSliceMut::Marker(&mut markers)),
                ],
            };
            let report = native.do_step(step, step as f64 * dt, dt, &mut io).unwrap();
            let t = i.time();
            i.do_step(t, dt).unwrap();
            assert_eq!(get(&i, "nodes"), Vec3::arrays(&nodes).as_flattened());
            assert_eq!(
                get(&i, "marker-forces"),
                Vec3::arrays(&forces).as_flattened()
            );
            assert!(!report.diagnostics.is_empty());
            for (name, value) in &report.diagnostics {
                let fmu = get(&i, &format!("diagnostics.{name}"))[0];
                if !name.ends_with("_seconds") {
                    assert_eq!(fmu.to_bits(), value.to_bits(), "{name}");
                }
            }
        }
    }

    #[test]
    fn calls_out_of_order_wrong_sizes_and_foreign_states_are_refused_in_words() {
        let token = Layout::new(SCENE).unwrap().token;
        let e = Instance::new(SCENE, "{0}").err().unwrap().0;
        assert!(e.contains("token {0}"), "{e}");
        let mut i = Instance::new(SCENE, &token).unwrap();
        assert!(i
            .do_step(0.0, 0.005)
            .unwrap_err()
            .0
            .contains("Instantiated"));
        assert!(i
            .enter_initialization_mode(1.0)
            .unwrap_err()
            .0
            .contains("startTime = 1"));
        let mut i = started();
        let dt = i.layout.scene.run.dt;
        let e = i.do_step(0.0, 2.0 * dt).unwrap_err().0;
        assert!(e.contains("communicationStepSize"), "{e}");
        let e = i.do_step(1.0, dt).unwrap_err().0;
        assert!(e.contains("currentCommunicationPoint = 1"), "{e}");
        let r = reference(&i, "marker-forces");
        let e = i
            .set_float64(&[r], &get(&i, "marker-forces"))
            .unwrap_err()
            .0;
        assert!(e.contains("not an input"), "{e}");
        let mut short = vec![0.0; 2];
        let e = i.get_float64(&[r], &mut short).unwrap_err().0;
        assert!(e.contains("nValues = 2"), "{e}");
        let e = i.get_float64(&[9999], &mut short).unwrap_err().0;
        assert!(e.contains("value reference 9999"), "{e}");
        let saved = i.save().unwrap();
        for bad in [&saved[..saved.len() - 1], &saved[1..], b"x".as_slice()] {
            assert!(i.restore(bad).is_err());
        }
        let mut longer = saved.clone();
        longer.push(0);
        assert!(i.restore(&longer).unwrap_err().0.contains("after its end"));
        i.restore(&saved).unwrap();
    }

    #[test]
    fn steps_advance_time_by_dt_within_the_stated_tolerances_and_end_with_terminate() {
        let mut i = started();
        let dt = i.layout.scene.run.dt;
        // A step size off by more than 1e-9 Δt + 1e-12 t is refused; within it, taken.
        assert!(i.do_step(0.0, dt * (1.0 + 1e-8)).is_err());
        assert!(i.do_step(0.0, dt * (1.0 - 1e-8)).is_err());
        // A time off by 2 % of a step is refused, one off by 0.5 % taken.
        assert!(i.do_step(0.02 * dt, dt).is_err());
        assert!(i.do_step(-0.02 * dt, dt).is_err());
        for k in 1..=3u32 {
            let t = i.time() + 0.005 * dt;
            i.do_step(t, dt * (1.0 + 1e-10)).unwrap();
            assert_eq!(i.time(), f64::from(k) * dt);
        }
        i.terminate().unwrap();
        assert_eq!(i.mode(), Mode::Terminated);
        let e = i.do_step(i.time(), dt).unwrap_err().0;
        assert!(e.contains("Terminated"), "{e}");
        assert_eq!(format!("{}", FmiError("why".into())), "why");
    }

    #[test]
    fn several_references_in_one_call_are_laid_out_one_after_another() {
        let mut i = started();
        let (t, n, u) = (
            reference(&i, "time"),
            reference(&i, "nodes"),
            reference(&i, "marker-velocities"),
        );
        let nodes = get(&i, "nodes");
        let mut both = vec![0.0; 1 + nodes.len()];
        i.get_float64(&[t, n], &mut both).unwrap();
        assert_eq!(both[0], i.time());
        assert_eq!(&both[1..], &nodes[..]);
        let mut back = vec![0.0; nodes.len() + 1];
        i.get_float64(&[n, t], &mut back).unwrap();
        assert_eq!(&back[..nodes.len()], &nodes[..]);
        // The same input twice: the second values win.
        let m = get(&i, "marker-velocities").len();
        let values: Vec<f64> = (0..2 * m).map(|k| k as f64).collect();
        i.set_float64(&[u, u], &values).unwrap();
        assert_eq!(get(&i, "marker-velocities"), &values[m..]);
    }

    #[test]
    fn a_non_finite_input_fails_the_step_and_the_instance_can_be_reset() {
        let mut i = started();
        let r = reference(&i, "marker-velocities");
        let mut u = get(&i, "marker-velocities");
        u[4] = f64::NAN;
        i.set_float64(&[r], &u).unwrap();
        let e = i.do_step(0.0, i.layout.scene.run.dt).unwrap_err().0;
        assert!(e.contains("step 0") && e.contains("NonFinite"), "{e}");
        assert_eq!(i.mode(), Mode::Failed);
        i.reset().unwrap();
        assert_eq!(i.mode(), Mode::Instantiated);
    }
}
