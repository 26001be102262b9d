//! `fluid-bench`: benchmarks and measured maps of the fluid solver (release build).
//!
//! ```text
//!   fluid-bench step [STEPS]        cost per cell per step on the paper's grid, 1 and 2 threads
//!   fluid-bench breakdown [REPS]    cost of each stage of a step, 1 thread
//!   fluid-bench ibm [MARKERS]       interpolation + spreading cost per marker, 1 thread
//!   fluid-bench accuracy DIR        speed–accuracy table (CSV, Markdown) and chart (PNG)
//!   fluid-bench stability DIR       largest stable Δt against the advective CFL, Re = 10 and 0.1
//! ```
use fluid_node::exact;
use fluid_node::ibm::kernel::WallStencil;
use fluid_node::ibm::{interpolate, spread};
use fluid_node::{Component, FluidParams, FluidSolver, Grid, Velocity, Walls};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool")
}

/// Seconds of each of `reps` calls of `f` (after one warm-up call), sorted ascending. This
/// machine is shared and noisy, so the benchmarks report the minimum (the cost without
/// interference) and the median.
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

fn min_median(t: &[f64]) -> (f64, f64) {
    (t[0], t[t.len() / 2])
}

fn paper_grid() -> Grid {
    Grid::new([80, 128, 80], [5.0, 8.0, 5.0]).expect("paper grid")
}

fn bench_step(steps: usize) {
    let grid = paper_grid();
    let cells = grid.cell_count() as f64;
    println!(
        "grid 80 x 128 x 80 (5 x 8 x 5), {} cells, {steps} timed steps per thread count",
        grid.cell_count()
    );
    println!(
        "{:>8} {:>22} {:>22}",
        "threads", "ns/cell/step (min)", "ns/cell/step (median)"
    );
    let mut base = None;
    for threads in [1, 2] {
        let t = pool(threads).install(|| {
            let walls = Walls::couette(1.0, 8.0);
            let mut s = FluidSolver::new(grid, FluidParams::new(1.0, 1e-3, walls)).unwrap();
            for _ in 0..2 {
                s.step(None);
            }
            timings(steps, &mut || {
                std::hint::black_box(s.step(None));
            })
        });
        let (min, med) = min_median(&t);
        let ratio = base
            .map(|b: f64| format!("  (min: {:.2}x the 1-thread time)", min / b))
            .unwrap_or_default();
        base.get_or_insert(min);
        println!(
            "{threads:>8} {:>22.1} {:>22.1}{ratio}",
            min * 1e9 / cells,
            med * 1e9 / cells
        );
    }
}

fn bench_breakdown(reps: usize) {
    use fluid_node::operators::{
        advection, apply_laplacian, divergence, subtract_gradient, AdvectionScratch, Neighbours,
        YStencil,
    };
    use fluid_node::spectral::{SpectralSolver, SpectralWork};
    use fluid_node::Field;
    let g = paper_grid();
    let cells = g.cell_count() as f64;
    pool(1).install(|| {
        let nb = Neighbours::new(&g);
        let mut vel = Velocity::zeros(&g);
        vel.set_from(&g, |c, x| {
            (x[0] + 2.0 * x[1] + 3.0 * x[2] + c.index() as f64).sin()
        });
        let mut out = Velocity::zeros(&g);
        let mut p = Field::centred(&g);
        println!(
            "{:<34} {:>10} {:>10}   (ns/cell, 1 thread)",
            "stage", "min", "median"
        );
        let time = |name: &str, f: &mut dyn FnMut()| {
            let (min, med) = min_median(&timings(reps, f));
            println!(
                "{name:<34} {:>10.1} {:>10.1}",
                min * 1e9 / cells,
                med * 1e9 / cells
            );
        };
        let mut scratch = AdvectionScratch::default();
        time("advection (3 components)", &mut || {
            advection(&g, &nb, &vel, &mut out, &mut scratch)
        });
        time("laplacian (1 component)", &mut || {
            apply_laplacian(
                &g,
                &nb,
                YStencil::DirichletCentre,
                &vel.u.data,
                &mut out.u.data,
                1.0,
                0.1,
            )
        });
        time("divergence", &mut || divergence(&g, &nb, &vel, &mut p));
        time("gradient (3 components)", &mut || {
            subtract_gradient(&g, &nb, &p, 1e-9, &mut out)
        });
        let solver = SpectralSolver::new(&g, YStencil::DirichletCentre, 1.0, -0.01);
        let mut work = SpectralWork::new(&g);
        let mut data = vel.u.data.clone();
        time("spectral solve (1 field)", &mut || {
            solver.solve(&mut data, &mut work)
        });
        let mut s =
            FluidSolver::new(g, FluidParams::new(1.0, 1e-3, Walls::couette(1.0, 8.0))).unwrap();
        s.set_velocity(&vel);
        time("health diagnostics", &mut || {
            std::hint::black_box(s.health());
        });
        time("fluctuations", &mut || {
            std::hint::black_box(s.fluctuations_and_inner_difference());
        });
        time("both, as a step's (two passes)", &mut || {
            std::hint::black_box(s.diagnostics());
        });
    });
}

/// Markers laid out as straight filaments of 17 nodes at spacing Δx with random positions and
/// orientations (seeded), as a suspension presents them to the fluid.
fn filament_markers(g: &Grid, count: usize) -> Vec<[f64; 3]> {
    let mut state = 0x9e3779b97f4a7c15_u64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut x = Vec::with_capacity(count);
    while x.len() < count {
        let centre = [next() * g.lx, 1.0 + next() * (g.ly - 2.0), next() * g.lz];
        let (ct, ph) = (2.0 * next() - 1.0, 2.0 * std::f64::consts::PI * next());
        let st = (1.0 - ct * ct).sqrt();
        let dir = [st * ph.cos(), ct, st * ph.sin()];
        for n in 0..17 {
            let s = (n as f64 - 8.0) * g.dx();
            x.push([
                centre[0] + s * dir[0],
                centre[1] + s * dir[1],
                centre[2] + s * dir[2],
            ]);
            if x.len() == count {
                break;
            }
        }
    }
    x
}

fn bench_ibm(count: usize) {
    let g = paper_grid();
    let x = filament_markers(&g, count);
    let w = vec![std::f64::consts::PI / 4.0 / 256.0 / 16.0; count];
    let f: Vec<[f64; 3]> = (0..count).map(|m| [(m % 7) as f64, 1.0, -0.5]).collect();
    let mut vel = Velocity::zeros(&g);
    vel.set_from(&g, |c, x| (x[0] + x[1] - x[2] + c.index() as f64).sin());
    let mut out = vec![[0.0; 3]; count];
    let mut force = Velocity::zeros(&g);
    let reps = 30;
    let per = |t: f64| t * 1e9 / count as f64;
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let counts = if cores == 1 { vec![1] } else { vec![1, cores] };
    for threads in counts {
        let (ti, ts) = pool(threads).install(|| {
            let ti = timings(reps, &mut || {
                interpolate(&g, WallStencil::Renormalised, &vel, &x, &mut out)
            });
            let ts = timings(reps, &mut || {
                spread(&g, WallStencil::Renormalised, &x, &w, &f, &mut force)
            });
            (min_median(&ti), min_median(&ts))
        });
        println!(
            "{count} markers (filaments of 17 at spacing Δx, paper grid), {threads} thread(s), \
             3 components:"
        );
        println!("{:<16} {:>12} {:>12}   (ns/marker)", "", "min", "median");
        for (name, t) in [
            ("interpolation", ti),
            ("spreading", ts),
            ("together", (ti.0 + ts.0, ti.1 + ts.1)),
        ] {
            println!("{:<16} {:>12.1} {:>12.1}", name, per(t.0), per(t.1));
        }
    }
}

struct AccuracyRow {
    case: &'static str,
    n: usize,
    steps: usize,
    dt: f64,
    error: f64,
    seconds: f64,
}

/// Relative error of the Taylor–Green energy decay rate at t = 1 (Re = 10).
fn taylor_green_run(n: usize, steps: usize) -> (f64, f64) {
    let pi = std::f64::consts::PI;
    let g = Grid::new([n, n / 2, n], [2.0 * pi, pi, 2.0 * pi]).unwrap();
    let re = 10.0;
    let mut s = FluidSolver::new(
        g,
        FluidParams::new(re, 1.0 / steps as f64, Walls::default()),
    )
    .unwrap();
    s.set_velocity(&exact::taylor_green(&g, 1e-3));
    let e0 = s.health().kinetic_energy;
    // The cost is that of the time steps (set-up and planning excluded).
    let t0 = Instant::now();
    for _ in 0..steps {
        s.step(None);
    }
    let seconds = t0.elapsed().as_secs_f64();
    let rate = -(s.health().kinetic_energy / e0).ln() / 2.0;
    ((rate * re / 3.0 - 1.0).abs(), seconds)
}

/// RMS velocity error of the manufactured solution at t = 0.1.
fn manufactured_run(n: usize, steps: usize) -> (f64, f64) {
    let tend = 0.1;
    let g = Grid::new([n, n, n], [1.0, 1.0, 1.0]).unwrap();
    let dt = tend / steps as f64;
    let mut s = FluidSolver::new(g, FluidParams::new(exact::RE, dt, Walls::default())).unwrap();
    s.set_velocity(&exact::velocity(&g, 0.0));
    s.set_pressure(&exact::pressure(&g, -0.5 * dt));
    let mut f = Velocity::zeros(&g);
    // The cost is that of the time steps; evaluating the manufactured forcing is not counted.
    let mut seconds = 0.0;
    for _ in 0..steps {
        exact::fill_source(&g, s.time() + 0.5 * dt, &mut f);
        let t0 = Instant::now();
        s.step(Some(&f));
        seconds += t0.elapsed().as_secs_f64();
    }
    let want = exact::velocity(&g, tend);
    let (mut sum, mut count) = (0.0, 0usize);
    for c in Component::ALL {
        for j in c.unknown_planes(&g) {
            let r = j * g.plane()..(j + 1) * g.plane();
            for (a, b) in s.velocity().component(c).data[r.clone()]
                .iter()
                .zip(&want.component(c).data[r])
            {
                sum += (a - b) * (a - b);
                count += 1;
            }
        }
    }
    ((sum / count as f64).sqrt(), seconds)
}

fn bench_accuracy(dir: &Path) {
    std::fs::create_dir_all(dir).expect("output folder");
    let mut rows = Vec::new();
    pool(1).install(|| {
        for n in [16, 24, 32, 48] {
            for mult in [1, 2, 4] {
                let steps = n * mult / 2;
                let (error, seconds) = taylor_green_run(n, steps);
                rows.push(AccuracyRow {
                    case: "taylor-green",
                    n,
                    steps,
                    dt: 1.0 / steps as f64,
                    error,
                    seconds,
                });
            }
        }
        for n in [12, 16, 24, 32, 48] {
            for mult in [1, 2, 4] {
                let steps = n * mult / 4;
                let (error, seconds) = manufactured_run(n, steps);
                rows.push(AccuracyRow {
                    case: "manufactured",
                    n,
                    steps,
                    dt: 0.1 / steps as f64,
                    error,
                    seconds,
                });
            }
        }
    });
    let mut csv = String::from("case,n,steps,dt,error,wall_seconds\n");
    let mut md = String::from(
        "| case | N | steps | Δt | error | wall time (s) |\n|---|---|---|---|---|---|\n",
    );
    for r in &rows {
        let _ = writeln!(
            csv,
            "{},{},{},{:e},{:e},{:e}",
            r.case, r.n, r.steps, r.dt, r.error, r.seconds
        );
        let _ = writeln!(
            md,
            "| {} | {} | {} | {:.3e} | {:.3e} | {:.2e} |",
            r.case, r.n, r.steps, r.dt, r.error, r.seconds
        );
    }
    std::fs::write(dir.join("speed_accuracy.csv"), csv).expect("write csv");
    std::fs::write(dir.join("speed_accuracy.md"), &md).expect("write md");
    print!("{md}");
    plot_accuracy(&rows, &dir.join("speed_accuracy.png")).expect("chart");
    println!("wrote {}", dir.display());
}

fn plot_accuracy(rows: &[AccuracyRow], path: &PathBuf) -> Result<(), Box<dyn std::error::Error>> {
    use plotters::prelude::*;
    let root = BitMapBackend::new(path, (1200, 520)).into_drawing_area();
    root.fill(&WHITE)?;
    let panels = root.split_evenly((1, 2));
    for (panel, (case, title)) in panels.iter().zip([
        (
            "taylor-green",
            "Taylor–Green decay rate, relative error (Re = 10, t = 1)",
        ),
        (
            "manufactured",
            "Manufactured solution, RMS velocity error (Re = 10, t = 0.1)",
        ),
    ]) {
        let sel: Vec<&AccuracyRow> = rows.iter().filter(|r| r.case == case).collect();
        let (tmin, tmax) = sel.iter().fold((f64::MAX, 0.0_f64), |(a, b), r| {
            (a.min(r.seconds), b.max(r.seconds))
        });
        let (emin, emax) = sel.iter().fold((f64::MAX, 0.0_f64), |(a, b), r| {
            (a.min(r.error), b.max(r.error))
        });
        let mut chart = ChartBuilder::on(panel)
            .caption(title, ("sans-serif", 16))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(
                (tmin * 0.7..tmax * 1.5).log_scale(),
                (emin * 0.7..emax * 1.5).log_scale(),
            )?;
        chart
            .configure_mesh()
            .x_desc("wall time of the time steps (s), 1 thread")
            .y_desc("error")
            .x_label_formatter(&|v| format!("{v:.0e}"))
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .draw()?;
        let mut ns: Vec<usize> = sel.iter().map(|r| r.n).collect();
        ns.dedup();
        for (idx, n) in ns.iter().enumerate() {
            let color = Palette99::pick(idx).to_rgba();
            let pts: Vec<(f64, f64)> = sel
                .iter()
                .filter(|r| r.n == *n)
                .map(|r| (r.seconds, r.error))
                .collect();
            chart
                .draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))?
                .label(format!("N = {n} (3 time steps)"))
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
    }
    root.present()?;
    Ok(())
}

/// Perturbed plane Couette flow at (Re, Δt): does the perturbation stay bounded?
/// Box 1 × 2 × 1 at Δx = 1/16 (the paper's resolution), walls at ∓1 (shear 1).
fn couette_stable(re: f64, dt: f64) -> (bool, f64) {
    let g = Grid::new([16, 32, 16], [1.0, 2.0, 1.0]).unwrap();
    let walls = Walls::couette(1.0, 2.0);
    let mut s = FluidSolver::new(g, FluidParams::new(re, dt, walls)).unwrap();
    let mut u = Velocity::zeros(&g);
    u.set_from(&g, |c, x| {
        let base = if c == Component::U { x[1] - 1.0 } else { 0.0 };
        let bump = (std::f64::consts::PI * x[1] / 2.0).sin();
        let mut h =
            (c.index() as f64 + 1.0) * 12.9898 + x[0] * 78.233 + x[1] * 37.719 + x[2] * 4.581;
        h = (h.sin() * 43758.5453).fract();
        base + 0.05 * bump * (h - 0.5)
    });
    s.set_velocity(&u);
    // Stable: finite, and Σ_i max|u_i| stays below twice the wall speed (the exact solution keeps
    // |u| ≤ 1 + O(perturbation); a growing mode breaks that long before it overflows).
    let steps = STABILITY_STEPS;
    let speed_bound = 2.0;
    let mut cfl = 0.0;
    for _ in 0..steps {
        let h = s.step(None);
        cfl = h.cfl;
        if !h.is_finite() || h.cfl * g.dx() / dt > speed_bound {
            return (false, cfl);
        }
    }
    (true, cfl)
}

/// Amplification factors of AB2 (advection) + CN (diffusion) for one Fourier mode of the
/// linearised equation u_t + U u_x = ν ∇²u with central differences, max over the mode's roots:
/// (1 + Δt d/2) g² - (1 - Δt d/2 + 3/2 i Δt a) g + 1/2 i Δt a = 0, a = -U sin θ/Δx,
/// d = ν (4 sin²(θ/2)/Δx² + λ_w): λ_w is the damping of the slowest wall-normal mode (0 for a
/// periodic box).
fn ab2cn_max_growth(u: f64, nu: f64, h: f64, dt: f64, wall: f64) -> f64 {
    use rustfft::num_complex::Complex64;
    let mut worst = 0.0_f64;
    for m in 1..512 {
        let th = std::f64::consts::PI * m as f64 / 512.0;
        let a = -u * th.sin() / h;
        let d = nu * (4.0 * (th / 2.0).sin().powi(2) / h / h + wall);
        let qa = Complex64::new(1.0 + 0.5 * dt * d, 0.0);
        let qb = -Complex64::new(1.0 - 0.5 * dt * d, 1.5 * dt * a);
        let qc = Complex64::new(0.0, 0.5 * dt * a);
        let disc = (qb * qb - 4.0 * qa * qc).sqrt();
        for r in [(-qb + disc) / (2.0 * qa), (-qb - disc) / (2.0 * qa)] {
            worst = worst.max(r.norm());
        }
    }
    worst
}

/// Steps of one stability run: long enough that a mode growing by 0.2% per step is caught
/// (×40 from the 5% perturbation to the bound of twice the wall speed).
const STABILITY_STEPS: usize = 2000;

/// Largest Δt with max|g| ≤ 1 + 1e-12 (the strict von Neumann limit), or infinity. AB2's growth
/// on the imaginary axis is O((aΔt)⁴) per step, so without viscosity the limit is zero; the
/// viscous damping sets it.
fn predicted_limit(u: f64, nu: f64, h: f64, wall: f64) -> f64 {
    let stable = |dt: f64| ab2cn_max_growth(u, nu, h, dt, wall) <= 1.0 + 1e-12;
    let (mut lo, mut hi) = (1e-6_f64, 1e4_f64);
    if stable(hi) {
        return f64::INFINITY;
    }
    for _ in 0..200 {
        let mid = (lo * hi).sqrt();
        if stable(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

fn bench_stability(dir: &Path) {
    std::fs::create_dir_all(dir).expect("output folder");
    let h = 1.0 / 16.0;
    let umax = 1.0;
    // Slowest wall-normal mode of the Dirichlet Laplacian across Ly = 2 at Δy = Δx.
    let ly = 2.0;
    let wall = 4.0 / (h * h) * (std::f64::consts::PI * h / (2.0 * ly)).sin().powi(2);
    let mut md = String::from(
        "| Re | measured largest stable Δt (U Δt/Δx) | CFL Δt Σ_i max abs(u_i)/Δx there | von Neumann, uniform U, periodic box: Δt (U Δt/Δx) | von Neumann with the slowest wall-normal damping: Δt (U Δt/Δx) | explicit-diffusion limit Re Δx²/6 |\n|---|---|---|---|---|---|\n",
    );
    let show = |dt: f64| {
        if dt.is_finite() {
            format!("{dt:.4} ({:.2})", umax * dt / h)
        } else {
            "none: stable at any Δt".to_string()
        }
    };
    for re in [10.0, 0.1] {
        let top = 1000.0_f64;
        let (mut lo, mut hi) = (1e-3_f64, top);
        let mut cfl_lo = 0.0;
        for _ in 0..14 {
            let mid = (lo * hi).sqrt();
            let (ok, cfl) = couette_stable(re, mid);
            if ok {
                lo = mid;
                cfl_lo = cfl;
            } else {
                hi = mid;
            }
        }
        let measured = if lo > 0.99 * top {
            format!(
                "> {top} (> {:.0}): stable at the top of the search",
                umax * top / h
            )
        } else {
            show(lo)
        };
        let line = format!(
            "| {re} | {measured} | {cfl_lo:.2} | {} | {} | {:.2e} |\n",
            show(predicted_limit(umax, 1.0 / re, h, 0.0)),
            show(predicted_limit(umax, 1.0 / re, h, wall)),
            re * h * h / 6.0
        );
        print!("{line}");
        md.push_str(&line);
    }
    std::fs::write(dir.join("stability.md"), md).expect("write");
    println!("wrote {}", dir.join("stability.md").display());
}

#[derive(clap::Parser)]
#[command(
    name = "fluid-bench",
    about = "Benchmarks and measured maps of the fluid solver (release build)"
)]
struct Cli {
    #[command(subcommand)]
    what: What,
}

#[derive(clap::Subcommand)]
enum What {
    /// Cost per cell per step on the paper's grid, 1 and 2 threads.
    Step {
        #[arg(default_value_t = 20)]
        steps: usize,
    },
    /// Cost of each stage of a step, 1 thread.
    Breakdown {
        #[arg(default_value_t = 10)]
        reps: usize,
    },
    /// Interpolation + spreading cost per marker, 1 thread.
    Ibm {
        #[arg(default_value_t = 60_000)]
        markers: usize,
    },
    /// Speed–accuracy table (CSV, Markdown) and chart (PNG) into DIR.
    Accuracy {
        #[arg(default_value = "validation/fluid")]
        dir: PathBuf,
    },
    /// Largest stable Δt against the advective CFL, Re = 10 and 0.1, into DIR.
    Stability {
        #[arg(default_value = "validation/fluid")]
        dir: PathBuf,
    },
}

fn main() {
    use clap::Parser;
    match Cli::parse().what {
        What::Step { steps } => bench_step(steps),
        What::Breakdown { reps } => bench_breakdown(reps),
        What::Ibm { markers } => bench_ibm(markers),
        What::Accuracy { dir } => bench_accuracy(&dir),
        What::Stability { dir } => bench_stability(&dir),
    }
}
