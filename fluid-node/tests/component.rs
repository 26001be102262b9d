//! The fluid component passes interfaces' component conformance suite.

mod common;

use fluid_node::component::FluidComponent;
use interfaces::conformance;
use interfaces::lifecycle::{Io, Lifecycled, PortSlice, PortSliceMut};
use interfaces::ports::{names, Marker, Vec3};
use interfaces::scene::Scene;

fn scene() -> Scene {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenes/quickstart.toml"
    ))
    .unwrap()
    .replace("cells = [32, 32, 32]", "cells = [16, 16, 16]")
    .replace("diameter = 0.125", "diameter = 0.25");
    Scene::from_toml(&text).unwrap()
}

#[test]
fn the_fluid_component_conforms() {
    let s = scene();
    let m = s.marker_count();
    // Markers along a line through the box, and forces on them that vary along it.
    let markers = line_markers(m, 0.0);
    let forces = line_forces(m, 1.0);
    // Other inputs: every marker moved by a tenth of a cell, every force doubled.
    let moved = line_markers(m, 0.1);
    let doubled: Vec<Vec3> = forces
        .iter()
        .map(|f| Vec3 {
            v: f.v.map(|x| 2.0 * x),
        })
        .collect();
    let mut velocities = vec![Vec3::default(); m];
    let mut exit = |c: &mut Lifecycled<FluidComponent>| {
        let mut v = vec![Vec3::default(); m];
        let mut io = Io {
            inputs: vec![(names::MARKERS, PortSlice::Marker(&markers))],
            outputs: vec![(names::MARKER_VELOCITIES, PortSliceMut::Vec3(&mut v))],
        };
        c.exit_initialization_mode(&mut io)
    };
    let mut step = |c: &mut Lifecycled<FluidComponent>, k: u64, dt: f64, perturb: Option<&str>| {
        let mk = if perturb == Some(names::MARKERS) {
            &moved
        } else {
            &markers
        };
        let fs = if perturb == Some(names::MARKER_FORCES) {
            &doubled
        } else {
            &forces
        };
        let mut io = Io {
            inputs: vec![
                (names::MARKERS, PortSlice::Marker(mk)),
                (names::MARKER_FORCES, PortSlice::Vec3(fs)),
            ],
            outputs: vec![(
                names::MARKER_VELOCITIES,
                PortSliceMut::Vec3(&mut velocities),
            )],
        };
        let r = c.do_step(k, k as f64 * dt, dt, &mut io)?;
        let mut bits: Vec<u64> = velocities
            .iter()
            .flat_map(|v| v.v.map(f64::to_bits))
            .collect();
        // Every diagnostic but the timers (wall-clock seconds are not state) and the spread
        // force, which echoes the forces received (so that a fluid ignoring them fails).
        bits.extend(
            r.diagnostics
                .iter()
                .filter(|(name, _)| {
                    !name.ends_with("_seconds") && !name.starts_with("spread_force")
                })
                .map(|(_, v)| v.to_bits()),
        );
        Ok(bits)
    };
    conformance::component(|| FluidComponent::new(&s).unwrap(), &mut exit, &mut step).unwrap();
}

#[test]
fn the_fluid_reports_what_it_declares_and_steps_by_the_granted_dt() {
    // Without filaments: no ports, no IBM diagnostics; every step reports exactly the
    // diagnostics its model description declares, in order.
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenes/couette-startup.toml"
    ))
    .unwrap();
    let s = Scene::from_toml(&text).unwrap();
    let mut c = Lifecycled::new(FluidComponent::new(&s).unwrap());
    let declared = c.model_description().diagnostics;
    assert!(c.model_description().ports.is_empty());
    assert!(
        !declared.iter().any(|d| d.starts_with("spread_force")),
        "{declared:?}"
    );
    c.enter_initialization_mode().unwrap();
    c.exit_initialization_mode(&mut Io::default()).unwrap();
    // The coordinator owns time: a step of another Δt than the scene's advances by that Δt.
    let dt = 3.0 * s.run.dt;
    let r = c.do_step(0, 0.0, dt, &mut Io::default()).unwrap();
    let reported: Vec<String> = r.diagnostics.iter().map(|(n, _)| n.clone()).collect();
    assert_eq!(reported, declared);
    let t = c.inner().solver().time();
    assert!((t - dt).abs() < 1e-15, "after one step of {dt}: t = {t}");
}

/// Markers along a line through the box, shifted by `shift` cells in every direction, and
/// forces that vary along it, scaled by `scale`.
fn line_markers(m: usize, shift: f64) -> Vec<Marker> {
    (0..m)
        .map(|k| Marker {
            position: [
                0.2 + 1.5 * k as f64 / m as f64,
                0.6 + 0.01 * (k % 5) as f64,
                1.0,
            ]
            .map(|x| x + shift / 8.0),
            weight: 1e-3,
        })
        .collect()
}

fn line_forces(m: usize, scale: f64) -> Vec<Vec3> {
    (0..m)
        .map(|k| Vec3 {
            v: [scale * (k as f64 * 0.3).sin(), 0.2 * scale, -0.1],
        })
        .collect()
}

/// One step of Δt 0.01: the forces at the current markers, the next markers; the bits of the
/// velocities interpolated there and of the step's diagnostics (timers apart).
fn fluid_step(
    c: &mut Lifecycled<FluidComponent>,
    k: u64,
    forces: &[Vec3],
    next: &[Marker],
) -> Vec<u64> {
    common::step_bits(c, k, forces, next, 0.01)
}

/// A component of `scene` through its initialisation, with the markers `start`.
fn initialised(scene: &Scene, start: &[Marker]) -> Lifecycled<FluidComponent> {
    let mut c = Lifecycled::new(FluidComponent::new(scene).unwrap());
    c.enter_initialization_mode().unwrap();
    let mut v = vec![Vec3::default(); start.len()];
    let mut io = Io {
        inputs: vec![(names::MARKERS, PortSlice::Marker(start))],
        outputs: vec![(names::MARKER_VELOCITIES, PortSliceMut::Vec3(&mut v))],
    };
    c.exit_initialization_mode(&mut io).unwrap();
    c
}

#[test]
fn a_step_repeated_with_other_markers_gives_the_bits_of_its_last_iteration_taken_once() {
    // Every iteration of a repeated step must spread at the step's start markers (put back by
    // return_to_step_start) and interpolate at its own new markers, and the committed
    // iteration's markers must be the next step's. Stale markers anywhere (the previous
    // iteration's, or the start's where the new ones belong) change the bits.
    let s = scene();
    let m = s.marker_count();
    let start = line_markers(m, 0.0);
    let fresh = || initialised(&s, &start);
    let iterates = [(0.3, 1.0), (0.7, 2.0), (1.1, -1.5)];
    let (last_shift, last_scale) = iterates[2];
    let mut iterated = fresh();
    iterated.keep_step_start().unwrap();
    let mut outputs = Vec::new();
    for (k, &(shift, scale)) in iterates.iter().enumerate() {
        if k > 0 {
            iterated.return_to_step_start().unwrap();
        }
        outputs.push(fluid_step(
            &mut iterated,
            0,
            &line_forces(m, scale),
            &line_markers(m, shift),
        ));
    }
    assert!(outputs[0] != outputs[2], "the iterates must differ");
    let mut once = fresh();
    let direct = fluid_step(
        &mut once,
        0,
        &line_forces(m, last_scale),
        &line_markers(m, last_shift),
    );
    assert!(
        outputs[2] == direct,
        "the last iteration differs from the step taken once"
    );
    // The next step spreads at the committed markers.
    iterated.keep_step_start().unwrap();
    let (forces, next) = (line_forces(m, 0.5), line_markers(m, 1.4));
    assert!(
        fluid_step(&mut iterated, 1, &forces, &next) == fluid_step(&mut once, 1, &forces, &next),
        "the step after the repeated one differs"
    );
    assert!(iterated.get_state().unwrap() == once.get_state().unwrap());
}

#[test]
fn the_spread_force_moment_is_recorded_with_stress_parts_without_changing_a_bit() {
    let plain = scene();
    let mut asked = plain.clone();
    asked.record.stress_parts = true;
    let m = plain.marker_count();
    let start = line_markers(m, 0.0);
    let run = |s: &Scene| {
        let mut c = initialised(s, &start);
        let forces = line_forces(m, 1.0);
        let next = line_markers(m, 0.5);
        let mut v = vec![Vec3::default(); m];
        let mut io = Io {
            inputs: vec![
                (names::MARKERS, PortSlice::Marker(&next)),
                (names::MARKER_FORCES, PortSlice::Vec3(&forces)),
            ],
            outputs: vec![(names::MARKER_VELOCITIES, PortSliceMut::Vec3(&mut v))],
        };
        let r = c.do_step(0, 0.0, 0.01, &mut io).unwrap();
        let described = c.model_description().diagnostics.clone();
        (c.get_state().unwrap(), r.diagnostics, described, forces, c)
    };
    let (state0, d0, _, _, _) = run(&plain);
    let (state1, d1, described, forces, c) = run(&asked);
    assert!(state0 == state1, "recording the moment changed the fluid");
    assert_eq!(
        described,
        d1.iter().map(|x| x.0.clone()).collect::<Vec<_>>()
    );
    assert_eq!(d0.len() + 2, d1.len());
    let get = |name: &str| d1.iter().find(|x| x.0 == name).unwrap().1;
    // The markers are more than a cell from the walls (y ≈ 0.6 of 2): the markers' own moment
    // about the middle, −(1/V) Σ w F_x (Y − 1), by hand.
    let [lx, ly, lz] = plain.fluid.as_ref().unwrap().size;
    let (mut want, mut size) = (0.0, 0.0);
    for (x, f) in start.iter().zip(&forces) {
        let term = x.weight * f.v[0] * (x.position[1] - 0.5 * ly) / (lx * ly * lz);
        want -= term;
        size += term.abs();
    }
    let got = get("force_moment_xy");
    assert!(
        (got - want).abs() < 1e-12 * size,
        "force_moment_xy {got} against {want}"
    );
    // The plane means of u in the first and last rows of centres, from the velocity after the
    // step.
    let u = &c.inner().solver().velocity().u;
    let (plane, rows) = (
        u.plane_slice(0).len(),
        u.data.len() / u.plane_slice(0).len(),
    );
    let mean = |j: usize| u.plane_slice(j).iter().sum::<f64>() / plane as f64;
    let mean_abs = |j: usize| u.plane_slice(j).iter().map(|x| x.abs()).sum::<f64>() / plane as f64;
    let du = mean(rows - 1) - mean(0);
    assert!(du > 0.0, "the Couette start: {du}");
    // The node sums by z-rows (fluid_node::rows), this in storage order: the two orders of n
    // additions differ by at most 2 n ε of the sum of magnitudes each.
    let got = get("inner_velocity_difference");
    let bound = 2.0 * plane as f64 * f64::EPSILON * (mean_abs(rows - 1) + mean_abs(0));
    assert!(
        (got - du).abs() <= bound,
        "inner_velocity_difference {got} against {du} (bound {bound:e})"
    );
}
