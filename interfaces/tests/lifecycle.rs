//! The lifecycle is enforced and connections are checked, on a small test component: a damped
//! oscillator x'' = -x - 0.1 x' + a with its drive a on an input port.

use interfaces::conformance;
use interfaces::lifecycle::{
    check_connections, Capabilities, Causality, Component, Io, LifecycleError, Lifecycled,
    ModelDescription, PortDescription, PortSlice, PortSliceMut, StepReport,
};
use interfaces::ports::{ElementType, Vec3};
use interfaces::transport::WriteFn;

#[derive(Debug, Default)]
struct Oscillator {
    x: f64,
    v: f64,
}

fn port(name: &str, causality: Causality, count: usize) -> PortDescription {
    PortDescription {
        name: name.into(),
        causality,
        element: ElementType::Vec3,
        count,
        units: "1".into(),
        initial: causality == Causality::Output,
    }
}

impl Component for Oscillator {
    fn model_description(&self) -> ModelDescription {
        ModelDescription {
            name: "oscillator".into(),
            model: String::new(),
            ports: vec![
                port("drive", Causality::Input, 1),
                port("state", Causality::Output, 1),
            ],
            capabilities: Capabilities {
                can_substep: false,
                can_roll_back: true,
                can_iterate: false,
                measures_convergence: false,
                can_snapshot: false,
            },
            diagnostics: vec!["energy".into()],
        }
    }
    fn enter_initialization_mode(&mut self) -> Result<(), LifecycleError> {
        self.x = 1.0;
        Ok(())
    }
    fn exit_initialization_mode(&mut self, io: &mut Io) -> Result<(), LifecycleError> {
        io.vec3_out("state")?.write_fn(|_| Vec3 {
            v: [self.x, self.v, 0.0],
        });
        Ok(())
    }
    fn do_step(
        &mut self,
        _step: u64,
        _time: f64,
        dt: f64,
        io: &mut Io,
    ) -> Result<StepReport, LifecycleError> {
        let a = io.vec3("drive")?[0].v[0];
        self.v += dt * (-self.x - 0.1 * self.v + a);
        self.x += dt * self.v;
        io.vec3_out("state")?.write_fn(|_| Vec3 {
            v: [self.x, self.v, 0.0],
        });
        Ok(StepReport {
            diagnostics: vec![("energy".into(), 0.5 * (self.x * self.x + self.v * self.v))],
            fault: None,
        })
    }
    fn get_state(&self) -> Result<Vec<u8>, LifecycleError> {
        Ok([self.x, self.v]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect())
    }
    fn set_state(&mut self, state: &[u8]) -> Result<(), LifecycleError> {
        if state.len() != 16 {
            return Err(LifecycleError::Component(format!(
                "state of {} bytes; 16 expected",
                state.len()
            )));
        }
        let f = |k: usize| f64::from_le_bytes(state[8 * k..8 * k + 8].try_into().unwrap());
        (self.x, self.v) = (f(0), f(1));
        Ok(())
    }
    fn terminate(&mut self) -> Result<(), LifecycleError> {
        Ok(())
    }
}

#[test]
fn the_test_component_passes_the_component_suite() {
    let drive = [Vec3 { v: [0.3, 0.0, 0.0] }];
    let mut out = [Vec3::default()];
    let mut exit = |c: &mut Lifecycled<Oscillator>| {
        let mut io = Io {
            inputs: vec![],
            outputs: vec![("state", PortSliceMut::Vec3(&mut out))],
        };
        c.exit_initialization_mode(&mut io)
    };
    let other = [Vec3 { v: [0.7, 0.0, 0.0] }];
    let mut out = [Vec3::default()];
    let mut step = |c: &mut Lifecycled<Oscillator>, k: u64, dt: f64, perturb: Option<&str>| {
        let d = if perturb == Some("drive") {
            &other
        } else {
            &drive
        };
        let mut io = Io {
            inputs: vec![("drive", PortSlice::Vec3(d))],
            outputs: vec![("state", PortSliceMut::Vec3(&mut out))],
        };
        let r = c.do_step(k, k as f64 * dt, dt, &mut io)?;
        let mut bits: Vec<u64> = out[0].v.iter().map(|v| v.to_bits()).collect();
        bits.extend(r.diagnostics.iter().map(|(_, v)| v.to_bits()));
        Ok(bits)
    };
    conformance::component(Oscillator::default, &mut exit, &mut step).unwrap();
}

/// The oscillator with one fault: a set_state that silently does nothing, or a drive taken
/// from a constant instead of its `drive` port.
#[derive(Default)]
struct Faulty {
    inner: Oscillator,
    deaf: bool,
}

impl Component for Faulty {
    fn model_description(&self) -> ModelDescription {
        self.inner.model_description()
    }
    fn enter_initialization_mode(&mut self) -> Result<(), LifecycleError> {
        self.inner.enter_initialization_mode()
    }
    fn exit_initialization_mode(&mut self, io: &mut Io) -> Result<(), LifecycleError> {
        self.inner.exit_initialization_mode(io)
    }
    fn do_step(
        &mut self,
        s: u64,
        t: f64,
        dt: f64,
        io: &mut Io,
    ) -> Result<StepReport, LifecycleError> {
        if !self.deaf {
            return self.inner.do_step(s, t, dt, io);
        }
        let fixed = [Vec3 { v: [0.3, 0.0, 0.0] }];
        let mut state = [Vec3::default()];
        let mut own = Io {
            inputs: vec![("drive", PortSlice::Vec3(&fixed))],
            outputs: vec![("state", PortSliceMut::Vec3(&mut state))],
        };
        let r = self.inner.do_step(s, t, dt, &mut own)?;
        io.vec3_out("state")?.write_fn(|_| state[0]);
        Ok(r)
    }
    fn get_state(&self) -> Result<Vec<u8>, LifecycleError> {
        self.inner.get_state()
    }
    fn set_state(&mut self, state: &[u8]) -> Result<(), LifecycleError> {
        if self.deaf {
            self.inner.set_state(state)
        } else {
            Ok(())
        }
    }
    fn terminate(&mut self) -> Result<(), LifecycleError> {
        Ok(())
    }
}

/// The component suite on a [`Faulty`] oscillator.
fn suite_on_faulty(deaf: bool) -> Result<(), String> {
    let (drive, other) = ([Vec3 { v: [0.3, 0.0, 0.0] }], [Vec3 { v: [0.7, 0.0, 0.0] }]);
    let mut exit = |c: &mut Lifecycled<Faulty>| {
        let mut out = [Vec3::default()];
        let mut io = Io {
            inputs: vec![],
            outputs: vec![("state", PortSliceMut::Vec3(&mut out))],
        };
        c.exit_initialization_mode(&mut io)
    };
    let mut step = |c: &mut Lifecycled<Faulty>, k: u64, dt: f64, perturb: Option<&str>| {
        let d = if perturb == Some("drive") {
            &other
        } else {
            &drive
        };
        let mut out = [Vec3::default()];
        let mut io = Io {
            inputs: vec![("drive", PortSlice::Vec3(d))],
            outputs: vec![("state", PortSliceMut::Vec3(&mut out))],
        };
        let r = c.do_step(k, k as f64 * dt, dt, &mut io)?;
        let mut bits: Vec<u64> = out[0].v.iter().map(|v| v.to_bits()).collect();
        bits.extend(r.diagnostics.iter().map(|(_, v)| v.to_bits()));
        Ok(bits)
    };
    let make = move || Faulty {
        inner: Oscillator::default(),
        deaf,
    };
    conformance::component(make, &mut exit, &mut step)
}

#[test]
fn a_component_that_forgets_its_state_fails_the_suite() {
    let e = suite_on_faulty(false).unwrap_err();
    assert!(e.contains("set_state"), "{e}");
}

#[test]
fn a_component_whose_outputs_ignore_an_input_fails_the_suite() {
    let e = suite_on_faulty(true).unwrap_err();
    assert!(e.contains("drive"), "{e}");
}

#[test]
fn connections_must_agree_and_be_complete() {
    let osc = Oscillator::default().model_description();
    let driver = ModelDescription {
        name: "driver".into(),
        model: String::new(),
        ports: vec![
            port("drive", Causality::Output, 1),
            port("state", Causality::Input, 1),
        ],
        capabilities: osc.capabilities,
        diagnostics: vec![],
    };
    check_connections(&[&osc, &driver]).unwrap();
    let mut wrong = driver.clone();
    wrong.ports[0].count = 2;
    let e = check_connections(&[&osc, &wrong]).unwrap_err();
    assert!(e.to_string().contains("drive"), "{e}");
    let e = check_connections(&[&osc]).unwrap_err();
    assert!(
        matches!(e, LifecycleError::Unconnected { ref port, .. } if port == "drive"),
        "{e}"
    );
}
