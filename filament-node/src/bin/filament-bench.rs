//! `filament-bench`: benchmarks and measured maps of the filament solver (release build).
//!
//! ```text
//!   filament-bench cost [STEPS]      3455 filaments of 17 nodes: ms per step, 1 and 2 threads
//!   filament-bench stability DIR     largest stable Δt against B and Δs, vs the explicit estimate
//!   filament-bench accuracy DIR      hanging-filament period error against wall time (chart)
//!   filament-bench contacts [REPS]   neighbour search + interaction forces at the paper's densities
//!   filament-bench contacts REPS crossing|suspension   only φ = 0.106, one placement
//!   filament-bench lubrication       largest stable Δt against the gap, lubrication on
//!   filament-bench models [SCENE]    the component step, flexible against rigid (paper scene)
//! ```
use filament_node::cases::hanging_filament;
use filament_node::filament::shape_from_angle;
use filament_node::ibm::{step_coupled, CouplingScratch, MarkerLayout, MARKERS_PER_NODE};
use filament_node::interactions::{InteractionParams, Interactions};
use filament_node::placement::{random_placement, PlacementSpec};
use filament_node::reference::{period, rod_chain_tip};
use filament_node::rigid::{step_rigid, RigidFibre, RigidScratch};
use filament_node::{Diagnostics, End, Filament, FilamentParams, Inertia, Suspension, Workspace};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool")
}

/// Seconds of each of `reps` calls (after one warm-up), sorted: the minimum is the cost without
/// interference on this shared machine, the median the typical one.
fn timings(reps: usize, f: &mut dyn FnMut()) -> Vec<f64> {
    f();
    let mut t: Vec<f64> = (0..reps)
        .map(|_| {
            let t0 = Instant::now();
            f();
            t0.elapsed().as_secs_f64()
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t
}

fn free_params(bending: f64) -> FilamentParams {
    FilamentParams {
        length: 1.0,
        bending,
        inertia: Inertia::Inertial { coefficient: 1.0 },
        gravity: [0.0; 3],
        ends: [End::Free, End::Free],
    }
}

fn bench_cost(steps: usize) {
    let count = 3455;
    let filaments: Vec<Filament> = (0..count)
        .map(|k| {
            let a = k as f64 * 0.618;
            let e1 = [a.cos(), a.sin() * 0.6, a.sin() * 0.8];
            let x = shape_from_angle(
                17,
                1.0,
                [k as f64 * 0.01, 0.0, 0.0],
                e1,
                [0.0, 0.8, -0.6],
                |s| 0.2 * (2.0 * s + a).sin(),
            );
            Filament::new(free_params(0.02), &x).expect("filament")
        })
        .collect();
    let nodes = count * 17;
    let forces: Vec<[f64; 3]> = (0..nodes)
        .map(|i| [0.01 * (i % 7) as f64, -0.01, 0.02])
        .collect();
    println!(
        "{count} filaments of 17 nodes ({nodes} nodes), {steps} timed steps, contacts excluded"
    );
    println!(
        "{:>8} {:>14} {:>14} {:>16}",
        "threads", "ms/step min", "ms/step median", "ns/node (min)"
    );
    let mut base = None;
    for threads in [1, 2] {
        let t = pool(threads).install(|| {
            let mut s = Suspension::new(filaments.clone());
            let mut d: Vec<Diagnostics> = s.filaments().iter().map(Filament::diagnostics).collect();
            timings(steps, &mut || {
                s.step(1e-3, &forces, &mut d).expect("step");
            })
        });
        let ratio = base
            .map(|b: f64| format!("  ({:.2}x the 1-thread time)", t[0] / b))
            .unwrap_or_default();
        base.get_or_insert(t[0]);
        println!(
            "{threads:>8} {:>14.3} {:>14.3} {:>16.1}{ratio}",
            t[0] * 1e3,
            t[t.len() / 2] * 1e3,
            t[0] * 1e9 / nodes as f64
        );
    }
    bench_coupled(&filaments, steps);
}

/// The same set, neutrally buoyant, stepped as the filament node does in a coupled run (one
/// thread): markers, the ghost couple, the implicit direct forcing and the marker forces, in a
/// shear flow u = (y, 0, 0) sampled at the markers; against the plain step in the same run.
fn bench_coupled(filaments: &[Filament], steps: usize) {
    let layout = MarkerLayout {
        weight_per_length: std::f64::consts::PI / 256.0,
        ghost_radius: 1.0 / 16.0,
    };
    let mut set: Vec<Filament> = filaments
        .iter()
        .map(|f| {
            let params = FilamentParams {
                inertia: Inertia::NeutrallyBuoyant,
                ..*f.params()
            };
            Filament::new(params, f.positions()).expect("filament")
        })
        .collect();
    let markers = 17 * MARKERS_PER_NODE;
    let mut x = vec![[0.0; 3]; markers];
    let mut w = vec![0.0; markers];
    let mut u = vec![[0.0; 3]; markers];
    let mut spread = vec![[0.0; 3]; markers];
    let zero = vec![[0.0; 3]; 17];
    let mut scratch = CouplingScratch::default();
    let mut work = Workspace::default();
    let dt = 1e-3;
    let coupled = pool(1).install(|| {
        timings(steps, &mut || {
            for f in set.iter_mut() {
                layout.markers(f, &mut x, &mut w).expect("markers");
                for (v, p) in u.iter_mut().zip(&x) {
                    *v = [p[1], 0.0, 0.0];
                }
                step_coupled(f, &layout, dt, 1.0, 1, &u, &zero, &mut spread, &mut scratch)
                    .expect("coupled step");
            }
        })
    });
    let plain = pool(1).install(|| {
        timings(steps, &mut || {
            for f in set.iter_mut() {
                f.step(dt, &zero, &mut work).expect("step");
            }
        })
    });
    println!(
        "coupled (markers, ghost couple, implicit forcing), 1 thread: {:.3} ms/step min, {:.3} \
         median; {:.2}x the plain step ({:.3} ms) in this run",
        coupled[0] * 1e3,
        coupled[coupled.len() / 2] * 1e3,
        coupled[0] / plain[0],
        plain[0] * 1e3
    );
    // The rigid model against the flexible one on the same straight fibres (a rigid fibre is
    // straight), the same markers, flow and forcing gain.
    let straight: Vec<Filament> = set
        .iter()
        .map(|f| {
            let x = f.positions();
            let e = filament_node::vec3::sub(x[x.len() - 1], x[0]);
            let n = filament_node::vec3::norm(e);
            let t = e.map(|c| c / n);
            let line = shape_from_angle(17, 1.0, x[0], t, [0.0; 3], |_| 0.0);
            Filament::new(*f.params(), &line).expect("filament")
        })
        .collect();
    let mut flexible = straight.clone();
    let mut rigid_set = straight.clone();
    let mut bodies: Vec<RigidFibre> = straight
        .iter()
        .map(|f| RigidFibre::new(f, [0.0; 3]).expect("rigid fibre"))
        .collect();
    let mut rigid_scratch = RigidScratch::default();
    let gain = 3.56;
    let flexible_t = pool(1).install(|| {
        timings(steps, &mut || {
            for f in flexible.iter_mut() {
                layout.markers(f, &mut x, &mut w).expect("markers");
                for (v, p) in u.iter_mut().zip(&x) {
                    *v = [p[1], 0.0, 0.0];
                }
                step_coupled(
                    f,
                    &layout,
                    dt,
                    gain,
                    1,
                    &u,
                    &zero,
                    &mut spread,
                    &mut scratch,
                )
                .expect("coupled step");
            }
        })
    });
    let rigid_t = pool(1).install(|| {
        timings(steps, &mut || {
            for (f, b) in rigid_set.iter_mut().zip(bodies.iter_mut()) {
                layout.markers(f, &mut x, &mut w).expect("markers");
                for (v, p) in u.iter_mut().zip(&x) {
                    *v = [p[1], 0.0, 0.0];
                }
                step_rigid(
                    b,
                    f,
                    &layout,
                    dt,
                    gain,
                    1,
                    &u,
                    &zero,
                    &mut spread,
                    &mut rigid_scratch,
                )
                .expect("rigid step");
            }
        })
    });
    println!(
        "straight fibres, coupled, gain {gain}, 1 thread: flexible {:.3} ms/step min ({:.3} \
         median), rigid {:.3} ms/step min ({:.3} median): rigid/flexible {:.2}",
        flexible_t[0] * 1e3,
        flexible_t[flexible_t.len() / 2] * 1e3,
        rigid_t[0] * 1e3,
        rigid_t[rigid_t.len() / 2] * 1e3,
        rigid_t[0] / flexible_t[0]
    );
}

/// Does a perturbed free–free filament stay bounded for 2000 steps of `dt`?
fn stays_bounded(nodes: usize, bending: f64, dt: f64) -> bool {
    let x = shape_from_angle(
        nodes,
        1.0,
        [0.0; 3],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        |s| 0.05 * (2.0 * std::f64::consts::PI * s).sin(),
    );
    let mut f = Filament::new(free_params(bending), &x).expect("filament");
    let zero = vec![[0.0; 3]; nodes];
    let mut work = Workspace::default();
    for _ in 0..2000 {
        match f.step(dt, &zero, &mut work) {
            Ok(d) if d.finite && d.inextensibility_error < 0.01 && d.end_to_end < 1.0 + 1e-6 => {}
            _ => return false,
        }
    }
    true
}

/// Relative error of the first free–free period at `dt` (33 nodes).
fn free_free_period_error(bending: f64, dt: f64) -> f64 {
    let bl2 = 22.373;
    let exact = 2.0 * std::f64::consts::PI / (bl2 * bending.sqrt());
    let (b, nodes) = (bl2.sqrt(), 33);
    let sigma = (b.cosh() - b.cos()) / (b.sinh() - b.sin());
    let slope =
        |s: f64| b * ((b * s).sinh() - (b * s).sin() - sigma * ((b * s).cosh() + (b * s).cos()));
    let x = shape_from_angle(
        nodes,
        1.0,
        [0.0; 3],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        |s| 1e-4 * slope(s),
    );
    let mut f = Filament::new(free_params(bending), &x).expect("filament");
    let zero = vec![[0.0; 3]; nodes];
    let mut work = Workspace::default();
    let steps = (3.0 * exact / dt) as usize;
    let mut tip = vec![x[nodes - 1][1]];
    for _ in 0..steps {
        f.step(dt, &zero, &mut work).expect("step");
        tip.push(f.positions()[nodes - 1][1]);
    }
    (period(&tip, dt) / exact - 1.0).abs()
}

fn bench_stability(dir: &Path) {
    std::fs::create_dir_all(dir).expect("output folder");
    let mut md = String::from(
        "| B | nodes | explicit estimate 0.289 Δs² √(1/B) | measured largest stable Δt | ratio |\n|---|---|---|---|---|\n",
    );
    for bending in [1e-3_f64, 1e-2, 1e-1, 1.0] {
        for nodes in [17, 33, 65] {
            let ds = 1.0 / (nodes - 1) as f64;
            let estimate: f64 = 0.289 * ds * ds * (1.0 / bending).sqrt();
            let (mut lo, mut hi) = (estimate * 1e-2, 10.0_f64);
            let top = hi;
            for _ in 0..24 {
                let mid = (lo * hi).sqrt();
                if stays_bounded(nodes, bending, mid) {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            let measured = if lo > 0.99 * top {
                format!("> {top} (top of the search)")
            } else {
                format!("{lo:.3e}")
            };
            let line = format!(
                "| {bending:e} | {nodes} | {estimate:.3e} | {measured} | {:.1} |\n",
                lo / estimate
            );
            print!("{line}");
            md.push_str(&line);
        }
    }
    md.push_str("\nAccuracy at large steps, up to the measured limit (9.7 Δt_e): first free–free period, 33 nodes, B = 1 (explicit estimate Δt_e = ");
    let ds = 1.0 / 32.0;
    let de = 0.289 * ds * ds;
    let _ = writeln!(
        md,
        "{de:.3e}; period 0.2808):\n\n| Δt / Δt_e | relative period error |\n|---|---|"
    );
    for k in [1.0, 3.0, 9.0] {
        let e = free_free_period_error(1.0, k * de);
        let _ = writeln!(md, "| {k} | {e:.3e} |");
        println!("Δt = {k} Δt_e: period error {e:.3e}");
    }
    std::fs::write(dir.join("stability.md"), md).expect("write");
    println!("wrote {}", dir.join("stability.md").display());
}

struct Row {
    nodes: usize,
    dt: f64,
    error: f64,
    seconds: f64,
}

fn bench_accuracy(dir: &Path) {
    std::fs::create_dir_all(dir).expect("output folder");
    let (fr, bending, th0, t_end) = (10.0, 0.01, 0.1 * std::f64::consts::PI, 5.0);
    // Reference: the rod chain, K = 32 and 64, extrapolated (second order in 1/K).
    let dtc = 5e-4;
    let c: Vec<f64> = [32, 64]
        .iter()
        .map(|&k| {
            period(
                &rod_chain_tip(k, dtc, (t_end / dtc) as usize, th0, bending, fr),
                dtc,
            )
        })
        .collect();
    let reference = c[1] + (c[1] - c[0]) / 3.0;
    let mut rows = Vec::new();
    for nodes in [17, 33, 65, 129] {
        for dt in [1e-3, 5e-4, 2.5e-4] {
            let mut f = hanging_filament(nodes, bending, fr, |_| th0).expect("filament");
            let x = f.positions().to_vec();
            let zero = vec![[0.0; 3]; nodes];
            let mut work = Workspace::default();
            let steps = (t_end / dt) as usize;
            let mut tip = Vec::with_capacity(steps + 1);
            tip.push(x[nodes - 1][0]);
            let t0 = Instant::now();
            for _ in 0..steps {
                f.step(dt, &zero, &mut work).expect("step");
                tip.push(f.positions()[nodes - 1][0]);
            }
            let seconds = t0.elapsed().as_secs_f64();
            let error = (period(&tip, dt) / reference - 1.0).abs();
            rows.push(Row {
                nodes,
                dt,
                error,
                seconds,
            });
        }
    }
    let mut md = format!(
        "Reference period (rod chain, K = 32: {:.6}, K = 64: {:.6}, extrapolated): {reference:.6}\n\n| nodes | Δt | relative period error | wall time (s) |\n|---|---|---|---|\n",
        c[0], c[1]
    );
    let mut csv = String::from("nodes,dt,error,wall_seconds\n");
    for r in &rows {
        let _ = writeln!(
            md,
            "| {} | {:e} | {:.3e} | {:.3e} |",
            r.nodes, r.dt, r.error, r.seconds
        );
        let _ = writeln!(csv, "{},{:e},{:e},{:e}", r.nodes, r.dt, r.error, r.seconds);
    }
    print!("{md}");
    std::fs::write(dir.join("speed_accuracy.md"), &md).expect("write");
    std::fs::write(dir.join("speed_accuracy.csv"), csv).expect("write");
    plot(&rows, &dir.join("speed_accuracy.png")).expect("chart");
    println!("wrote {}", dir.display());
}

fn plot(rows: &[Row], path: &PathBuf) -> Result<(), Box<dyn std::error::Error>> {
    use plotters::prelude::*;
    let root = BitMapBackend::new(path, (800, 560)).into_drawing_area();
    root.fill(&WHITE)?;
    let (tmin, tmax) = rows.iter().fold((f64::MAX, 0.0_f64), |(a, b), r| {
        (a.min(r.seconds), b.max(r.seconds))
    });
    let (emin, emax) = rows.iter().fold((f64::MAX, 0.0_f64), |(a, b), r| {
        (a.min(r.error), b.max(r.error))
    });
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Hanging filament (B = 0.01, Fr = 10, 0.1π): period error vs cost",
            ("sans-serif", 18),
        )
        .margin(14)
        .x_label_area_size(44)
        .y_label_area_size(64)
        .build_cartesian_2d(
            (tmin * 0.7..tmax * 1.5).log_scale(),
            (emin * 0.5..emax * 2.0).log_scale(),
        )?;
    chart
        .configure_mesh()
        .x_desc("wall time of the time steps (s), 1 thread")
        .y_desc("relative error of the period")
        .x_label_formatter(&|v| format!("{v:.0e}"))
        .y_label_formatter(&|v| format!("{v:.0e}"))
        .draw()?;
    for (idx, n) in [17, 33, 65, 129].iter().enumerate() {
        let color = Palette99::pick(idx).to_rgba();
        let pts: Vec<(f64, f64)> = rows
            .iter()
            .filter(|r| r.nodes == *n)
            .map(|r| (r.seconds, r.error))
            .collect();
        chart
            .draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))?
            .label(format!("{n} nodes, Δt = 1e-3, 5e-4, 2.5e-4"))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 16, y)], color.stroke_width(2))
            });
        chart.draw_series(pts.iter().map(|&p| Circle::new(p, 4, color.filled())))?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}

/// splitmix64: a seeded stream of uniform numbers in [0, 1) for the random suspensions.
struct Uniform(u64);

impl Uniform {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        (z ^ (z >> 31)) as f64 / (u64::MAX as f64 + 1.0)
    }
}

/// `count` straight filaments of 17 nodes and length 1, placed and oriented at random (seeded)
/// in a box of `size` between its walls, with random node velocities of ±0.05: crossing each
/// other freely (`Overlap::Allowed`, the most pairs in range) or non-overlapping as a
/// suspension is (random sequential addition, touching allowed).
fn random_in(count: usize, seed: u64, dt: f64, size: [f64; 3], overlap: Overlap) -> Vec<Filament> {
    let mut u = Uniform(seed);
    let d = 1.0 / 16.0;
    // A straight filament from `start` along the unit vector `e1`, its node velocities drawn
    // from `u`.
    let moving = |start: [f64; 3], e1: [f64; 3], u: &mut Uniform| {
        let e2 = if e1[0].abs() < 0.9 {
            let n = (e1[1] * e1[1] + e1[2] * e1[2]).sqrt();
            [0.0, -e1[2] / n, e1[1] / n]
        } else {
            let n = (e1[0] * e1[0] + e1[1] * e1[1]).sqrt();
            [-e1[1] / n, e1[0] / n, 0.0]
        };
        let x = shape_from_angle(17, 1.0, start, e1, e2, |_| 0.0);
        let mut f = Filament::new(free_params(0.02), &x).expect("filament");
        let v: Vec<[f64; 3]> = (0..17)
            .map(|_| [0.0; 3].map(|_: f64| 0.1 * (u.next() - 0.5)))
            .collect();
        f.set_velocity(&v, dt).expect("velocity");
        f
    };
    if overlap == Overlap::Forbidden {
        let placed = random_placement(&PlacementSpec {
            count,
            length: 1.0,
            diameter: d,
            domain: size,
            min_gap: 0.0,
            wall_clearance: 0.0,
            seed,
            trials_per_filament: 1000,
        })
        .expect("placement");
        return placed
            .into_iter()
            .map(|p| moving(p.start, p.direction, &mut u))
            .collect();
    }
    let mut out = Vec::with_capacity(count);
    while out.len() < count {
        let start = [size[0] * u.next(), size[1] * u.next(), size[2] * u.next()];
        let (z, phi) = (2.0 * u.next() - 1.0, 2.0 * std::f64::consts::PI * u.next());
        let rho = (1.0 - z * z).sqrt();
        let e1 = [rho * phi.cos(), z, rho * phi.sin()];
        let end_y = start[1] + e1[1];
        if start[1].min(end_y) < d || start[1].max(end_y) > size[1] - d {
            continue;
        }
        out.push(moving(start, e1, &mut u));
    }
    out
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Overlap {
    Allowed,
    Forbidden,
}

fn bench_contacts(reps: usize, dense_only: Option<Overlap>) {
    let dt = 1e-4;
    let d = 1.0 / 16.0;
    println!(
        "neighbour search + interaction forces per node, one thread, median of {reps} calls after \
         a warm-up (and the fastest call)"
    );
    println!(
        "  every step: no pair list (skin 0), the cell search at every step; rebuild: the step \
         that builds the list (skin d/4); reuse: a step on the list"
    );
    println!(
        "{:>6} {:>9} {:>8} {:>8} {:>8} {:>11} {:>9} {:>9} {:>8} {:>10}",
        "phi",
        "filaments",
        "nodes",
        "pairs",
        "listed",
        "every step",
        "rebuild",
        "reuse",
        "fastest",
        "×previous"
    );
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    // Seconds of search + forces: median and fastest of `reps` after a warm-up.
    let time = |it: &mut Interactions, fs: &[Filament], forces: &mut [[f64; 3]], fresh: bool| {
        let mut t = vec![];
        let mut report = None;
        for k in 0..reps + 1 {
            if fresh {
                it.invalidate();
            }
            let t0 = Instant::now();
            it.search(fs, dt);
            let r = it.forces(fs, forces);
            let elapsed = t0.elapsed().as_secs_f64();
            if fresh || k > 0 {
                assert_eq!(r.rebuilt, fresh, "the list was (not) rebuilt");
            }
            report = Some(r);
            if k > 0 {
                t.push(elapsed);
            }
        }
        let fastest = t.iter().copied().fold(f64::INFINITY, f64::min);
        (median(&mut t), fastest, report.expect("one call"))
    };
    let row = |count: usize, size: [f64; 3], overlap: Overlap, previous: &mut Option<f64>| {
        let fs = random_in(count, 7, dt, size, overlap);
        let mut forces = vec![[0.0; 3]; count * 17];
        let params = InteractionParams::paper(d, 16.0, 1.0, size);
        let mut every = Interactions::new(InteractionParams {
            skin: 0.0,
            ..params
        })
        .expect("ok");
        let (every_step, _, r) = time(&mut every, &fs, &mut forces, true);
        let mut listed = Interactions::new(params).expect("params");
        let (rebuild, _, _) = time(&mut listed, &fs, &mut forces, true);
        let (reuse, fastest, with_list) = time(&mut listed, &fs, &mut forces, false);
        assert_eq!(
            r.pairs, with_list.pairs,
            "the list finds the pairs of the cell search"
        );
        let volume = size[0] * size[1] * size[2];
        let phi = count as f64 * std::f64::consts::FRAC_PI_4 * d * d / volume;
        let ratio = previous
            .map(|p| format!("{:.2}", reuse / p))
            .unwrap_or_else(|| "-".into());
        *previous = Some(reuse);
        let per_node = |t: f64| t * 1e9 / (count * 17) as f64;
        println!(
            "{phi:>6.4} {count:>9} {:>8} {:>8} {:>8} {:>11.1} {:>9.1} {:>9.1} {:>8.1} {ratio:>10}",
            count * 17,
            with_list.pairs,
            with_list.listed,
            per_node(every_step),
            per_node(rebuild),
            per_node(reuse),
            per_node(fastest),
        );
        (per_node(rebuild), per_node(reuse))
    };
    if let Some(overlap) = dense_only {
        row(6910, [5.0, 8.0, 5.0], overlap, &mut None);
        return;
    }
    for overlap in [Overlap::Forbidden, Overlap::Allowed] {
        println!(
            "{}",
            match overlap {
                Overlap::Allowed => "random, crossing each other freely (the most pairs in range)",
                Overlap::Forbidden => "random, non-overlapping (random sequential addition)",
            }
        );
        let mut previous = None;
        let mut dense = (0.0, 0.0);
        for count in [1728, 3455, 6910] {
            dense = row(count, [5.0, 8.0, 5.0], overlap, &mut previous);
        }
        // A node moves at most the wall speed γ̇ L_y / 2 = 4 (γ̇ = 1, L = 1): the list lasts
        // (skin / 2) / (4 Δt) steps.
        let skin = InteractionParams::paper(d, 16.0, 1.0, [5.0, 8.0, 5.0]).skin;
        for dt_run in [1e-5, 1e-4, 1e-3] {
            let k = ((0.5 * skin / (4.0 * dt_run)).floor()).max(1.0);
            println!(
                "  φ = 0.106, Δt = {dt_run:e} (list rebuilt every {k} steps at the wall speed): \
                 {:.1} ns per node per step",
                (dense.0 + (k - 1.0) * dense.1) / k
            );
        }
        println!("fixed φ = 0.053, the box doubled twice (5×8×5, 10×8×5, 10×8×10): linear in N");
        let mut previous = None;
        for (count, size) in [
            (3455, [5.0, 8.0, 5.0]),
            (6910, [10.0, 8.0, 5.0]),
            (13820, [10.0, 8.0, 10.0]),
        ] {
            row(count, size, overlap, &mut previous);
        }
    }
}

/// Two parallel filaments (inertial, no fluid) at gap `h`, approaching slowly, lubrication only:
/// does the relative velocity stay bounded over 400 steps of Δt?
fn lubrication_stable(params: InteractionParams, h: f64, dt: f64) -> bool {
    let d = params.diameter;
    let straight = |y: f64| {
        let x = shape_from_angle(
            17,
            1.0,
            [1.0, y, 2.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            |_| 0.0,
        );
        Filament::new(free_params(0.02), &x).expect("filament")
    };
    let rate = -1e-6; // ḣ: the gap hardly moves in 400 steps
    let mut fs = vec![straight(3.0), straight(3.0 + d + h)];
    fs[0]
        .set_velocity(&[[0.0, -0.5 * rate, 0.0]; 17], dt)
        .expect("v");
    fs[1]
        .set_velocity(&[[0.0, 0.5 * rate, 0.0]; 17], dt)
        .expect("v");
    let mut it = Interactions::new(params).expect("params");
    let mut forces = vec![[0.0; 3]; 34];
    let mut work = Workspace::default();
    for _ in 0..400 {
        it.search(&fs, dt);
        it.forces(&fs, &mut forces);
        for (k, f) in fs.iter_mut().enumerate() {
            if f.step(dt, &forces[17 * k..17 * k + 17], &mut work).is_err() {
                return false;
            }
        }
    }
    let v = |f: &Filament| (f.positions()[8][1] - f.previous_positions()[8][1]) / dt;
    let hdot = v(&fs[1]) - v(&fs[0]);
    hdot.is_finite() && hdot.abs() <= rate.abs() * 1.0001
}

fn bench_lubrication() {
    let d = 1.0 / 16.0;
    let r = 0.5 * d;
    println!("largest stable Δt with the lubrication correction (repulsion off), two parallel");
    println!("filaments of 17 nodes, L = 1, d = 1/16, r_p = 16, mass 1 per length, no fluid;");
    println!("predicted: the explicit damping of the relative velocity, Δt < 1/K_c(h)");
    for re in [0.1, 1.0, 10.0] {
        let mut p = InteractionParams::paper(d, 16.0, re, [5.0, 8.0, 5.0]);
        p.repulsion = None;
        p.walls = false;
        println!("Re = {re}");
        println!(
            "{:>10} {:>14} {:>14} {:>8}",
            "h/r", "measured Δt", "1/K_c(h)", "ratio"
        );
        for x in [0.3, 0.1, 0.03, 0.01, 0.003, 0.001] {
            let h = x * r;
            let predicted = 1.0 / p.correction_coefficient(h, 0.0, 1.0 / 16.0, r);
            // Bisection in log Δt between a stable and an unstable step.
            let (mut lo, mut hi) = (predicted * 1e-3, predicted * 1e3);
            if !lubrication_stable(p, h, lo) {
                println!("{x:>10} unstable even at {lo:.3e}");
                continue;
            }
            for _ in 0..30 {
                let mid = (lo * hi).sqrt();
                if lubrication_stable(p, h, mid) {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            println!(
                "{x:>10} {lo:>14.4e} {predicted:>14.4e} {:>8.3}",
                lo / predicted
            );
        }
    }
    // What the paper's Δt ≈ 1e-5 allows: the gap at which 1/K_c(h) = 1e-5, from the formula
    // itself (the solver caps the gap at 1e-3 r, where 1/K_c is larger than 1e-5 at every Re).
    for re in [0.1, 1.0, 10.0] {
        let p = InteractionParams::paper(d, 16.0, re, [5.0, 8.0, 5.0]);
        let k = |h: f64| {
            p.lubrication_coefficient(h, 0.0, 1.0 / 16.0, r)
                - p.lubrication_coefficient(p.activation_gap, 0.0, 1.0 / 16.0, r)
        };
        let (mut lo, mut hi) = (1e-12 * r, p.activation_gap);
        for _ in 0..200 {
            let mid = (lo * hi).sqrt();
            if 1.0 / k(mid) < 1e-5 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        println!(
            "Re = {re}: Δt = 1e-5 keeps the lubrication stable down to gaps h/r ≈ {:.2e}",
            hi / r
        );
    }
}

#[derive(clap::Parser)]
#[command(
    name = "filament-bench",
    about = "Benchmarks and measured maps of the filament solver (release build)"
)]
struct Cli {
    #[command(subcommand)]
    what: What,
}

#[derive(clap::ValueEnum, Clone, Copy)]
enum ContactCase {
    Crossing,
    Suspension,
}

#[derive(clap::Subcommand)]
enum What {
    /// 3455 filaments of 17 nodes: ms per step, 1 and 2 threads.
    Cost {
        #[arg(default_value_t = 50)]
        steps: usize,
    },
    /// Largest stable Δt against B and Δs, vs the explicit estimate, into DIR.
    Stability {
        #[arg(default_value = "validation/filament")]
        dir: PathBuf,
    },
    /// Hanging-filament period error against wall time (chart), into DIR.
    Accuracy {
        #[arg(default_value = "validation/filament")]
        dir: PathBuf,
    },
    /// Neighbour search + interaction forces at the paper's densities; with a case, only
    /// φ = 0.106, one placement.
    Contacts {
        #[arg(default_value_t = 20)]
        reps: usize,
        #[arg(value_enum)]
        case: Option<ContactCase>,
    },
    /// Largest stable Δt against the gap, lubrication on.
    Lubrication,
    /// The filament node's component on SCENE (default the paper's 3455 filaments), flexible
    /// against rigid: ms per coupling iteration (step + converge) in a shear flow sampled at
    /// the markers (u = (y − 4, 0, 0), the paper channel's), 1 and 2 threads.
    Models {
        #[arg(default_value = "scenes/paper-couette.toml")]
        scene: PathBuf,
        #[arg(default_value_t = 20)]
        steps: usize,
    },
}

fn main() {
    use clap::Parser;
    match Cli::parse().what {
        What::Cost { steps } => bench_cost(steps),
        What::Stability { dir } => bench_stability(&dir),
        What::Accuracy { dir } => bench_accuracy(&dir),
        What::Contacts { reps, case } => bench_contacts(
            reps,
            case.map(|c| match c {
                ContactCase::Crossing => Overlap::Allowed,
                ContactCase::Suspension => Overlap::Forbidden,
            }),
        ),
        What::Lubrication => bench_lubrication(),
        What::Models { scene, steps } => bench_models(&scene, steps),
    }
}

/// The whole component step of each model on a scene's filaments (markers, interactions,
/// coupling iterate and its convergence measure), one iteration a step, the flow
/// u = (y − 4, 0, 0) sampled at the markers the component placed.
fn bench_models(path: &std::path::Path, steps: usize) {
    use filament_node::component::FilamentComponent;
    use interfaces::lifecycle::{Component, Io, PortSlice, PortSliceMut};
    use interfaces::ports::{names, Marker, Vec3};
    use interfaces::scene::{Implementation, Scene};
    let text = std::fs::read_to_string(path).expect("scene");
    let scene = Scene::from_toml(&text).expect("valid scene");
    let m = scene.marker_count();
    let n = scene.filaments.as_ref().expect("filaments").nodes * scene.filament_count();
    let dt = scene.run.dt;
    println!(
        "{}: {} filaments, {n} nodes, {m} markers, {steps} timed steps (one iteration each)",
        path.display(),
        scene.filament_count()
    );
    println!(
        "{:>10} {:>8} {:>14} {:>16}",
        "model", "threads", "ms/step min", "ms/step median"
    );
    for model in [Implementation::Flexible, Implementation::Rigid] {
        for threads in [1, 2] {
            let t = pool(threads).install(|| {
                let mut c = FilamentComponent::with_model(&scene, model).expect("component");
                let mut nodes = vec![Vec3::default(); n];
                let mut markers = vec![Marker::default(); m];
                let mut forces = vec![Vec3::default(); m];
                c.enter_initialization_mode().expect("init");
                c.exit_initialization_mode(&mut Io {
                    inputs: vec![],
                    outputs: vec![
                        (names::NODES, PortSliceMut::Vec3(&mut nodes)),
                        (names::MARKERS, PortSliceMut::Marker(&mut markers)),
                    ],
                })
                .expect("initial outputs");
                let mut k = 0;
                timings(steps, &mut || {
                    let u: Vec<Vec3> = markers
                        .iter()
                        .map(|p| Vec3 {
                            v: [p.position[1] - 4.0, 0.0, 0.0],
                        })
                        .collect();
                    c.keep_step_start().expect("keep");
                    let mut io = Io {
                        inputs: vec![(names::MARKER_VELOCITIES, PortSlice::Vec3(&u))],
                        outputs: vec![
                            (names::NODES, PortSliceMut::Vec3(&mut nodes)),
                            (names::MARKER_FORCES, PortSliceMut::Vec3(&mut forces)),
                            (names::MARKERS, PortSliceMut::Marker(&mut markers)),
                        ],
                    };
                    c.do_step(k, k as f64 * dt, dt, &mut io).expect("step");
                    let io = Io {
                        inputs: vec![(names::MARKER_VELOCITIES, PortSlice::Vec3(&u))],
                        outputs: vec![],
                    };
                    c.converge(&io).expect("converge");
                    k += 1;
                })
            });
            println!(
                "{:>10} {threads:>8} {:>14.3} {:>16.3}",
                format!("{model:?}").to_lowercase(),
                t[0] * 1e3,
                t[t.len() / 2] * 1e3
            );
        }
    }
}
