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
    /// Progress and wall seconds when this session began (a resume starts part way).
    start: Option<(f64, f64)>,
}

const PERMILLE: u64 = 1000;

/// How far the run is, 0 to 1: simulated time over `time.end`, or with
/// `time.until_solid` the metal's solid fraction when that is further (such a run
/// ends when all is solid, often long before `time.end`).
pub fn done(p: &Progress) -> f64 {
    let by_time = (p.time / p.end).clamp(0.0, 1.0);
    match p.solid_fraction {
        Some(fs) => by_time.max(fs.clamp(0.0, 1.0)),
        None => by_time,
    }
}

/// Seconds of wall time left at the average rate of this session so far (steadier
/// than a rate over the last few steps, which swings with the step's cost).
pub fn eta(start: (f64, f64), done: f64, wall: f64) -> Option<f64> {
    let (d0, w0) = start;
    let (dd, dw) = (done - d0, wall - w0);
    (dd > 1e-6 && dw > 0.0).then(|| dw * (1.0 - done) / dd)
}

fn fmt_eta(s: Option<f64>) -> String {
    match s {
        Some(s) if s < 120.0 => format!("{s:.0} s"),
        Some(s) if s < 7200.0 => format!("{:.0} min", s / 60.0),
        Some(s) => format!("{:.1} h", s / 3600.0),
        None => "…".into(),
    }
}

impl Reporter {
    pub fn new(end: f64, step: u64, time: f64) -> Self {
        let bar = std::io::stderr().is_terminal().then(|| {
            let b = ProgressBar::new(PERMILLE);
            b.set_style(
                ProgressStyle::with_template("{bar:30} {msg}")
                    .unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            b.set_position(((time / end) * PERMILLE as f64) as u64);
            b.set_message(format!("t = {time:.4} s, step {step}"));
            b
        });
        Reporter {
            bar,
            last_log: Instant::now(),
            start: None,
        }
    }

    pub fn update(&mut self, p: &Progress) {
        let d = done(p);
        let start = *self.start.get_or_insert((d, p.wall_seconds));
        let eta = eta(start, d, p.wall_seconds);
        let solid = p
            .solid_fraction
            .map(|f| format!(", {:.0} % solid", 100.0 * f))
            .unwrap_or_default();
        if let Some(b) = &self.bar {
            b.set_position((d * PERMILLE as f64).min(PERMILLE as f64) as u64);
            b.set_message(format!(
                "t = {:.4} / {} s{solid}, step {}, dt {:.3e} s, ETA {}",
                p.time,
                p.end,
                p.step,
                p.dt,
                fmt_eta(eta)
            ));
        } else if self.last_log.elapsed() > Duration::from_secs(5) {
            self.last_log = Instant::now();
            tracing::info!(
                "t = {:.5} / {} s{solid}, step {}, dt = {:.3e} s, wall {:.1} s, ETA {}",
                p.time,
                p.end,
                p.step,
                p.dt,
                p.wall_seconds,
                fmt_eta(eta)
            );
        }
    }

    pub fn finish(&mut self) {
        if let Some(b) = self.bar.take() {
            b.finish_and_clear();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(time: f64, fs: Option<f64>, wall: f64) -> Progress {
        Progress {
            step: 0,
            time,
            end: 100.0,
            dt: 0.1,
            wall_seconds: wall,
            solid_fraction: fs,
        }
    }

    #[test]
    fn a_run_until_solid_counts_its_solid_fraction() {
        assert_eq!(done(&at(30.0, None, 0.0)), 0.3);
        // all solid at t = 30 of 100 s: done
        assert_eq!(done(&at(30.0, Some(1.0), 0.0)), 1.0);
        assert_eq!(done(&at(30.0, Some(0.5), 0.0)), 0.5);
        // a quarter done in 10 s at the session's rate: 30 s left
        assert_eq!(eta((0.0, 0.0), 0.25, 10.0), Some(30.0));
        // a resumed session counts from where it began
        assert_eq!(eta((0.5, 100.0), 0.75, 110.0), Some(10.0));
        assert_eq!(eta((0.5, 100.0), 0.5, 100.0), None);
    }
}
