//! A run's progress on stderr: one updating line (step, simulated time, steps/s, ETA) on a
//! terminal; plain lines at most every `every` seconds otherwise (a log file, a batch job);
//! nothing with `--quiet`. Writing progress never fails a run.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::{IsTerminal, Write};
use std::time::{Duration, Instant};

pub enum Progress {
    Bar {
        bar: ProgressBar,
        dt: f64,
    },
    Lines {
        started: Instant,
        last: Option<Instant>,
        every: Duration,
        steps: u64,
        start_step: u64,
        dt: f64,
    },
    Quiet,
}

impl Progress {
    /// Progress of a run of `steps` steps of `dt` from `start_step`: a bar when stderr is a
    /// terminal, else lines every `every`.
    pub fn new(quiet: bool, every: Duration, start_step: u64, steps: u64, dt: f64) -> Progress {
        if quiet {
            return Progress::Quiet;
        }
        if std::io::stderr().is_terminal() {
            let bar = ProgressBar::with_draw_target(Some(steps), ProgressDrawTarget::stderr());
            bar.set_style(
                ProgressStyle::with_template(
                    "{bar:30} step {pos}/{len}  t = {msg}  {per_sec}  ETA {eta}",
                )
                .expect("a valid template"),
            );
            bar.set_position(start_step);
            bar.reset_eta();
            return Progress::Bar { bar, dt };
        }
        Progress::Lines {
            started: Instant::now(),
            last: None,
            every,
            steps,
            start_step,
            dt,
        }
    }

    /// `done` steps are complete.
    pub fn update(&mut self, done: u64) {
        match self {
            Progress::Bar { bar, dt } => {
                bar.set_message(format!("{:.6}", done as f64 * *dt));
                bar.set_position(done);
            }
            Progress::Lines {
                started,
                last,
                every,
                steps,
                start_step,
                dt,
            } => {
                let now = Instant::now();
                if last.is_some_and(|l| now - l < *every) && done < *steps {
                    return;
                }
                *last = Some(now);
                let rate = (done - *start_step) as f64 / started.elapsed().as_secs_f64();
                let eta = (*steps - done) as f64 / rate.max(1e-9);
                let _ = writeln!(
                    std::io::stderr(),
                    "step {done}/{steps}  t = {:.6}  {rate:.1} steps/s  ETA {eta:.0} s",
                    done as f64 * *dt
                );
            }
            Progress::Quiet => {}
        }
    }

    pub fn finish(&mut self) {
        if let Progress::Bar { bar, .. } = self {
            // Leave the last state on the terminal, and the cursor on the next line.
            bar.abandon();
            let _ = writeln!(std::io::stderr());
        }
    }
}
