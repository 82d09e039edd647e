//! Progress: an indicatif bar when stderr is a terminal, plain `tracing` lines every
//! few seconds when it is not (logs, CI).

use std::io::IsTerminal;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};
use mpscast_pipeline::Progress;

pub fn init_logging() {
    let filter = tracing_subscriber::EnvFilter::try_from_env("MPSCAST_LOG")
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        // colour codes only for a terminal, not for a log file or a pipe
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_target(false)
        .try_init();
}

pub struct Reporter {
    bar: Option<ProgressBar>,
    last_log: Instant,
    start_time: f64,
}

const PERMILLE: u64 = 1000;

impl Reporter {
    pub fn new(end: f64, step: u64, time: f64) -> Self {
        let bar = std::io::stderr().is_terminal().then(|| {
            let b = ProgressBar::new(PERMILLE);
            b.set_style(
                ProgressStyle::with_template("{bar:30} t = {msg} ETA {eta}")
                    .unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            b.set_position(((time / end) * PERMILLE as f64) as u64);
            b.set_message(format!("{time:.4} s, step {step}"));
            b
        });
        Reporter {
            bar,
            last_log: Instant::now(),
            start_time: time,
        }
    }

    pub fn update(&mut self, p: &Progress) {
        if let Some(b) = &self.bar {
            b.set_position(((p.time / p.end) * PERMILLE as f64).min(PERMILLE as f64) as u64);
            b.set_message(format!(
                "{:.4} / {} s, step {}, dt {:.3e} s",
                p.time, p.end, p.step, p.dt
            ));
        } else if self.last_log.elapsed() > Duration::from_secs(5) {
            self.last_log = Instant::now();
            let done = (p.time - self.start_time) / (p.end - self.start_time);
            let eta = if done > 0.0 {
                p.wall_seconds * (1.0 - done) / done
            } else {
                f64::NAN
            };
            tracing::info!(
                "t = {:.5} / {} s, step {}, dt = {:.3e} s, wall {:.1} s, ETA {:.0} s",
                p.time,
                p.end,
                p.step,
                p.dt,
                p.wall_seconds,
                eta
            );
        }
    }

    pub fn finish(&mut self) {
        if let Some(b) = self.bar.take() {
            b.finish_and_clear();
        }
    }
}
