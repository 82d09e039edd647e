//! `mpscast report`: the shrinkage report of a result (design §7), as text or JSON.

use std::fmt::Write;
use std::path::Path;
use std::process::ExitCode;

use anyhow::{Context, Result};
use mpscast_post::report::{analyse, Report, ReportOptions};
use mpscast_post::result::ResultFile;

pub fn report(result: &Path, json: bool, voxel: f64) -> Result<ExitCode> {
    let file = ResultFile::open(result)?;
    let opt = ReportOptions {
        voxel,
        ..Default::default()
    };
    let r = analyse(&file, &opt).with_context(|| format!("cannot analyse {}", result.display()))?;
    if json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        print!("{}", text(&r));
    }
    Ok(ExitCode::SUCCESS)
}

fn mm(x: f64) -> String {
    format!("{:.2} mm", x * 1e3)
}

/// The human-readable report.
pub fn text(r: &Report) -> String {
    let (vu, vs) = if r.dimension == 2 {
        ("mm² (per unit depth, 2-D section)", 1e6)
    } else {
        ("cm³", 1e6)
    };
    let v = |x: f64| format!("{:.3} {vu}", x * vs);
    let short = if r.dimension == 2 { "mm²" } else { "cm³" };
    let vshort = |x: f64| format!("{:.3} {short}", x * vs);
    let mut s = String::new();
    let _ = writeln!(s, "shrinkage report of {} at t = {:.2} s", r.result, r.time);
    let _ = writeln!(
        s,
        "  metal particles: {} ({} still liquid)",
        r.metal_particles, r.liquid_particles
    );
    let _ = writeln!(s, "  top of the metal: {}", mm(r.top_height));
    let _ = writeln!(
        s,
        "  fill level of the metal's liquid volume: {} (voids count up to the higher of the two)",
        mm(r.fill_level)
    );
    let _ = writeln!(
        s,
        "  pipe (open to the top): {}, depth {}",
        v(r.pipe.volume),
        mm(r.pipe.depth)
    );
    let _ = writeln!(s, "  internal cavities: {}", r.internal_cavities.len());
    for (k, c) in r.internal_cavities.iter().enumerate() {
        let at: Vec<String> = c.centroid.iter().map(|x| mm(*x)).collect();
        let _ = write!(
            s,
            "    {}: {} at ({}), from {} to {}",
            k + 1,
            v(c.volume),
            at.join(", "),
            mm(c.bottom),
            mm(c.top)
        );
        match &c.bridge {
            Some(b) => {
                let _ = writeln!(
                    s,
                    "; bridge above it {} thick ({} to {}), then {}",
                    mm(b.thickness),
                    mm(b.bottom),
                    mm(b.top),
                    b.above
                );
            }
            None => {
                let _ = writeln!(s, "; no metal above it");
            }
        }
    }
    let iso = &r.isolated_liquid;
    let share = |x: f64| {
        if r.balance.expected_deficit > 0.0 {
            format!(
                " ({:.1} % of the deficit)",
                100.0 * x / r.balance.expected_deficit
            )
        } else {
            String::new()
        }
    };
    let _ = writeln!(
        s,
        "  isolated liquid (cut off from every free surface until it froze; its shrinkage stays inside, as a cavity or as gaps between particles): {} pocket{}, shrinkage {}{}",
        iso.pockets.len(),
        if iso.pockets.len() == 1 { "" } else { "s" },
        v(iso.shrinkage),
        share(iso.shrinkage)
    );
    if let Some(c) = iso.captured {
        let _ = writeln!(
            s,
            "    as internal cavities where it was: {} ({:.0} % of its shrinkage; the rest stays as gaps between particles)",
            v(iso.cavity_volume),
            100.0 * c
        );
    }
    const LISTED: usize = 5;
    for (k, p) in iso.pockets.iter().take(LISTED).enumerate() {
        let at: Vec<String> = p.centroid.iter().map(|x| mm(*x)).collect();
        let _ = write!(
            s,
            "    {}: cut off at t = {:.2} s, {} particles ({}), shrinkage {}{}, centroid ({}), from {} to {}",
            k + 1,
            p.cut_off_at,
            p.particles,
            vshort(p.liquid_volume),
            vshort(p.shrinkage),
            share(p.shrinkage),
            at.join(", "),
            mm(p.bottom),
            mm(p.top)
        );
        if let Some(c) = p.captured {
            let _ = write!(s, ", {:.0} % of it in a cavity there", 100.0 * c);
        }
        match &p.bridge {
            Some(b) => {
                let _ = writeln!(
                    s,
                    "; solid above it {} thick ({} to {}), then {}",
                    mm(b.thickness),
                    mm(b.bottom),
                    mm(b.top),
                    b.above
                );
            }
            None => {
                let _ = writeln!(s, "; no solid above it");
            }
        }
    }
    if iso.pockets.len() > LISTED {
        let rest = iso.pockets[LISTED..]
            .iter()
            .fold(0.0, |a, p| a + p.shrinkage);
        let _ = writeln!(
            s,
            "    and {} smaller, shrinkage {} together",
            iso.pockets.len() - LISTED,
            vshort(rest)
        );
    }
    match r.freezing_time {
        Some(t) => {
            let _ = writeln!(s, "  freezing time: {t:.1} s");
        }
        None => {
            let _ = writeln!(s, "  freezing time: not frozen yet");
        }
    }
    if let Some(p) = &r.last_to_freeze {
        let at: Vec<String> = p.iter().map(|x| mm(*x)).collect();
        let _ = writeln!(s, "  last to freeze at ({})", at.join(", "));
    }
    let n = &r.niyama;
    if let (Some(min), Some(p10), Some(p50), Some(p90)) = (n.min, n.p10, n.p50, n.p90) {
        let _ = writeln!(
            s,
            "  Niyama (K s)^½/mm over {} particles: min {:.3}, 10 % {:.3}, median {:.3}, 90 % {:.3}",
            n.particles,
            min * 1e-3,
            p10 * 1e-3,
            p50 * 1e-3,
            p90 * 1e-3
        );
    }
    let b = &r.balance;
    let _ = writeln!(
        s,
        "  balance: voids {} against the deficit (1 − ρl/ρs) × V {}{}",
        v(b.cavity_volume),
        v(b.expected_deficit),
        b.relative_error
            .map(|e| format!(" ({:+.1} %)", 100.0 * e))
            .unwrap_or_default()
    );
    let _ = writeln!(
        s,
        "    (dispersed voids {}, deficit carried by the particles {})",
        v(b.dispersed_volume),
        v(b.particle_deficit)
    );
    s
}
