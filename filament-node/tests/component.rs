//! The filament component passes interfaces' component conformance suite.

use filament_node::component::{FilamentComponent, NODES};
use filament_node::interactions::{InteractionParams, Interactions};
use filament_node::{End, Filament, FilamentParams, Inertia};
use interfaces::conformance;
use interfaces::lifecycle::{Io, Lifecycled, PortSlice, PortSliceMut};
use interfaces::ports::{names, Marker, Vec3, REPORT_VALUES};
use interfaces::scene::Scene;

#[test]
fn the_filament_component_conforms() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenes/quickstart.toml"
    ))
    .unwrap();
    let s = Scene::from_toml(&text).unwrap();
    let m = s.marker_count();
    let n = m / interfaces::scene::MARKERS_PER_NODE;
    // A shear-like flow sampled at the markers.
    let velocities: Vec<Vec3> = (0..m)
        .map(|k| Vec3 {
            v: [
                0.3 * ((k / 5) as f64 / n as f64 - 0.5),
                0.01 * (k % 5) as f64,
                0.0,
            ],
        })
        .collect();
    // Other inputs: the same flow with a uniform stream added.
    let streaming: Vec<Vec3> = velocities
        .iter()
        .map(|u| Vec3 {
            v: [u.v[0] + 0.05, u.v[1], u.v[2]],
        })
        .collect();
    let (mut nodes, mut forces, mut markers) = (
        vec![Vec3::default(); n],
        vec![Vec3::default(); m],
        vec![Marker::default(); m],
    );
    let mut exit = |c: &mut Lifecycled<FilamentComponent>| {
        let (mut a, mut b) = (vec![Vec3::default(); n], vec![Marker::default(); m]);
        let mut io = Io {
            inputs: vec![],
            outputs: vec![
                (NODES, PortSliceMut::Vec3(&mut a)),
                (names::MARKERS, PortSliceMut::Marker(&mut b)),
            ],
        };
        c.exit_initialization_mode(&mut io)
    };
    let mut step =
        |c: &mut Lifecycled<FilamentComponent>, k: u64, dt: f64, perturb: Option<&str>| {
            let u = if perturb == Some(names::MARKER_VELOCITIES) {
                &streaming
            } else {
                &velocities
            };
            let mut io = Io {
                inputs: vec![(names::MARKER_VELOCITIES, PortSlice::Vec3(u))],
                outputs: vec![
                    (NODES, PortSliceMut::Vec3(&mut nodes)),
                    (names::MARKER_FORCES, PortSliceMut::Vec3(&mut forces)),
                    (names::MARKERS, PortSliceMut::Marker(&mut markers)),
                ],
            };
            let r = c.do_step(k, k as f64 * dt, dt, &mut io)?;
            let mut bits: Vec<u64> = nodes
                .iter()
                .chain(&forces)
                .flat_map(|v| v.v.map(f64::to_bits))
                .collect();
            bits.extend(markers.iter().flat_map(|mk| mk.position.map(f64::to_bits)));
            // Every diagnostic but the timers (wall-clock seconds are not state).
            bits.extend(
                r.diagnostics
                    .iter()
                    .filter(|(name, _)| !name.ends_with("_seconds"))
                    .map(|(_, v)| v.to_bits()),
            );
            Ok(bits)
        };
    conformance::component(|| FilamentComponent::new(&s).unwrap(), &mut exit, &mut step).unwrap();
}

/// Node positions after `steps` steps of the filament-only `scene`.
fn run_alone(scene: &Scene, steps: u64) -> Vec<u64> {
    run_recorded(scene, steps).0
}

/// Two hinged filaments of 17 nodes under gravity, the first hinged at the origin leaning by
/// `lean` in x, the second hinged `separation` along x leaning the other way; with
/// `[filaments.interactions]` (and d = 1/16) when `interactions`, and `extra` appended.
fn two_hinged(separation: f64, lean: f64, interactions: bool, extra: &str) -> Scene {
    let with = if interactions {
        "diameter = 0.0625\n\n[filaments.interactions]\nreynolds = 1.0\n"
    } else {
        ""
    };
    Scene::from_toml(&format!(
        r#"
[run]
name = "two"
steps = 300
dt = 0.001

[filaments]
model = "inertial"
inertia_coefficient = 1.0
gravity = [0.0, -1.0, 0.0]
nodes = 17
length = 1.0
bending = 0.01
ends = ["hinged", "free"]
{with}
[[filaments.placement]]
start = [0.0, 0.0, 0.0]
direction = [{lean:?}, -0.95, 0.0]

[[filaments.placement]]
start = [{separation:?}, 0.0, 0.0]
direction = [{:?}, -0.95, 0.0]
{extra}"#,
        -lean
    ))
    .unwrap()
}

#[test]
fn interactions_that_find_no_pair_change_nothing() {
    let scene = |sep: f64, interactions: bool| two_hinged(sep, 0.3, interactions, "");
    // Far apart: bit for bit the solver without the module.
    assert_eq!(
        run_alone(&scene(3.0, false), 300),
        run_alone(&scene(3.0, true), 300)
    );
    // Swinging into each other: the interactions act (the comparison above can fail).
    assert_ne!(
        run_alone(&scene(0.62, false), 300),
        run_alone(&scene(0.62, true), 300)
    );
}

/// What a run of the filament-only `scene` gave: the node positions at its end (as bits),
/// the diagnostics of every step, and the positions at the start of every step.
type Recorded = (Vec<u64>, Vec<Vec<(String, f64)>>, Vec<Vec<[f64; 3]>>);

fn run_recorded(scene: &Scene, steps: u64) -> Recorded {
    let mut c = Lifecycled::new(FilamentComponent::new(scene).unwrap());
    let n = c.model_description().port(NODES).unwrap().count;
    let mut nodes = vec![Vec3::default(); n];
    c.enter_initialization_mode().unwrap();
    let mut io = Io {
        inputs: vec![],
        outputs: vec![(NODES, PortSliceMut::Vec3(&mut nodes))],
    };
    c.exit_initialization_mode(&mut io).unwrap();
    let dt = scene.run.dt;
    let (mut diagnostics, mut starts) = (vec![], vec![]);
    for k in 0..steps {
        starts.push(nodes.iter().map(|v| v.v).collect());
        let mut io = Io {
            inputs: vec![],
            outputs: vec![(NODES, PortSliceMut::Vec3(&mut nodes))],
        };
        diagnostics.push(
            c.do_step(k, k as f64 * dt, dt, &mut io)
                .unwrap()
                .diagnostics,
        );
    }
    let bits = nodes.iter().flat_map(|v| v.v.map(f64::to_bits)).collect();
    (bits, diagnostics, starts)
}

#[test]
fn contact_statistics_are_recorded_without_changing_a_bit_of_the_run() {
    // Two hinged filaments d/8 apart at their hinges, swinging together under gravity: the
    // interactions act, gently enough that the filaments stay inextensible.
    let d = 0.0625;
    let plain = two_hinged(0.0703125, -0.3, true, "");
    let asked = two_hinged(0.0703125, -0.3, true, "\n[record]\ncontacts = true\n");
    let (x0, d0, _) = run_recorded(&plain, 300);
    let (x1, d1, starts) = run_recorded(&asked, 300);
    assert_eq!(x0, x1, "recording the contacts changed the motion");
    // The model descriptions name exactly what the steps report.
    for (scene, steps) in [(&plain, &d0), (&asked, &d1)] {
        let c = Lifecycled::new(FilamentComponent::new(scene).unwrap());
        let described = &c.model_description().diagnostics;
        for step in steps {
            let reported: Vec<&String> = step.iter().map(|x| &x.0).collect();
            assert_eq!(described.iter().collect::<Vec<_>>(), reported);
        }
    }
    let mut closest = f64::INFINITY;
    for (a, b) in d0.iter().zip(&d1) {
        // The same diagnostics, bit for bit, then the contact statistics.
        assert_eq!(a.len() + 7, b.len(), "{b:?}");
        for (p, q) in a.iter().zip(b) {
            assert!(
                p.0 == q.0 && (p.1.to_bits() == q.1.to_bits() || p.0.ends_with("seconds")),
                "{p:?} {q:?}"
            );
        }
        let get = |name: &str| {
            b.iter()
                .find(|x| x.0 == name)
                .unwrap_or_else(|| panic!("no {name}"))
                .1
        };
        let (pairs, gap) = (get("contact_pairs"), get("min_pair_gap"));
        // A pair of filaments in contact exactly when their smallest gap is within h_a = d/4.
        assert_eq!(
            pairs > 0.0,
            gap < 0.25 * d,
            "contact_pairs {pairs}, min_pair_gap {gap}"
        );
        let quarters: f64 = (1..=4).map(|k| get(&format!("gap_pairs_q{k}"))).sum();
        assert_eq!(pairs > 0.0, quarters + get("overlaps") > 0.0, "{b:?}");
        assert!(
            get("min_gap") <= gap,
            "min_gap is the smaller of the pair and the wall gaps"
        );
        closest = closest.min(gap);
    }
    assert!(
        closest < 0.25 * d,
        "the filaments never came within h_a: {closest}"
    );
    // Each value is the one the interactions find for the positions at the start of its step
    // (the component's parameters: d, h_a = d/4, the repulsion's cut-off 1.25 d, no walls).
    let p = InteractionParams {
        periodic: false,
        walls: false,
        ..InteractionParams::paper(d, 16.0, 1.0, [1.0; 3])
    };
    let fp = FilamentParams {
        length: 1.0,
        bending: 0.01,
        inertia: Inertia::Inertial { coefficient: 1.0 },
        gravity: [0.0; 3],
        ends: [End::Free, End::Free],
    };
    let mut acted = 0;
    for (x, b) in starts.iter().zip(&d1) {
        let fs: Vec<Filament> = x
            .chunks(17)
            .map(|c| Filament::new(fp, c).unwrap())
            .collect();
        let mut it = Interactions::new(p).unwrap();
        it.search(&fs, 1e-3);
        let mut forces = vec![[0.0; 3]; x.len()];
        let r = it.forces(&fs, &mut forces);
        let q = r.gap_quarters;
        let expected = [
            ("contact_pairs", r.contact_filaments as f64),
            ("overlaps", r.overlaps as f64),
            ("gap_pairs_q1", q[0] as f64),
            ("gap_pairs_q2", q[1] as f64),
            ("gap_pairs_q3", q[2] as f64),
            ("gap_pairs_q4", q[3] as f64),
            ("min_pair_gap", r.min_gap),
        ];
        for (name, want) in expected {
            let got = b.iter().find(|x| x.0 == name).unwrap().1;
            assert_eq!(
                got.to_bits(),
                want.to_bits(),
                "{name}: {got} against {want}"
            );
        }
        acted += usize::from(q.iter().any(|&n| n > 0));
    }
    assert!(
        acted > 0,
        "no step had a pair within h_a: the mapping is untested"
    );
    // The largest set, coupled with interactions (the campaign's scene), fits in a report.
    let reduced = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenes/suspension-reduced.toml"
    );
    let text = std::fs::read_to_string(reduced).unwrap();
    let scene =
        Scene::from_toml(&text.replace("[record]\n", "[record]\ncontacts = true\n")).unwrap();
    assert!(scene.record.contacts);
    let c = Lifecycled::new(FilamentComponent::new(&scene).unwrap());
    let names = &c.model_description().diagnostics;
    assert!(names.iter().any(|n| n == "contact_pairs"), "{names:?}");
    assert!(
        names.len() <= REPORT_VALUES,
        "{} diagnostics: {names:?}",
        names.len()
    );
}

#[test]
fn a_ghost_point_pushed_through_a_wall_is_published_on_the_wall() {
    // A filament along x just above the bottom wall, its ghosts 0.125 from its nodes, in a
    // flow towards the wall: its nodes come closer to the wall than the ghost radius.
    let s = Scene::from_toml(
        r#"
[run]
name = "wall"
steps = 10
dt = 0.01
[fluid]
cells = [16, 16, 16]
size = [2.0, 2.0, 2.0]
reynolds = 0.1
[filaments]
model = "neutrally-buoyant"
nodes = 9
length = 1.0
bending = 0.05
diameter = 0.125
ghost_radius = 1.0
[[filaments.placement]]
start = [0.5, 0.13, 1.0]
direction = [1.0, 0.0, 0.0]
[coupling]
scheme = "explicit"
"#,
    )
    .unwrap();
    let m = s.marker_count();
    let towards = vec![
        Vec3 {
            v: [0.0, -5.0, 0.0]
        };
        m
    ];
    let (mut c, mut nodes, mut forces, mut markers) = initialised(&s);
    let mut on_wall = 0;
    for k in 0..10 {
        let mut io = Io {
            inputs: vec![(names::MARKER_VELOCITIES, PortSlice::Vec3(&towards))],
            outputs: vec![
                (NODES, PortSliceMut::Vec3(&mut nodes)),
                (names::MARKER_FORCES, PortSliceMut::Vec3(&mut forces)),
                (names::MARKERS, PortSliceMut::Marker(&mut markers)),
            ],
        };
        c.do_step(k, k as f64 * 0.01, 0.01, &mut io).unwrap();
        let lowest = nodes.iter().map(|x| x.v[1]).fold(f64::INFINITY, f64::min);
        if lowest < 0.0 {
            break;
        }
        for (i, node) in nodes.iter().enumerate() {
            assert_eq!(
                markers[5 * i].position,
                node.v,
                "the node's marker is the node"
            );
            for g in 1..5 {
                let y = markers[5 * i + g].position[1];
                assert!(y >= 0.0, "step {k}: a ghost at y = {y}");
                if y == 0.0 && node.v[1] < 0.125 {
                    on_wall += 1;
                }
            }
        }
    }
    assert!(
        on_wall > 0,
        "no node came within the ghost radius of the wall"
    );
}

/// Two filaments along z, their centrelines 1.1 d apart on a diagonal of the shear plane
/// (inside the repulsion's cut-off 1.25 d), in a channel 2 high; `record` is appended.
fn diagonal_pair(record: &str) -> Scene {
    let d = 0.0625;
    let (dx, dy) = (0.8 * 1.1 * d, 0.6 * 1.1 * d);
    Scene::from_toml(&format!(
        r#"
[run]
name = "pair"
steps = 200
dt = 0.001
[fluid]
cells = [16, 16, 16]
size = [2.0, 2.0, 2.0]
reynolds = 1.0
[filaments]
model = "neutrally-buoyant"
nodes = 17
length = 1.0
bending = 0.05
diameter = {d:?}
[filaments.interactions]
friction = 0.3
[[filaments.placement]]
start = [0.8, 0.9, 0.5]
direction = [0.0, 0.0, 1.0]
[[filaments.placement]]
start = [{:?}, {:?}, 0.5]
direction = [0.0, 0.0, 1.0]
[coupling]
scheme = "explicit"
{record}"#,
        0.8 + dx,
        0.9 + dy
    ))
    .unwrap()
}

/// Per step: the diagnostics, the markers the forces were spread at (the step's start), the
/// forces, and the nodes at the step's start, in a shear u = (y − 1, 0, 0) sampled at them.
type Coupled = Vec<(Vec<(String, f64)>, Vec<Marker>, Vec<Vec3>, Vec<[f64; 3]>)>;

/// A coupled component of `scene` through its initialisation, with its nodes, marker forces
/// and markers (those of the first step's start).
fn initialised(
    scene: &Scene,
) -> (
    Lifecycled<FilamentComponent>,
    Vec<Vec3>,
    Vec<Vec3>,
    Vec<Marker>,
) {
    let m = scene.marker_count();
    let n = m / interfaces::scene::MARKERS_PER_NODE;
    let mut c = Lifecycled::new(FilamentComponent::new(scene).unwrap());
    c.enter_initialization_mode().unwrap();
    let (mut nodes, forces, mut markers) = (
        vec![Vec3::default(); n],
        vec![Vec3::default(); m],
        vec![Marker::default(); m],
    );
    let mut io = Io {
        inputs: vec![],
        outputs: vec![
            (NODES, PortSliceMut::Vec3(&mut nodes)),
            (names::MARKERS, PortSliceMut::Marker(&mut markers)),
        ],
    };
    c.exit_initialization_mode(&mut io).unwrap();
    (c, nodes, forces, markers)
}

fn run_coupled(scene: &Scene) -> Coupled {
    let (mut c, mut nodes, mut forces, mut markers) = initialised(scene);
    let dt = scene.run.dt;
    let mut out = vec![];
    for k in 0..scene.run.steps {
        let (start, at) = (markers.clone(), nodes.iter().map(|v| v.v).collect());
        let shear: Vec<Vec3> = markers
            .iter()
            .map(|x| Vec3 {
                v: [x.position[1] - 1.0, 0.0, 0.0],
            })
            .collect();
        let mut io = Io {
            inputs: vec![(names::MARKER_VELOCITIES, PortSlice::Vec3(&shear))],
            outputs: vec![
                (NODES, PortSliceMut::Vec3(&mut nodes)),
                (names::MARKER_FORCES, PortSliceMut::Vec3(&mut forces)),
                (names::MARKERS, PortSliceMut::Marker(&mut markers)),
            ],
        };
        let report = c.do_step(k, k as f64 * dt, dt, &mut io).unwrap();
        out.push((report.diagnostics, start, forces.clone(), at));
    }
    out
}

#[test]
fn the_stress_parts_are_recorded_without_changing_a_bit_and_are_the_moments_they_name() {
    let plain = diagonal_pair("[record]\ncontacts = true\n");
    let asked = diagonal_pair("[record]\ncontacts = true\nstress_parts = true\n");
    assert!(asked.record.stress_parts && !plain.record.stress_parts);
    let (r0, r1) = (run_coupled(&plain), run_coupled(&asked));
    let c = Lifecycled::new(FilamentComponent::new(&asked).unwrap());
    let described = c.model_description().diagnostics.clone();
    assert!(described.len() <= REPORT_VALUES, "{described:?}");
    let (d, volume) = (0.0625, 8.0);
    let area = std::f64::consts::FRAC_PI_4 * d * d;
    let fp = FilamentParams {
        length: 1.0,
        bending: 0.05,
        inertia: Inertia::Inertial { coefficient: 1.0 },
        gravity: [0.0; 3],
        ends: [End::Free, End::Free],
    };
    let mut p = InteractionParams::paper(d, 16.0, 1.0, [2.0; 3]);
    p.friction = 0.3;
    let mut lubricated = 0;
    for (k, (a, b)) in r0.iter().zip(&r1).enumerate() {
        // The motion and the forces bit for bit; the same diagnostics, then the three parts.
        assert_eq!(a.2, b.2, "step {k}: recording the parts changed the forces");
        let reported: Vec<&String> = b.0.iter().map(|x| &x.0).collect();
        assert_eq!(described.iter().collect::<Vec<_>>(), reported);
        assert_eq!(a.0.len() + 3, b.0.len());
        for (p, q) in a.0.iter().zip(&b.0) {
            assert!(
                p.0 == q.0 && (p.1.to_bits() == q.1.to_bits() || p.0.ends_with("seconds")),
                "{p:?} {q:?}"
            );
        }
        let get = |name: &str| b.0.iter().find(|x| x.0 == name).unwrap().1;
        // The net-force moment from the markers and forces the fluid received, by hand: per
        // filament (85 markers) its x-force times its weighted centre's height above y = 1.
        let (mut want, mut size) = (0.0, 0.0);
        for (xs, fs) in b.1.chunks(85).zip(b.2.chunks(85)) {
            let w: f64 = xs.iter().map(|x| x.weight).sum();
            let cy = xs.iter().map(|x| x.weight * x.position[1]).sum::<f64>() / w;
            let fx: f64 = xs.iter().zip(fs).map(|(x, f)| x.weight * f.v[0]).sum();
            want -= fx * (cy - 1.0) / volume;
            size += (fx * (cy - 1.0) / volume).abs();
        }
        let got = get("net_force_moment_xy");
        assert!(
            (got - want).abs() <= 1e-13 * size,
            "step {k}: net_force_moment_xy {got} against {want}"
        );
        // The contacts' part: what the interactions find at the step's start, times the
        // markers' weight per length (the cross-section) over the volume. The first step
        // starts at rest (no lubrication, no friction: positions alone), so it is compared bit
        // for bit; later ones need the node velocities, and the lubrication must then act.
        if k == 0 {
            let fs: Vec<Filament> =
                b.3.chunks(17)
                    .map(|x| Filament::new(fp, x).unwrap())
                    .collect();
            let mut it = Interactions::new(p).unwrap();
            it.search(&fs, 1e-3);
            let mut forces = vec![[0.0; 3]; 34];
            let r = it.forces(&fs, &mut forces);
            let contact = area * r.centre_virial_xy[0] / volume;
            assert!(
                contact != 0.0,
                "the pair placed within the cut-off is not repelled"
            );
            assert_eq!(get("contact_stress_xy").to_bits(), contact.to_bits());
            assert_eq!(get("lubrication_stress_xy"), 0.0, "at rest: no lubrication");
        }
        lubricated += usize::from(get("lubrication_stress_xy") != 0.0);
        // A filament's net force on the fluid is its pair forces' less the rate of change of
        // its momentum. Started at rest in the shear, the pair's net-force moment oscillates
        // about the pair forces' for some 20 steps; once the filaments move with the flow
        // (from step 50: measured, the difference is then 4e-4 … 7e-4 of it, the slow
        // deceleration of the pair pushed apart) the two agree to 2e-3.
        let pairs = get("contact_stress_xy") + get("lubrication_stress_xy");
        let net = get("net_force_moment_xy");
        if k >= 50 {
            assert!(
                (net - pairs).abs() <= 2e-3 * pairs.abs() && pairs != 0.0,
                "step {k}: net-force moment {net} against the pair forces' {pairs}"
            );
        }
    }
    assert!(
        lubricated > 0,
        "the shear never drove a lubricated gap: nothing tested"
    );
}
