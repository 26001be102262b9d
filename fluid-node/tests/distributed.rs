//! The fluid component on z-slabs over 1, 2 and 3 ranks (the threads communicator; rank 0
//! drives, the others follow) against the serial component: the same lifecycle calls give
//! the same marker velocities, diagnostics (timers apart), states and snapshots, bit for bit,
//! with markers in every slab and on the seams between them.

mod common;

use fluid_node::comm::{Communicator, Threads};
use fluid_node::component::{FluidBackend, FluidComponent, FluidStart};
use fluid_node::distributed::{follow, SlabDriver, SlabPart};
use interfaces::lifecycle::{Component, Io, Lifecycled, PortSlice, PortSliceMut};
use interfaces::ports::{names, Marker, Vec3};
use interfaces::scene::Scene;

fn scene() -> Scene {
    // 10 z-planes: 5, 5 on two ranks, 4, 3, 3 on three.
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenes/quickstart.toml"
    ))
    .unwrap()
    .replace("cells = [32, 32, 32]", "cells = [14, 12, 10]")
    .replace("diameter = 0.125", "diameter = 0.25")
    .replace("[record]", "[record]\nstress_parts = true");
    Scene::from_toml(&text).unwrap()
}

/// Markers across the whole box in z (the first at z = 0, one on each seam of a 2- and a
/// 3-rank split of 10 planes), at heights within a cell of both walls too, two in three of
/// them given outside the box in z (one period below or above).
fn markers(m: usize, shift: f64) -> Vec<Marker> {
    let dz = 2.0 / 10.0;
    (0..m)
        .map(|k| {
            let z = match k {
                0 => 0.0,
                1 => 4.0 * dz,
                2 => 5.0 * dz,
                3 => 7.0 * dz - 1e-12,
                _ => 1.999 * k as f64 / m as f64,
            };
            Marker {
                position: [
                    0.1 + 1.8 * k as f64 / m as f64 + 0.05 * shift,
                    0.05 + 1.9 * (k % 7) as f64 / 6.0 * (1.0 - 0.01 * shift),
                    // In the box, and one box below or above it (the filaments do not wrap
                    // their markers; the kernel does).
                    (z + 0.03 * shift).rem_euclid(2.0) + 2.0 * ((k % 3) as f64 - 1.0),
                ],
                weight: 1e-3,
            }
        })
        .collect()
}

fn forces(m: usize, scale: f64) -> Vec<Vec3> {
    (0..m)
        .map(|k| Vec3 {
            v: [scale * (k as f64 * 0.3).sin(), 0.2 * scale, -0.1 * scale],
        })
        .collect()
}

/// A step of the scene's Δt ([`common::step_bits`]).
fn step<C: Component>(c: &mut Lifecycled<C>, k: u64, f: &[Vec3], next: &[Marker]) -> Vec<u64> {
    common::step_bits(c, k, f, next, 0.005)
}

/// What a component gives for one fixed sequence of lifecycle calls: the initial velocities,
/// a step taken, undone and taken again (implicit coupling), a second step of another Δt, the
/// state, a snapshot, and a step after the state is set back.
fn sequence<B: FluidBackend>(component: FluidComponent<B>, m: usize) -> (Vec<Vec<u64>>, Vec<u8>) {
    let mut c = Lifecycled::new(component);
    c.enter_initialization_mode().unwrap();
    let mut v = vec![Vec3::default(); m];
    let start = markers(m, 0.0);
    let mut io = Io {
        inputs: vec![(names::MARKERS, PortSlice::Marker(&start))],
        outputs: vec![(names::MARKER_VELOCITIES, PortSliceMut::Vec3(&mut v))],
    };
    c.exit_initialization_mode(&mut io).unwrap();
    let mut out = vec![v.iter().flat_map(|v| v.v.map(f64::to_bits)).collect()];
    c.keep_step_start().unwrap();
    out.push(step(&mut c, 0, &forces(m, 1.0), &markers(m, 0.4)));
    c.return_to_step_start().unwrap();
    out.push(step(&mut c, 0, &forces(m, 2.0), &markers(m, 0.7)));
    c.keep_step_start().unwrap();
    // Another Δt than the scene's (the coordinator's to grant): the factors change on every rank.
    out.push(common::step_bits(
        &mut c,
        1,
        &forces(m, -1.5),
        &markers(m, 1.1),
        0.004,
    ));
    let state = c.get_state().unwrap();
    let snap = c.snapshot(2, 0.01, 0.005).unwrap().to_bytes();
    out.push(snap.iter().map(|&b| u64::from(b)).collect());
    out.push(step(&mut c, 2, &forces(m, 0.5), &markers(m, 1.3)));
    c.set_state(&state).unwrap();
    out.push(step(&mut c, 2, &forces(m, 0.5), &markers(m, 1.3)));
    (out, state)
}

#[test]
fn the_component_on_slabs_gives_the_serial_components_bits_on_one_two_and_three_ranks() {
    let s = scene();
    let m = s.marker_count();
    let (want, want_state) = sequence(FluidComponent::new(&s).unwrap(), m);
    assert!(want[1] != want[2], "the iterates must differ");
    assert!(
        want[5] == want[6],
        "the step after the state set back is the step before"
    );
    for ranks in 1..=3 {
        let got = Threads::run(ranks, |c| {
            let part = SlabPart::new(c, &FluidStart::of(&s).unwrap()).unwrap();
            if c.rank() == 0 {
                Some(sequence(FluidComponent::on(SlabDriver::new(part), &s), m))
            } else {
                follow(part, None);
                None
            }
        });
        let (out, state) = got[0].as_ref().expect("rank 0's results");
        for (k, (a, b)) in out.iter().zip(&want).enumerate() {
            let first = a.iter().zip(b).position(|(x, y)| x != y);
            assert!(
                a == b,
                "{ranks} ranks: call {k} differs from the serial one (value {first:?} of {})",
                b.len()
            );
        }
        assert!(state == &want_state, "{ranks} ranks: the state");
        assert!(got[1..].iter().all(Option::is_none));
    }
}

#[test]
fn a_grid_too_thin_for_the_ranks_is_refused_by_name() {
    // 10 z-planes over 6 ranks: slabs of one plane, thinner than the IBM's 2-row halo.
    let s = scene();
    let said = Threads::run(6, |c| {
        SlabPart::new(c, &FluidStart::of(&s).unwrap())
            .err()
            .map(|e| e.to_string())
    });
    let e = said[0].as_deref().expect("refused");
    assert!(e.contains("6 ranks") && e.contains("10"), "{e}");
}

#[test]
fn the_scene_read_on_rank_0_reaches_every_rank_and_so_does_its_failure() {
    use fluid_node::distributed::shared_text;
    // Not ASCII only, and longer than a message of one value.
    let text = "[run]\nname = \"ν — Δt\"\n".repeat(50);
    for size in [1, 2, 3] {
        let got = Threads::run(size, |c| {
            shared_text(c, || {
                assert_eq!(c.rank(), 0, "only rank 0 reads");
                Ok(text.clone())
            })
        });
        assert_eq!(got, vec![Ok(text.clone()); size], "{size} ranks");
        let got = Threads::run(size, |c| {
            shared_text(c, || Err("scene.toml: No such file or directory".into()))
        });
        for (r, g) in got.into_iter().enumerate() {
            let want = if r == 0 { "" } else { "rank 0: " };
            assert_eq!(
                g,
                Err(format!("{want}scene.toml: No such file or directory")),
                "{size} ranks, rank {r}"
            );
        }
    }
}
