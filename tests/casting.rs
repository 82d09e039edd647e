//! Pouring, air coupling, the shrinkage report and pictures: each test
//! states the number it checks and its tolerance.

mod common;

use mpscast_post::render::colour;

use std::path::Path;

use common::{bin, run_ok};
use mpscast_pipeline::config::load_str;
use mpscast_pipeline::{Kind, RunSetup};

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

/// Writes the case `text` as `dir/name`, runs it into `dir/r` and returns that folder.
fn run_case(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
    let case = write(dir, name, text);
    let out = dir.join("r");
    run_ok(&["run", &case, "--out", out.to_str().unwrap()]);
    out
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap()
}

const INFLOW_3D: &str = r#"
name: inflow volume, 3-D disk
dimension: 3
r0: 0.004
materials:
  aluminium: {density: {liquid: 2500, solid: 2700}, conductivity: 100, specific_heat: 1100, latent_heat: 397000, solidus: 933.47, liquidus: 933.47}
regions:
  - {material: aluminium, kind: solid, temperature: 300, shape: {box: {min: [0.1, 0.1, 0.0], max: [0.104, 0.104, 0.004]}}}
domain: {min: [-1, -1, -100], max: [1, 1, 1]}
gravity: [0, 0, 0]
time: {end: 0.5, dt_max: 0.001}
stages:
  - fill_inflow: {material: aluminium, centre: [0, 0, 0.2], normal: [0, 0, -1], patch: {disk: {area: 96.0e-6}}, velocity: 0.2, temperature: 973.15, end: 0.5}
  - ballistic_motion: {}
output: {every: 0.1}
"#;

/// Emitted volume = area × v × time within 1 %, for the article's
/// inlet (96 mm², 0.2 m/s, r0 = 4 mm: 6 lattice points), and the result file has
/// room for every emitted particle from the start.
#[test]
fn inflow_volume_and_capacity() {
    let tmp = tempfile::tempdir().unwrap();
    let out = run_case(tmp.path(), "inflow.yaml", INFLOW_3D);
    let s = summary(&out);
    let f = &s["stages"]["fill_inflow"];
    let emitted = f["volume_emitted"].as_f64().unwrap();
    let want = 96.0e-6 * 0.2 * 0.5;
    let err = emitted / want - 1.0;
    println!(
        "emitted {emitted:.4e} m³ vs {want:.4e} m³: {:+.3} %",
        100.0 * err
    );
    assert_eq!(f["patch_points"], 6);
    assert!(
        err.abs() < 0.01,
        "emitted volume off by {:.2} %",
        100.0 * err
    );
    let n = f["particles_emitted"].as_u64().unwrap();
    assert_eq!(
        s["capacity"].as_u64().unwrap(),
        1 + n,
        "capacity = initial + emitted"
    );
    assert_eq!(s["particles"]["liquid"].as_u64().unwrap(), n);
}

/// The 2-D inlet of the Al sections: 3.06 mm at 0.2 m/s over 5 s is 3.06e-3 m²/m.
#[test]
fn inflow_volume_2d_segment() {
    let tmp = tempfile::tempdir().unwrap();
    let text = INFLOW_3D
        .replace("dimension: 3", "dimension: 2")
        .replace("r0: 0.004", "r0: 0.002")
        .replace(
            "[0.1, 0.1, 0.0], max: [0.104, 0.104, 0.004]",
            "[0.1, 0.0], max: [0.102, 0.002]",
        )
        .replace(
            "{min: [-1, -1, -100], max: [1, 1, 1]}",
            "{min: [-1, -100], max: [1, 1]}",
        )
        .replace("gravity: [0, 0, 0]", "gravity: [0, 0]")
        .replace(
            "centre: [0, 0, 0.2], normal: [0, 0, -1], patch: {disk: {area: 96.0e-6}}",
            "centre: [0, 0.2], normal: [0, -1], patch: {disk: {area: 0.00306}}",
        )
        .replace("end: 0.5}", "end: 5.0}")
        .replace("time: {end: 0.5,", "time: {end: 5.0,");
    let out = run_case(tmp.path(), "inflow2.yaml", &text);
    let s = summary(&out);
    let emitted = s["stages"]["fill_inflow"]["volume_emitted"]
        .as_f64()
        .unwrap();
    let want = 0.00306 * 0.2 * 5.0;
    let err = emitted / want - 1.0;
    println!(
        "emitted {emitted:.4e} m²/m vs {want:.4e}: {:+.3} %",
        100.0 * err
    );
    assert!(err.abs() < 0.01);
}

const AIR_BOX: &str = r#"
name: air follows the surface
dimension: 2
r0: 0.001
materials:
  tin: {density: {liquid: 6957, solid: 7157}, conductivity: 30, specific_heat: 250, latent_heat: 59200, solidus: 505.08, liquidus: 505.08}
  sand: {density: 1600, conductivity: 0.52, specific_heat: 1170}
  air: {density: 1.161, conductivity: 0.0263, specific_heat: 1007}
regions:
  - {material: sand, kind: mold, temperature: 298, shape: {box_shell: {min: [0, 0], max: [0.01, 0.02], thickness: 0.003, open_top: true}}}
  - {material: tin, kind: liquid, temperature: 520, shape: {box: {min: [0, 0], max: [0.01, 0.01]}}}
  - {material: air, kind: air, temperature: 298, shape: {box: {min: [0, 0.01], max: [0.01, 0.02]}}}
domain: {min: [-0.004, -0.004], max: [0.014, 0.021]}
time: {end: 1, dt_max: 0.01}
stages:
  - air_coupling: {material: air, temperature: 298, region: {min: [0, 0], max: [0.01, 0.02]}}
output: {every: 1}
"#;

/// The metal surface sinks by 2 r0 and a sealed hole opens inside the metal: the air
/// fills every vacated site above the surface (10 × 12 sites of the 10 mm wide
/// column) and none of the sealed hole's 3 × 3 sites.
#[test]
fn air_follows_the_surface_and_stays_out_of_sealed_voids() {
    let case = load_str(AIR_BOX, "air.yaml", &[]).unwrap();
    let (setup, mut table) = RunSetup::prepare(case, &mpscast_stages::registry()).unwrap();
    let d = 2;
    let keep: Vec<bool> = (0..table.len())
        .map(|i| {
            let p = table.pos(i);
            let sunk = table.kind[i] == Kind::Liquid && p[1] > 0.008;
            let hole = table.kind[i] == Kind::Liquid
                && (0.0035..0.0065).contains(&p[0])
                && (0.0025..0.0055).contains(&p[1]);
            !(sunk || hole)
        })
        .collect();
    table.retain(&keep);
    let mut state = setup.initial_state(table);
    let mut scratch = setup.stages[0].new_scratch();
    for step in 1..=30 {
        let ctx = setup.context(step, 0.0, 0.01);
        setup.stages[0]
            .apply(
                &mut state.table,
                &mut state.stage_states[0],
                &mut scratch,
                &ctx,
            )
            .unwrap();
    }
    let t = &state.table;
    let air: Vec<&[f64]> = (0..t.len())
        .filter(|&i| t.kind[i] == Kind::Air)
        .map(|i| &t.position[i * d..(i + 1) * d])
        .collect();
    let in_hole = air
        .iter()
        .filter(|p| (0.003..0.007).contains(&p[0]) && (0.002..0.006).contains(&p[1]))
        .count();
    let above = air.iter().filter(|p| p[1] > 0.008).count();
    println!(
        "air: {} particles, {above} above the sunk surface, {in_hole} in the sealed hole",
        air.len()
    );
    assert_eq!(in_hole, 0, "air got into a sealed void");
    assert_eq!(above, 120, "every open site above the surface holds air");
    assert_eq!(air.len(), 120);
}

const VOIDS: &str = r#"
name: known voids for the report
dimension: 2
r0: 0.001
materials:
  tin: {density: {liquid: 6957, solid: 7157}, conductivity: 30, specific_heat: 250, latent_heat: 59200, solidus: 505.08, liquidus: 505.08}
  sand: {density: 1600, conductivity: 0.52, specific_heat: 1170}
regions:
  - {material: sand, kind: mold, temperature: 298, shape: {box_shell: {min: [0, 0], max: [0.02, 0.02], thickness: 0.003, open_top: true}}}
  # metal 20 × 20 mm with a notch 4 × 4 mm open at the top and a hole 8 × 4 mm inside
  - {material: tin, kind: solid, temperature: 400, shape: {box: {min: [0, 0], max: [0.02, 0.006]}}}
  - {material: tin, kind: solid, temperature: 400, shape: {box: {min: [0, 0.006], max: [0.006, 0.010]}}}
  - {material: tin, kind: solid, temperature: 400, shape: {box: {min: [0.014, 0.006], max: [0.02, 0.010]}}}
  - {material: tin, kind: solid, temperature: 400, shape: {box: {min: [0, 0.010], max: [0.02, 0.016]}}}
  - {material: tin, kind: solid, temperature: 400, shape: {box: {min: [0, 0.016], max: [0.008, 0.020]}}}
  - {material: tin, kind: solid, temperature: 400, shape: {box: {min: [0.012, 0.016], max: [0.02, 0.020]}}}
time: {end: 0.01, dt_max: 0.01}
stages:
  - thermal_step: {}
output: {every: 1}
"#;

fn voids_result(dir: &Path) -> std::path::PathBuf {
    run_case(dir, "voids.yaml", VOIDS).join("result.nc")
}

/// The known-voids case (its mold, materials, time and stages) with `metal` (YAML
/// region lines) in place of its six blocks of metal.
fn voids_case_with(metal: &str) -> String {
    let head = &VOIDS[..VOIDS.find("  # metal 20").unwrap()];
    let tail = &VOIDS[VOIDS.find("time:").unwrap()..];
    format!("{head}{metal}{tail}")
}

/// The report finds a pipe of 16 mm² and 4 mm depth and one internal cavity of
/// 32 mm² centred at (10, 8) mm under a 6 mm bridge, each within 15 % (areas) or
/// 0.5 mm (lengths): the metaball surface rounds the corners of the voids.
#[test]
fn report_measures_known_voids() {
    let tmp = tempfile::tempdir().unwrap();
    let nc = voids_result(tmp.path());
    let out = run_ok(&["report", nc.to_str().unwrap(), "--json"]);
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    println!("{}", serde_json::to_string_pretty(&r).unwrap());
    let pipe = r["pipe"]["volume"].as_f64().unwrap();
    assert!((pipe / 16e-6 - 1.0).abs() < 0.15, "pipe {pipe}");
    let depth = r["pipe"]["depth"].as_f64().unwrap();
    assert!((depth - 0.004).abs() < 5e-4, "pipe depth {depth}");
    let cav = r["internal_cavities"].as_array().unwrap();
    assert_eq!(cav.len(), 1);
    let v = cav[0]["volume"].as_f64().unwrap();
    assert!((v / 32e-6 - 1.0).abs() < 0.15, "cavity {v}");
    let c = &cav[0]["centroid"];
    assert!((c[0].as_f64().unwrap() - 0.010).abs() < 5e-4);
    assert!((c[1].as_f64().unwrap() - 0.008).abs() < 5e-4);
    let b = &cav[0]["bridge"];
    assert!(
        (b["thickness"].as_f64().unwrap() - 0.006).abs() < 5e-4,
        "bridge {b}"
    );
    assert_eq!(b["above"], "pipe");
    assert!((r["top_height"].as_f64().unwrap() - 0.020).abs() < 1e-9);
    // fill level: the solid's liquid volume 352 mm² × 7157/6957 over the 20 mm width,
    // 18.106 mm (below the top here, so it changes nothing), to 1 µm
    let fill = r["fill_level"].as_f64().unwrap();
    assert!((fill - 0.018106).abs() < 1e-6, "fill level {fill}");
    // the balance: 352 particles of 1 mm², solid from the start, whose liquid
    // volume Σ m/ρ_l = 352 mm² × 7157/6957 loses the deficit (1 − 6957/7157) of it,
    // 352 × 200/6957 mm²; the voids are the pipe and the cavity; nothing froze in the
    // run, so there is no freezing time and no Niyama value (to 1e-12)
    let close = |a: f64, b: f64| (a / b - 1.0).abs() < 1e-12;
    let bal = &r["balance"];
    assert_eq!(r["metal_particles"], 352);
    assert!(
        close(bal["metal_volume"].as_f64().unwrap(), 352e-6),
        "{bal}"
    );
    let deficit = bal["expected_deficit"].as_f64().unwrap();
    assert!(close(deficit, 352e-6 * 200.0 / 6957.0), "{bal}");
    let voids = bal["cavity_volume"].as_f64().unwrap();
    assert!(close(voids, pipe + v), "{bal}: pipe {pipe} + cavity {v}");
    let rel = bal["relative_error"].as_f64().unwrap();
    assert!(close(rel, (voids - deficit) / deficit), "{bal}");
    assert!(r["freezing_time"].is_null(), "{}", r["freezing_time"]);
    assert_eq!(r["niyama"]["particles"], 0);
    assert!(r["niyama"]["min"].is_null());
}

/// A casting whose top sank all over, flat (solid Sn 20 × 16 mm in a 20 mm wide
/// mold): its liquid volume, 320 × 7157/6957 = 329.2 mm², would stand 16.46 mm high,
/// so the 0.46 mm layer above the metal is outer shrinkage. The report counts it as
/// the pipe, 9.2 mm², and the balance closes: voids = the deficit
/// (1 − 6957/7157) × 329.2 mm² = 9.2 mm² within 10 % (the metaball rounds the
/// corners where the metal meets the mold).
#[test]
fn report_counts_a_top_that_sank_all_over_as_pipe() {
    let tmp = tempfile::tempdir().unwrap();
    // the known-voids case with one flat block of metal in place of its six
    let text = voids_case_with(
        "  - {material: tin, kind: solid, temperature: 400, shape: {box: {min: [0, 0], max: [0.02, 0.016]}}}\n",
    );
    let out = run_case(tmp.path(), "sunk.yaml", &text);
    let rep = run_ok(&["report", out.join("result.nc").to_str().unwrap(), "--json"]);
    let r: serde_json::Value = serde_json::from_slice(&rep.stdout).unwrap();
    let fill = r["fill_level"].as_f64().unwrap();
    let pipe = r["pipe"]["volume"].as_f64().unwrap();
    let b = &r["balance"];
    let err = b["relative_error"].as_f64().unwrap();
    println!(
        "top {:.3} mm, fill level {:.3} mm, pipe {:.3} mm², deficit {:.3} mm² ({:+.1} %)",
        1e3 * r["top_height"].as_f64().unwrap(),
        1e3 * fill,
        1e6 * pipe,
        1e6 * b["expected_deficit"].as_f64().unwrap(),
        100.0 * err
    );
    assert!(
        (fill - 0.016 * 7157.0 / 6957.0).abs() < 2e-4,
        "fill level {fill}"
    );
    assert!((pipe / 9.2e-6 - 1.0).abs() < 0.1, "pipe {pipe}");
    assert!(err.abs() < 0.1, "balance {err}");
}

/// A core of melt 8 × 6 mm (48 particles) shut in by solid tin, with a lid 4 mm thick,
/// and a puddle 4 × 2 mm of melt on the lid, open to the air; three frames, t = 0,
/// 0.01, 0.02 s.
fn pocket_result(dir: &Path) -> std::path::PathBuf {
    let metal = r#"  - {material: tin, kind: solid, temperature: 504, shape: {box: {min: [0, 0], max: [0.02, 0.006]}}}
  - {material: tin, kind: solid, temperature: 504, shape: {box: {min: [0, 0.006], max: [0.006, 0.012]}}}
  - {material: tin, kind: solid, temperature: 504, shape: {box: {min: [0.014, 0.006], max: [0.02, 0.012]}}}
  - {material: tin, kind: solid, temperature: 504, shape: {box: {min: [0, 0.012], max: [0.02, 0.016]}}}
  - {material: tin, kind: liquid, temperature: 506, shape: {box: {min: [0.006, 0.006], max: [0.014, 0.012]}}}
  - {material: tin, kind: liquid, temperature: 506, shape: {box: {min: [0, 0.016], max: [0.004, 0.018]}}}
"#;
    let text = voids_case_with(metal)
        .replace("end: 0.01,", "end: 0.02,")
        .replace("every: 1}", "every: 0.01}");
    run_case(dir, "pocket.yaml", &text).join("result.nc")
}

/// Isolated liquid, on the case of `pocket_result`: the report finds one pocket, cut
/// off from the first frame, of the core's 48 particles, whose shrinkage is the core's
/// (1 − 6957/7157) × 48 mm² = 1.3413 mm² to round-off, centred at (10, 9) mm from 6 to
/// 12 mm high, under a solid bridge 4 mm thick (within a voxel, 0.25 mm) with the
/// open void above; the open puddle is not in it.
#[test]
fn report_finds_the_liquid_shut_in_under_a_bridge() {
    let tmp = tempfile::tempdir().unwrap();
    let nc = pocket_result(tmp.path());
    let rep = run_ok(&["report", nc.to_str().unwrap(), "--json"]);
    let r: serde_json::Value = serde_json::from_slice(&rep.stdout).unwrap();
    let iso = &r["isolated_liquid"];
    println!("{}", serde_json::to_string_pretty(iso).unwrap());
    assert_eq!(iso["frames"].as_u64().unwrap(), 3);
    let pockets = iso["pockets"].as_array().unwrap();
    assert_eq!(pockets.len(), 1);
    let p = &pockets[0];
    assert_eq!(p["particles"].as_u64().unwrap(), 48);
    assert_eq!(p["cut_off_at"].as_f64().unwrap(), 0.0);
    let expected = 48.0e-6 * (1.0 - 6957.0 / 7157.0);
    let shrinkage = p["shrinkage"].as_f64().unwrap();
    assert!(
        (shrinkage / expected - 1.0).abs() < 1e-9,
        "shrinkage {shrinkage}"
    );
    assert_eq!(iso["shrinkage"].as_f64().unwrap(), shrinkage);
    let c = &p["centroid"];
    assert!((c[0].as_f64().unwrap() - 0.010).abs() < 1e-9);
    assert!((c[1].as_f64().unwrap() - 0.009).abs() < 1e-9);
    assert!((p["top"].as_f64().unwrap() - 0.012).abs() < 1e-9);
    assert!((p["bottom"].as_f64().unwrap() - 0.006).abs() < 1e-9);
    let b = &p["bridge"];
    assert!(
        (b["thickness"].as_f64().unwrap() - 0.004).abs() <= 0.25e-3 + 1e-12,
        "bridge {b}"
    );
    assert_eq!(b["above"], "pipe");
    // no cavity in the core's former extent: none of its shrinkage is a cavity yet
    assert_eq!(p["cavity_volume"].as_f64().unwrap(), 0.0);
    assert_eq!(p["captured"].as_f64().unwrap(), 0.0);
    assert_eq!(iso["captured"].as_f64().unwrap(), 0.0);
}

/// A core of melt 30 × 30 mm (900 particles, r0 = 1 mm) at 510 K sealed in a 5 mm
/// shell of solid tin, in sand held at 298 K: it freezes inward from the shell
/// (also run over ranks by tests/ranks.rs).
const SEALED_CORE: &str = include_str!("fixtures/sealed_core.yaml");

/// Issue 20, item 1, on the sealed core of `SEALED_CORE`: its 900 particles are one
/// pocket from the first frame, with the shrinkage (1 − 6957/7157) × 900 mm²
/// (to 1e-9), and at least 80 % of it must end as internal cavities in its former
/// extent, not as gaps between the particles (what it gives now, and why: docs/notes.md,
/// 2026-12-24 and 2026-12-25).
#[test]
#[ignore = "not met: the sealed pocket stops at 11.6 s (a particle leaves the domain), and where it runs most of its shrinkage ends as gaps between particles, not as a cavity (the cavity issue)"]
fn a_sealed_core_leaves_its_shrinkage_in_a_cavity() {
    let tmp = tempfile::tempdir().unwrap();
    let out = run_case(tmp.path(), "core.yaml", SEALED_CORE);
    let rep = run_ok(&["report", out.join("result.nc").to_str().unwrap(), "--json"]);
    let r: serde_json::Value = serde_json::from_slice(&rep.stdout).unwrap();
    let iso = &r["isolated_liquid"];
    let p = &iso["pockets"][0];
    println!("{}", serde_json::to_string_pretty(iso).unwrap());
    assert_eq!(p["particles"].as_u64().unwrap(), 900);
    let expected = 900.0e-6 * (1.0 - 6957.0 / 7157.0);
    let shrinkage = p["shrinkage"].as_f64().unwrap();
    assert!((shrinkage / expected - 1.0).abs() < 1e-9, "{shrinkage}");
    let captured = iso["captured"].as_f64().unwrap();
    assert!(
        captured >= 0.8,
        "{:.0} % of the shrinkage in a cavity",
        100.0 * captured
    );
}

/// Renders one 260 × 230 panel of `nc` at time `t` with the extra `args`, checks the
/// PNG decodes at that size, and returns its pixels by world point: the known-voids
/// world (and the pocket case's), x in [-3, 23] mm, y in [-3, 20] mm (every particle
/// ± r0/2), at 0.1 mm a pixel.
fn render_panel(
    nc: &Path,
    png_path: &Path,
    t: &str,
    args: &[&str],
) -> impl Fn(f64, f64) -> [u8; 3] {
    let mut cmd = vec![
        "render",
        nc.to_str().unwrap(),
        "-o",
        png_path.to_str().unwrap(),
        "--time",
        t,
        "--size",
        "260x230",
    ];
    cmd.extend_from_slice(args);
    run_ok(&cmd);
    let dec = png::Decoder::new(std::fs::File::open(png_path).unwrap());
    let mut reader = dec.read_info().unwrap();
    let panels = reader
        .info()
        .uncompressed_latin1_text
        .iter()
        .find(|c| c.keyword == "Panels")
        .expect("the figure says where its panels are")
        .text
        .clone();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let width = info.width as usize;
    // "frame=K px=x,y,w,h world=x0,z0,x1,z1": the one panel
    let field = |key: &str| -> Vec<f64> {
        let v = panels.split(' ').find_map(|p| p.strip_prefix(key)).unwrap();
        v.split(',').map(|x| x.parse().unwrap()).collect()
    };
    let px = field("px=");
    let w = field("world=");
    assert_eq!((px[2], px[3]), (260.0, 230.0), "{panels}");
    move |x: f64, y: f64| {
        let i = (px[0] + (x - w[0]) / (w[2] - w[0]) * px[2]) as usize;
        let j = (px[1] + (w[3] - y) / (w[3] - w[1]) * px[3]) as usize;
        let k = 3 * (j * width + i);
        [buf[k], buf[k + 1], buf[k + 2]]
    }
}

/// The PNG decodes, has the requested size, shows solid metal (blue) where the
/// particles are, white in the hole, grey in the mold; the mesh file is a PLY.
#[test]
fn render_shows_the_metal_where_the_particles_are() {
    let tmp = tempfile::tempdir().unwrap();
    let nc = voids_result(tmp.path());
    let ply = tmp.path().join("s.ply");
    let px = render_panel(
        &nc,
        &tmp.path().join("s.png"),
        "0",
        &["--mesh", ply.to_str().unwrap()],
    );
    let metal = px(0.003, 0.003);
    assert_eq!(
        metal,
        colour::solid_fraction(1.0),
        "metal pixel {metal:?} is not the solid colour"
    );
    assert_eq!(px(0.010, 0.008), [255, 255, 255], "the hole is not empty");
    assert_eq!(px(-0.0015, 0.010), [150, 150, 150], "the mold is not grey");
    // in a temperature view the mold has the scale's colours: at t = 0 it is the
    // coldest (the scale's low end, 298 K) and the metal the hottest (400 K)
    let tpx = render_panel(
        &nc,
        &tmp.path().join("t.png"),
        "0",
        &["--field", "temperature", "--no-mesh"],
    );
    let near =
        |c: [u8; 3], want: [u8; 3]| (0..3).all(|k| (c[k] as i32 - want[k] as i32).abs() <= 3);
    let mold = tpx(-0.0015, 0.010);
    assert!(
        near(mold, colour::temperature(0.0)),
        "mold {mold:?} is not the scale's cold end"
    );
    let hot = tpx(0.003, 0.003);
    assert!(
        near(hot, colour::temperature(1.0)),
        "metal {hot:?} is not the scale's hot end"
    );
    let mesh = std::fs::read_to_string(&ply).unwrap();
    assert!(mesh.starts_with("ply\nformat ascii 1.0"));
    assert!(mesh.contains("element face "));
}

/// `--field feeding` on the case of `pocket_result`: the shut-in core is magenta
/// (liquid cut off from every free surface), the puddle on the lid red (liquid open to
/// the air), the lid blue (solid).
#[test]
fn render_feeding_shows_the_liquid_shut_in() {
    let tmp = tempfile::tempdir().unwrap();
    let nc = pocket_result(tmp.path());
    let px = render_panel(
        &nc,
        &tmp.path().join("f.png"),
        "0.02",
        &["--field", "feeding", "--no-mesh"],
    );
    assert_eq!(
        px(0.010, 0.009),
        [200, 40, 200],
        "the core is not shown cut off"
    );
    let puddle = px(0.002, 0.017);
    assert_eq!(
        puddle,
        colour::solid_fraction(0.0),
        "the puddle {puddle:?} is not shown as open liquid"
    );
    let lid = px(0.010, 0.014);
    assert_eq!(
        lid,
        colour::solid_fraction(1.0),
        "the lid {lid:?} is not solid blue"
    );
}

/// A bad --size is refused with the argument named.
#[test]
fn render_refuses_a_bad_size() {
    let tmp = tempfile::tempdir().unwrap();
    let nc = voids_result(tmp.path());
    let out = bin()
        .args(["render", nc.to_str().unwrap(), "--size", "12"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--size `12`"));
}

/// Runs configs/`case` into a temporary folder: the folder, the run's summary and
/// `mpscast report --json` of its result.
fn case_and_report(case: &str) -> (tempfile::TempDir, serde_json::Value, serde_json::Value) {
    case_and_report_with(case, &[])
}

/// [`case_and_report`] with `--set` overrides.
fn case_and_report_with(
    case: &str,
    set: &[&str],
) -> (tempfile::TempDir, serde_json::Value, serde_json::Value) {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("r");
    let case = common::repo().join("configs").join(case);
    let mut args = vec![
        "run".to_string(),
        case.display().to_string(),
        "--out".into(),
        out.display().to_string(),
    ];
    for kv in set {
        args.extend(["--set".to_string(), kv.to_string()]);
    }
    run_ok(&args.iter().map(String::as_str).collect::<Vec<_>>());
    let rep = run_ok(&["report", out.join("result.nc").to_str().unwrap(), "--json"]);
    let s = summary(&out);
    (tmp, s, serde_json::from_slice(&rep.stdout).unwrap())
}

/// Runs configs/sn_bridging_2d.yaml; its summary and `mpscast report --json`.
fn sn_section_and_report() -> (serde_json::Value, serde_json::Value) {
    let (_tmp, s, r) = case_and_report("sn_bridging_2d.yaml");
    (s, r)
}

/// The Sn section with its sand at 4 mm (`regions[0].r0`; the sand within reach of the
/// metal and the air stays at 2 mm, 963 particles against 1 239): the report works on
/// the mixed sizes (its voxel is the case's r0/4, the metal's spacing), and its voids
/// and freezing time stay within 2 % (of the deficit, of the time) of the section's at
/// one spacing.
#[test]
fn sn_section_with_coarse_sand_reports_as_at_one_spacing() {
    let (_a, s1, r1) = case_and_report("sn_bridging_2d.yaml");
    let (_b, s4, r4) = case_and_report_with("sn_bridging_2d.yaml", &["regions[0].r0=0.004"]);
    let voids = |r: &serde_json::Value| r["balance"]["cavity_volume"].as_f64().unwrap();
    let deficit = r1["balance"]["expected_deficit"].as_f64().unwrap();
    let time = |s: &serde_json::Value| s["simulated_time"].as_f64().unwrap();
    println!(
        "voids {:.4e} m² at one spacing, {:.4e} with 4 mm sand (deficit {deficit:.4e}); solid at {:.2} and {:.2} s; {} and {} particles",
        voids(&r1),
        voids(&r4),
        time(&s1),
        time(&s4),
        s1["particles_total"],
        s4["particles_total"]
    );
    assert!(s4["particles_total"].as_u64() < s1["particles_total"].as_u64());
    assert!(
        (voids(&r4) - voids(&r1)).abs() <= 0.02 * deficit,
        "voids {} against {} at one spacing",
        voids(&r4),
        voids(&r1)
    );
    assert!((time(&s4) / time(&s1) - 1.0).abs() <= 0.02);
}

/// The free surface's heat-transfer coefficient of every case, which decides when its
/// top can freeze over: a flat top of the case's melt 40 mm wide (as the castings'
/// tops), 20 mm deep, at its pour temperature, under the case's held air, with the
/// case's r0, kernel, materials and interfaces, one thermal step: h = P_air / (A ΔT).
/// Reference: casting_facts.md §5, natural convection + radiation at ε = 0.1:
/// 16 + 1.6 = 17.6 W/m²K for Sn at 505 K, 18 + 6.7 = 24.7 W/m²K for Al at 933 K.
/// Tolerance 5 % (the sources' ranges, 15–20 and 20–40 W/m²K, are wider). Before the
/// 3-D pours' effective air conductivity their top lost 12.2 W/m²K and this failed.
///
/// Also the summary's `surface_coefficient`, the lattice sum for an endless face
/// (`thermal::surface`), against the flux: the edges of a top of width W lose h∞ − E/W,
/// so tops 40 and 80 mm wide give h∞ = 2 h(80) − h(40), within 1 %.
#[test]
fn every_case_top_loses_its_free_surface_coefficient() {
    let cases = [
        ("sn_bridging_2d", "tin", 535.08, 17.6),
        ("sn_bridging_3d", "tin", 535.08, 17.6),
        ("sn_bridging_2d_fine", "tin", 535.08, 17.6),
        ("sn_bridging_3d_fine", "tin", 535.08, 17.6),
        ("al_pour_fast_2d", "aluminium", 973.15, 24.7),
        ("al_pour_slow_2d", "aluminium", 973.15, 24.7),
        ("al_pour_fast_3d", "aluminium", 973.15, 24.7),
        ("al_pour_slow_3d", "aluminium", 973.15, 24.7),
    ];
    let air_t = 298.15;
    for (case, metal, t, want) in cases {
        let three = case.contains("_3d");
        // h of a top of half-width a, and the lattice sum the run reports
        let probe = |a: f64| -> (f64, f64) {
            let b = |lo: f64, hi: f64| {
                if three {
                    format!("{{min: [-{a}, -{a}, {lo}], max: [{a}, {a}, {hi}]}}")
                } else {
                    format!("{{min: [-{a}, {lo}], max: [{a}, {hi}]}}")
                }
            };
            let regions = format!(
                "regions=[{{name: melt, material: {metal}, kind: liquid, temperature: {t}, shape: {{box: {}}}}}, \
                 {{name: air, material: air, kind: air, temperature: {air_t}, shape: {{box: {}}}}}]",
                b(0.0, 0.02),
                b(0.02, 0.04)
            );
            let w = a + 0.01;
            let domain = if three {
                format!("domain={{min: [-{w}, -{w}, -0.01], max: [{w}, {w}, 0.05]}}")
            } else {
                format!("domain={{min: [-{w}, -0.01], max: [{w}, 0.05]}}")
            };
            let area = if three { 4.0 * a * a } else { 2.0 * a };
            let tmp = tempfile::tempdir().unwrap();
            let out = tmp.path().join("r");
            let cfg = common::repo().join("configs").join(format!("{case}.yaml"));
            run_ok(&[
                "run",
                cfg.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
                "--set",
                &regions,
                "--set",
                &domain,
                "--set",
                "stages=[{thermal_step: {held: [air]}}]",
                "--set",
                "time.end=0.001",
                "--set",
                "time.until_solid=false",
                "--set",
                "output={every: 0.001}",
            ]);
            let s = summary(&out);
            assert_eq!(s["steps"], 1, "{case}: one step");
            let th = &s["stages"]["thermal_step"];
            let p = th["held_power"]["air"].as_f64().unwrap();
            let lattice = th["surface_coefficient"]["air"][metal].as_f64().unwrap();
            (p / (area * (t - air_t)), lattice)
        };
        let (h40, lattice) = probe(0.02);
        let (h80, _) = probe(0.04);
        let endless = 2.0 * h80 - h40;
        println!(
            "{case}: h = {h40:.2} W/m²K on a 40 mm top (reference {want}), {h80:.2} on 80 mm; \
             endless {endless:.3}, lattice sum {lattice:.3}"
        );
        assert!(
            (h40 / want - 1.0).abs() < 0.05,
            "{case}: the top loses {h40:.2} W/m²K, not {want} within 5 %"
        );
        assert!(
            (lattice / endless - 1.0).abs() < 0.01,
            "{case}: the lattice sum {lattice:.3} W/m²K is off the endless face's {endless:.3}"
        );
    }
}

/// The 2-D Sn section (configs/sn_bridging_2d.yaml, 306 metal particles, ≈ 1 min):
/// every particle freezes, a pipe opens at the top (deeper than r0/2 and holding at
/// least half the deficit), and the voids add up to the volume deficit
/// (1 − 6957/7157) × V within 15 %.
#[test]
fn sn_bridging_2d_pipe_and_balance() {
    let (s, r) = sn_section_and_report();
    assert_eq!(s["status"], "solidified");
    let b = &r["balance"];
    let err = b["relative_error"].as_f64().unwrap();
    println!(
        "pipe {:.3e} m², depth {:.2e} m, cavities {}, voids {:.3e} vs deficit {:.3e} ({:+.1} %), freezing time {}",
        r["pipe"]["volume"].as_f64().unwrap(),
        r["pipe"]["depth"].as_f64().unwrap(),
        r["internal_cavities"].as_array().unwrap().len(),
        b["cavity_volume"].as_f64().unwrap(),
        b["expected_deficit"].as_f64().unwrap(),
        100.0 * err,
        r["freezing_time"]
    );
    let pipe = r["pipe"]["volume"].as_f64().unwrap();
    let deficit = b["expected_deficit"].as_f64().unwrap();
    assert!(
        r["pipe"]["depth"].as_f64().unwrap() > 0.001,
        "no pipe deeper than r0/2"
    );
    assert!(
        pipe > 0.5 * deficit,
        "the pipe holds less than half the deficit"
    );
    assert!(
        err.abs() < 0.15,
        "voids off the deficit by {:.1} %",
        100.0 * err
    );
}

/// The five settings of issue 20's item 2 on the Sn section: the case itself, half and
/// twice its Δt (0.04 s), half and twice its creep step (`creep_displacement` 0.0015).
const SECTION_SETTINGS: [&str; 5] = [
    "time.dt_max=0.04",
    "time.dt_max=0.02",
    "time.dt_max=0.08",
    "stages[0].flow_step.creep_displacement=0.00075",
    "stages[0].flow_step.creep_displacement=0.003",
];

/// Issue 20, item 2, on the Sn section: at the case's Δt and creep step, at half and
/// twice each, the voids stay within 10 % of the deficit and within 5 points of each
/// other. The section holds its creep step (`creep_displacement`) and shifts its
/// liquid (`shifting`): with κ held instead a longer Δt made the melt leave the
/// domain, and without the shifting the five spread over 8 points (docs/notes.md,
/// 2026-12-24 (evening)).
#[test]
fn sn_section_voids_hold_at_half_and_twice_the_step_and_dt() {
    let mut errs = Vec::new();
    for set in SECTION_SETTINGS {
        let (_tmp, s, r) = case_and_report_with("sn_bridging_2d.yaml", &[set]);
        assert_eq!(s["status"], "solidified", "{set}");
        let err = r["balance"]["relative_error"].as_f64().unwrap();
        println!("{set}: voids {:+.1} % of the deficit", 100.0 * err);
        assert!(err.abs() < 0.10, "{set}: voids {:+.1} %", 100.0 * err);
        errs.push(err);
    }
    let spread = errs.iter().cloned().fold(f64::MIN, f64::max)
        - errs.iter().cloned().fold(f64::MAX, f64::min);
    assert!(
        spread <= 0.05,
        "the voids spread over {:.1} points",
        100.0 * spread
    );
}

/// Issue 20, item 2's still melt: the Sn section's melt, without heat or shrinkage,
/// 100 s of the case's flow and air at each of the five settings. A melt whose
/// particle arrangement compacted or dilated would show voids under its fill level
/// (with the creep step at 0.05 r0 it showed 1.4 % of Σ m/ρ); the report's voids stay
/// within 0.5 % of the melt's Σ m/ρ.
#[test]
fn the_sn_section_still_melt_keeps_its_volume_for_100_s() {
    // the case's own chain without its heat and shrinkage
    let case = std::fs::read_to_string(common::repo().join("configs/sn_bridging_2d.yaml")).unwrap();
    let tree: serde_json::Value = serde_saphyr::from_str(&case).unwrap();
    let kept: Vec<&serde_json::Value> = tree["stages"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|st| st.get("flow_step").is_some() || st.get("air_coupling").is_some())
        .collect();
    assert_eq!(kept.len(), 2, "the section's chain has a flow step and air");
    let stages = format!("stages={}", serde_json::to_string(&kept).unwrap());
    for set in SECTION_SETTINGS {
        let (_tmp, s, r) = case_and_report_with(
            "sn_bridging_2d.yaml",
            &[
                &stages,
                set,
                "time.end=100",
                "time.until_solid=false",
                "output.every=10",
            ],
        );
        assert_eq!(s["status"], "finished", "{set}");
        let b = &r["balance"];
        let voids = b["cavity_volume"].as_f64().unwrap() + b["dispersed_volume"].as_f64().unwrap();
        let volume = b["metal_volume"].as_f64().unwrap();
        println!(
            "{set}: still melt at 100 s: voids {:.3} % of Σ m/ρ, top {:.3} mm, fill level {:.3} mm",
            100.0 * voids / volume,
            1e3 * r["top_height"].as_f64().unwrap(),
            1e3 * r["fill_level"].as_f64().unwrap()
        );
        assert_eq!(r["liquid_particles"], r["metal_particles"], "{set}");
        assert!(
            voids <= 0.005 * volume,
            "{set}: voids {voids:e} m² of {volume:e}"
        );
    }
}

/// What the article shows for Sn and this code does not reproduce at the case's r0 =
/// 2 mm: a solid bridge under the pipe with an internal cavity below it. The section's
/// last liquid is shut in only 10 s before the end (7 particles under a 1.5 mm bridge,
/// 1.1 % of the deficit by the isolated-liquid analysis): a 2 mm top particle needs
/// ≈ 256 s of the air's cooling to freeze. At r0 = 0.5 mm the section does show a crust
/// with three cavities under it (README, "The article's castings"), but that run takes
/// 25 min, too long for a test.
#[test]
#[ignore = "not met: the Sn section forms a pipe but no internal cavity (the cavity issue)"]
fn sn_bridging_2d_bridge_and_internal_cavity() {
    let (_, r) = sn_section_and_report();
    let cav = r["internal_cavities"].as_array().unwrap();
    assert!(!cav.is_empty(), "no internal cavity");
    assert_eq!(cav[0]["bridge"]["above"], "pipe");
}

/// A block of alloy 4 × 3 particles (r0 = 1 mm) at 505 K, half solid (solidus 495 K,
/// liquidus 515 K, the lever rule), with air above it and sand below; every
/// material held at its temperature.
const SKIN: &str = r#"
name: a skin at the free surface
dimension: 2
r0: 0.001
materials:
  alloy: {density: {liquid: 6957, solid: 7157}, conductivity: 30, specific_heat: 250, latent_heat: 59200, solidus: 495, liquidus: 515}
  sand: {density: 1600, conductivity: 0.52, specific_heat: 1170}
  air: {density: 1.161, conductivity: 0.0263, specific_heat: 1007}
regions:
  - {material: sand, kind: mold, temperature: 300, shape: {box: {min: [0, -0.003], max: [0.004, 0]}}}
  - {material: alloy, kind: liquid, temperature: 505, shape: {box: {min: [0, 0], max: [0.004, 0.003]}}}
  - {material: air, kind: air, temperature: 300, shape: {box: {min: [0, 0.003], max: [0.004, 0.005]}}}
time: {end: 1, dt_max: 0.001}
output: {every: 1}
stages:
  # every material held: no heat moves, so the step's only change is the freezing
  - thermal_step: {held: [alloy, sand, air]}
  - shrinkage_update: SHRINKAGE
"#;

/// The skin rule (`shrinkage_update.skin`): one step on the half-solid block of
/// `SKIN`. The top row's centres are 1 r0 from the air's, the middle row's 2 r0. With
/// a skin threshold at or under the block's solid fraction (0.5) and the default reach
/// (1.5 r0) the top row becomes solid and the rows under it stay liquid; a reach of
/// 2.1 r0 takes the middle row too, 0.9 r0 none; above 0.5, or without a skin,
/// nothing freezes. Freezing changes neither mass nor enthalpy (to the bit).
#[test]
fn a_skin_threshold_freezes_the_half_solid_particles_next_to_air_only() {
    let frozen = |shrinkage: &str| {
        let text = SKIN.replace("SHRINKAGE", shrinkage);
        let case = load_str(&text, "skin.yaml", &[]).unwrap();
        let (setup, table) = RunSetup::prepare(case, &mpscast_stages::registry()).unwrap();
        let before = (table.mass.clone(), table.enthalpy.clone());
        let s0 = setup.initial_state(table);
        let mut s1 = setup.initial_state(mpscast_pipeline::ParticleTable::new(2));
        setup.step(&s0, &mut s1, &mut setup.workspace()).unwrap();
        let t = &s1.table;
        assert_eq!((t.mass.clone(), t.enthalpy.clone()), before);
        let mut rows: Vec<f64> = (0..t.len())
            .filter(|&i| t.kind[i] == Kind::Solid)
            .map(|i| {
                assert!((t.solid_fraction[i] - 0.5).abs() < 1e-9);
                t.position[2 * i + 1]
            })
            .collect();
        rows.sort_by(f64::total_cmp);
        rows.dedup();
        let solid = (0..t.len()).filter(|&i| t.kind[i] == Kind::Solid).count();
        (solid, rows)
    };
    assert_eq!(frozen("{skin: {threshold: 0.4}}"), (4, vec![0.0025]));
    assert_eq!(frozen("{skin: {threshold: 0.5}}"), (4, vec![0.0025]));
    assert_eq!(frozen("{skin: {threshold: 0.4, reach: 2.1}}").0, 8);
    assert_eq!(frozen("{skin: {threshold: 0.4, reach: 0.9}}").0, 0);
    assert_eq!(frozen("{skin: {threshold: 0.6}}").0, 0);
    assert_eq!(frozen("{}").0, 0);
}

/// Two blocks of solid tin (the sealed core's, TIN), 6 × 4 particles at 400 K under
/// 6 × 4 at 500 K, with an empty row between them (r0 = 1 mm); nothing held, no air.
const GAP: &str = r#"
name: two blocks of tin across an empty row
dimension: 2
r0: 0.001
kernel: {weight: mps, re_pnd: 2.1, re_laplacian: 2.1}
materials:
TIN
regions:
  - {material: tin, kind: solid, temperature: 400, shape: {box: {min: [0, 0], max: [0.006, 0.004]}}}
  - {material: tin, kind: solid, temperature: 500, shape: {box: {min: [0, 0.005], max: [0.006, 0.009]}}}
time: {end: 1, dt_max: 0.01}
output: {every: 1}
stages:
  - thermal_step: {insulating_gaps: GAPS}
"#;

/// `thermal_step.insulating_gaps` over 100 steps of `GAP`: the kernel (2.1 r0) reaches
/// across the empty row, so without it heat flows from the upper block to the lower
/// one; with it, no pair across the row conducts (their midpoints lie in the empty
/// row, √2 r0 from the nearest other particle), and the lower block's enthalpy stays
/// the same to the bit. Σ m h is conserved to 1e-12 either way (the pairs are cut from
/// both ends).
#[test]
fn an_open_gap_in_the_metal_does_not_conduct_when_gaps_insulate() {
    let tin = SEALED_CORE
        .lines()
        .find(|l| l.trim_start().starts_with("tin:"))
        .unwrap();
    let gap = GAP.replace("TIN", tin);
    let run = |gaps: bool| {
        let text = gap.replace("GAPS", &gaps.to_string());
        let case = load_str(&text, "gap.yaml", &[]).unwrap();
        let (setup, table) = RunSetup::prepare(case, &mpscast_stages::registry()).unwrap();
        let energy = |t: &mpscast_pipeline::ParticleTable, lower: bool| -> f64 {
            (0..t.len())
                .filter(|&i| !lower || t.position[2 * i + 1] < 0.004)
                .map(|i| t.mass[i] * t.enthalpy[i])
                .sum()
        };
        let (e0, low0) = (energy(&table, false), energy(&table, true));
        let mut s = setup.initial_state(table);
        let mut next = setup.initial_state(mpscast_pipeline::ParticleTable::new(2));
        let mut ws = setup.workspace();
        for _ in 0..100 {
            setup.step(&s, &mut next, &mut ws).unwrap();
            std::mem::swap(&mut s, &mut next);
        }
        let t = &s.table;
        ((energy(t, false) - e0) / e0, energy(t, true), low0)
    };
    let (balance, low, low0) = run(true);
    println!("gaps insulate: energy balance {balance:.2e}, lower block {low} J/m from {low0}");
    assert!(balance.abs() < 1e-12, "energy balance {balance}");
    assert_eq!(low, low0, "heat crossed the empty row");
    let (balance, low, low0) = run(false);
    println!("gaps conduct: energy balance {balance:.2e}, lower block {low} J/m from {low0}");
    assert!(balance.abs() < 1e-12, "energy balance {balance}");
    assert!(
        low > low0 * (1.0 + 1e-6),
        "no heat crossed the empty row without the rule"
    );
    // a pair of a longer kernel can have metal at its midpoint and cross the gap; a
    // shorter kernel's lists miss what fills a midpoint (the test would not be
    // symmetric)
    let text = gap.replace("GAPS", "true");
    for c in ["3.1", "1.2"] {
        let other = format!("kernel.re_laplacian={c}");
        let other = mpscast_pipeline::config::parse_override(&other).unwrap();
        let err = load_str(&text, "gap.yaml", &[other])
            .and_then(|c| RunSetup::prepare(c, &mpscast_stages::registry()).map(|_| ()))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("insulating_gaps") && err.contains("re_laplacian"),
            "{c}: {err}"
        );
    }
}

/// The first step of a pour keeps the Courant condition on the inlet speed, though
/// no poured particle is in the table yet to show it: with dt_max = 0.05 s,
/// C = 0.2, r0 = 4 mm and v = 0.2 m/s, the run takes dt_max steps to the pour's
/// start at 0.1 s and C r0 / v = 4 ms steps from there (a 50 ms step with the first
/// layer in would move it 2.5 r0 at once: 16 steps in all).
#[test]
fn inflow_keeps_the_courant_condition_from_the_first_step() {
    let tmp = tempfile::tempdir().unwrap();
    let text = INFLOW_3D
        .replace(
            "time: {end: 0.5, dt_max: 0.001}",
            "time: {end: 0.2, dt_max: 0.05}",
        )
        .replace(
            "temperature: 973.15, end: 0.5}",
            "temperature: 973.15, start: 0.1, end: 0.5}",
        );
    let out = run_case(tmp.path(), "courant.yaml", &text);
    let s = summary(&out);
    let (max, steps) = (
        s["dt"]["max"].as_f64().unwrap(),
        s["steps"].as_u64().unwrap(),
    );
    println!("dt max {max:.4e} s, {steps} steps");
    assert!((max - 0.05).abs() < 1e-15, "dt max {max}");
    // two steps to t = 0.1 s, then 25 of 4 ms (and a last one of round-off, maybe)
    assert!((27..=28).contains(&steps), "{steps} steps");
    assert!(
        s["stages"]["fill_inflow"]["particles_emitted"]
            .as_u64()
            .unwrap()
            > 0
    );
}

/// A point of the inlet waits while metal sits on it (within 0.8 r0): with a solid
/// block over half of the article's 6-point inlet, exactly half the particles are
/// emitted and the rest wait, so nothing is placed on top of another particle.
#[test]
fn inflow_waits_where_metal_sits_on_the_inlet() {
    let tmp = tempfile::tempdir().unwrap();
    let text = INFLOW_3D.replace(
        "shape: {box: {min: [0.1, 0.1, 0.0], max: [0.104, 0.104, 0.004]}}}",
        "shape: {box: {min: [0.0, -0.006, 0.196], max: [0.004, 0.006, 0.204]}}}",
    );
    let out = run_case(tmp.path(), "blocked.yaml", &text);
    let s = summary(&out);
    let f = &s["stages"]["fill_inflow"];
    let layers = f["layers_emitted"].as_u64().unwrap();
    println!("{f}");
    assert!(layers > 10);
    assert_eq!(f["particles_emitted"].as_u64().unwrap(), 3 * layers);
    assert_eq!(f["points_waiting"].as_u64().unwrap(), 3 * layers);
}

/// Liquid with no free surface anywhere (a closed mold full of melt, like a pocket
/// sealed under a solid bridge) has no pressure level: its pressure block is
/// singular. flow_step holds the pocket at p = 0 at its highest liquid particle (where
/// a shrinking pocket cavitates) and solves the rest below it, so the melt stands
/// still on the floor: after 2 s of creep flow the mean pressure falls row by row
/// upwards, its gradient is ρ κ g within 3 % and no particle has moved 0.05 r0. (Holding
/// the whole pocket at p = 0 let the melt fall through the floor: out of the domain
/// at step 12 of a freezing box.)
#[test]
fn sealed_liquid_stands_hydrostatic_below_its_top() {
    let tmp = tempfile::tempdir().unwrap();
    let text = r#"
name: closed box full of tin
dimension: 2
r0: 0.002
kernel: {weight: mps, re_pnd: 2.1, re_laplacian: 2.1}
materials:
  tin: {density: {liquid: 6957, solid: 7157}, conductivity: 30, specific_heat: 250, latent_heat: 59200, solidus: 505.08, liquidus: 505.08, viscosity: 1.9e-3}
  sand: {density: 1600, conductivity: 0.52, specific_heat: 1170}
regions:
  - {material: sand, kind: mold, temperature: 520, shape: {box_shell: {min: [0, 0], max: [0.02, 0.02], thickness: 0.008}}}
  - {material: tin, kind: liquid, temperature: 520, shape: {box: {min: [0, 0], max: [0.02, 0.02]}}}
time: {end: 2.0, dt_max: 0.01}
stages:
  - flow_step: {creep: true, gravity_scale: 0.025, collision_distance: 0.8}
output: {every: 1.0}
"#;
    let out = run_case(tmp.path(), "closed.yaml", text);
    let s = summary(&out);
    assert_eq!(s["status"], "finished");
    let pockets = s["stages"]["flow_step"]["sealed_pocket_solves"]
        .as_u64()
        .unwrap();
    assert!(pockets > 0, "the closed box was not found sealed");
    let nc = out.join("result.nc");
    let last = common::times(&nc).len() - 1;
    let (x0, x1) = (
        common::frame_f64(&nc, "position", 0),
        common::frame_f64(&nc, "position", last),
    );
    let p = common::frame_f64(&nc, "pressure", last);
    let kind = common::frame_i8(&nc, "kind", last);
    let liquid: Vec<usize> = (0..kind.len()).filter(|&i| kind[i] == 0).collect();
    let r0 = 0.002;
    let moved = liquid
        .iter()
        .map(|&i| {
            ((x1[2 * i] - x0[2 * i]).powi(2) + (x1[2 * i + 1] - x0[2 * i + 1]).powi(2)).sqrt()
        })
        .fold(0.0, f64::max);
    // mean pressure and height of each lattice row of the melt
    let rows: Vec<(f64, f64)> = (0..10)
        .map(|row| {
            let sel: Vec<usize> = liquid
                .iter()
                .copied()
                .filter(|&i| (x0[2 * i + 1] / r0) as usize == row)
                .collect();
            let mean = |f: &dyn Fn(usize) -> f64| {
                sel.iter().map(|&i| f(i)).sum::<f64>() / sel.len() as f64
            };
            (mean(&|i| x1[2 * i + 1]), mean(&|i| p[i]))
        })
        .collect();
    // the gradient from the bottom row to the row under the top one (the top row
    // holds the p = 0 particle)
    let ((y0, p0), (y8, p8)) = (rows[0], rows[8]);
    let slope = (p0 - p8) / (y8 - y0);
    let expected = 6957.0 * 0.025 * 9.81;
    println!(
        "sealed pocket solves {pockets}; row pressures {:?} Pa; dp/dy {slope:.2} Pa/m against ρκg = {expected:.2} ({:+.2} %); largest displacement {:.4} r0",
        rows.iter().map(|r| (r.1 * 100.0).round() / 100.0).collect::<Vec<_>>(),
        100.0 * (slope / expected - 1.0),
        moved / r0
    );
    assert!((slope / expected - 1.0).abs() < 0.03);
    assert!(
        rows.windows(2).all(|w| w[0].1 > w[1].1),
        "pressure not falling upwards"
    );
    assert!(moved < 0.05 * r0);
}

/// Solid metal particles over all metal particles in the frame nearest `t`.
fn solid_share_at(result: &Path, t: f64) -> f64 {
    let f = mpscast_post::result::ResultFile::open(result).unwrap();
    let fr = f.frame(f.nearest_frame(t)).unwrap();
    let metal = |k: &Kind| matches!(k, Kind::Liquid | Kind::Solid);
    let solid = fr.kind.iter().filter(|k| **k == Kind::Solid).count();
    solid as f64 / fr.kind.iter().filter(|k| metal(k)).count() as f64
}

/// The article's §3.2 as 2-D sections (configs/al_pour_fast_2d.yaml and
/// al_pour_slow_2d.yaml, 766 metal particles each, ≈ 1 and ≈ 3 min on one core; the
/// two run side by side). Both freeze completely. The slow pour (0.05 m/s for 20 s)
/// has solid metal while it pours: at least 10 % of the metal is solid when its pour
/// ends, against at most 2 % at the end of the fast pour (0.2 m/s for 5 s). Its final
/// top is lower by at least r0/2 = 1 mm, and its pipe reaches less deep below its top
/// (the metal that froze during the pour was fed by the pour; the pipe's volume,
/// counted from the fill level, also holds the top's sinking, which is larger in the
/// slow pour). Both pours' voids match the volume deficit (1 − 2500/2700) × V within
/// 15 % (with the mixed source's γ at 0.01 the slow pour's bottom froze 5–6 % over n0
/// and its voids were 13 % over: this is the check that poured metal does not freeze
/// compacted).
#[test]
fn al_pour_2d_slow_pour_freezes_while_pouring_and_ends_lower() {
    let (fast, slow) = std::thread::scope(|s| {
        let f = s.spawn(|| case_and_report("al_pour_fast_2d.yaml"));
        let w = s.spawn(|| case_and_report("al_pour_slow_2d.yaml"));
        (f.join().unwrap(), w.join().unwrap())
    });
    let (fast_dir, fs, fr) = fast;
    let (slow_dir, ss, sr) = slow;
    assert_eq!(fs["status"], "solidified");
    assert_eq!(ss["status"], "solidified");
    let share_fast = solid_share_at(&fast_dir.path().join("r/result.nc"), 5.0);
    let share_slow = solid_share_at(&slow_dir.path().join("r/result.nc"), 20.0);
    let top = |r: &serde_json::Value| r["top_height"].as_f64().unwrap();
    let pipe = |r: &serde_json::Value| r["pipe"]["volume"].as_f64().unwrap();
    let depth = |r: &serde_json::Value| r["pipe"]["depth"].as_f64().unwrap();
    let err = fr["balance"]["relative_error"].as_f64().unwrap();
    println!(
        "solid at the pour's end: fast {:.1} %, slow {:.1} %; top fast {:.2} mm, slow {:.2} mm; pipe fast {:.1} mm² {:.2} mm deep, slow {:.1} mm² {:.2} mm deep; internal cavities fast {}, slow {}; fast balance {:+.1} %, slow {:+.1} %",
        100.0 * share_fast,
        100.0 * share_slow,
        1e3 * top(&fr),
        1e3 * top(&sr),
        1e6 * pipe(&fr),
        1e3 * depth(&fr),
        1e6 * pipe(&sr),
        1e3 * depth(&sr),
        fr["internal_cavities"].as_array().unwrap().len(),
        sr["internal_cavities"].as_array().unwrap().len(),
        100.0 * err,
        100.0 * sr["balance"]["relative_error"].as_f64().unwrap()
    );
    assert!(
        share_slow >= 0.10,
        "slow pour: {share_slow:.3} solid at 20 s"
    );
    assert!(
        share_fast <= 0.02,
        "fast pour: {share_fast:.3} solid at 5 s"
    );
    assert!(
        top(&fr) - top(&sr) >= 0.001,
        "final top: fast {:.4} m, slow {:.4} m",
        top(&fr),
        top(&sr)
    );
    assert!(
        depth(&sr) < depth(&fr),
        "the slow pour's pipe is not shallower"
    );
    assert!(
        err.abs() < 0.15,
        "fast pour: voids off the deficit by {:.1} %",
        100.0 * err
    );
    // the article: the slow pour leaves a smaller internal cavity. Its liquid feeds
    // itself while it is poured, so less of it is ever cut off: measured 11.0 mm² of
    // isolated shrinkage (4.9 % of the deficit) in the fast section, 0.15 mm² (0.1 %)
    // in the slow one
    let iso = |r: &serde_json::Value| r["isolated_liquid"]["shrinkage"].as_f64().unwrap();
    let deficit = fr["balance"]["expected_deficit"].as_f64().unwrap();
    println!(
        "isolated shrinkage: fast {:.2} mm² ({:.1} % of the deficit), slow {:.2} mm²",
        1e6 * iso(&fr),
        100.0 * iso(&fr) / deficit,
        1e6 * iso(&sr)
    );
    assert!(
        iso(&fr) >= 0.01 * deficit,
        "fast pour: isolated shrinkage {:.2} mm²",
        1e6 * iso(&fr)
    );
    assert!(
        iso(&fr) > 5.0 * iso(&sr),
        "isolated shrinkage: fast {:.2} mm², slow {:.2} mm²",
        1e6 * iso(&fr),
        1e6 * iso(&sr)
    );
    let pocket = &fr["isolated_liquid"]["pockets"][0];
    assert!(
        pocket["bridge"]["thickness"].as_f64().unwrap_or(0.0) > 0.0,
        "fast pour: no solid over its largest pocket: {pocket}"
    );
    // the metal that froze while it was poured must not have frozen compacted
    let err_slow = sr["balance"]["relative_error"].as_f64().unwrap();
    assert!(
        err_slow.abs() < 0.15,
        "slow pour: voids off the deficit by {:.1} %",
        100.0 * err_slow
    );
}

/// What the article shows for the fast pour and this code does not yet reproduce: a
/// bridge across the casting with a tall internal cavity under it, split by further
/// bridges. The section's last liquid is shut in under a 2.5 mm bridge (48 particles,
/// 35–62 mm high, 4.9 % of the deficit by the isolated-liquid analysis, tested in
/// `al_pour_2d_slow_pour_freezes_while_pouring_and_ends_lower`), but its shrinkage, a
/// centreline cavity 0.2 r0 wide on average, stays as gaps between the particles.
#[test]
#[ignore = "not met: the fast Al section forms a deep pipe and a bridge over isolated liquid but no internal cavity (the cavity issue)"]
fn al_pour_fast_2d_bridges_and_split_cavity() {
    let (_tmp, _, r) = case_and_report("al_pour_fast_2d.yaml");
    let cav = r["internal_cavities"].as_array().unwrap();
    assert!(cav.len() >= 2, "{} internal cavities", cav.len());
}

/// The figure of the known-voids case's last frame outlines the report's cavity
/// (8 × 4 mm, x 6–14 mm, y 6–10 mm) and pipe (the notch, x 8–12 mm, from y = 16 mm
/// up): going out from the cavity's centre along y = 8 mm, the first pixel that is
/// not void is the outline's, within 0.6 mm (the metaball surface's rounding) of
/// x = 6 and 14 mm; along y = 18 mm from the notch's centre, within 0.6 mm of x = 8
/// and 12 mm. Its colour bar runs from the solid colour at the top to the liquid
/// colour at the bottom.
#[test]
fn render_outlines_the_known_voids_and_shows_its_scale() {
    let tmp = tempfile::tempdir().unwrap();
    let nc = voids_result(tmp.path());
    let png_path = tmp.path().join("o.png");
    run_ok(&[
        "render",
        nc.to_str().unwrap(),
        "-o",
        png_path.to_str().unwrap(),
        "--time",
        "0.01",
        "--size",
        "400x400",
        "--no-mesh",
    ]);
    let dec = png::Decoder::new(std::fs::File::open(&png_path).unwrap());
    let mut reader = dec.read_info().unwrap();
    let chunk = |key: &str| -> String {
        reader
            .info()
            .uncompressed_latin1_text
            .iter()
            .find(|c| c.keyword == key)
            .unwrap_or_else(|| panic!("no {key} chunk"))
            .text
            .clone()
    };
    let (panels, bar) = (chunk("Panels"), chunk("ColourBar"));
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let width = info.width as usize;
    let field = |s: &str, key: &str| -> Vec<f64> {
        let v = s.split(' ').find_map(|p| p.strip_prefix(key)).unwrap();
        v.split(',').map(|x| x.parse().unwrap()).collect()
    };
    let (px, w) = (field(&panels, "px="), field(&panels, "world="));
    let at = |i: usize, j: usize| {
        let k = 3 * (j * width + i);
        [buf[k], buf[k + 1], buf[k + 2]]
    };
    let to_px = |x: f64, y: f64| {
        (
            (px[0] + (x - w[0]) / (w[2] - w[0]) * px[2]) as usize,
            (px[1] + (w[3] - y) / (w[3] - w[1]) * px[3]) as usize,
        )
    };
    let metres_per_px = (w[2] - w[0]) / px[2];
    let outline = [20, 20, 20];
    for (y, centre, edges) in [
        (0.008, 0.010, [0.006, 0.014]),
        (0.018, 0.010, [0.008, 0.012]),
    ] {
        let (i0, j) = to_px(centre, y);
        assert_eq!(
            at(i0, j),
            [255, 255, 255],
            "the void at y = {y} is not empty"
        );
        for (dir, edge) in [(-1i64, edges[0]), (1, edges[1])] {
            let mut i = i0 as i64;
            while at(i as usize, j) == [255, 255, 255] {
                i += dir;
            }
            let x = w[0] + (i as f64 + 0.5 - px[0]) * metres_per_px;
            assert_eq!(at(i as usize, j), outline, "y = {y}: no outline at x = {x}");
            assert!(
                (x - edge).abs() < 6e-4,
                "y = {y}: outline at x = {x}, the void's edge at {edge}"
            );
        }
    }
    // the colour bar: solid at the top, liquid at the bottom
    let b = field(&bar, "px=");
    let (bx, by, bh) = (
        b[0] as usize + b[2] as usize / 2,
        b[1] as usize,
        b[3] as usize,
    );
    let near =
        |c: [u8; 3], want: [u8; 3]| (0..3).all(|k| (c[k] as i32 - want[k] as i32).abs() <= 3);
    assert!(
        near(at(bx, by), colour::solid_fraction(1.0)),
        "top {:?}",
        at(bx, by)
    );
    assert!(
        near(at(bx, by + bh - 1), colour::solid_fraction(0.0)),
        "bottom {:?}",
        at(bx, by + bh - 1)
    );
    assert_eq!(field(&bar, "range="), [0.0, 1.0]);
}

/// `render --animate` writes an animated GIF of every frame, each the figure's size,
/// looping; `-o` must name a .gif.
#[test]
fn render_animate_writes_every_frame_as_a_gif() {
    let tmp = tempfile::tempdir().unwrap();
    let nc = voids_result(tmp.path());
    let gif_path = tmp.path().join("a.gif");
    run_ok(&[
        "render",
        nc.to_str().unwrap(),
        "--animate",
        "-o",
        gif_path.to_str().unwrap(),
        "--size",
        "200x200",
    ]);
    let mut opts = gif::DecodeOptions::new();
    opts.set_color_output(gif::ColorOutput::RGBA);
    let mut dec = opts
        .read_info(std::fs::File::open(&gif_path).unwrap())
        .unwrap();
    let (w, h) = (dec.width(), dec.height());
    assert!(w > 200 && h > 200, "{w}×{h}");
    let mut frames = 0;
    while let Some(f) = dec.read_next_frame().unwrap() {
        assert_eq!((f.width, f.height), (w, h));
        assert_eq!(f.delay, 20);
        frames += 1;
    }
    assert_eq!(frames, common::times(&nc).len());
    let o = bin()
        .args(["render", nc.to_str().unwrap(), "--animate", "-o", "x.png"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = common::stderr(&o);
    assert!(err.contains("*.gif"), "{err}");
}

/// The surface of a 2-D section (the known voids: a notch and a hole) is a closed
/// slab: every edge of the PLY shared by two triangles, no vertex twice, z from
/// −r0/2 to r0/2. `-o` elsewhere puts the mesh beside the picture, named as it, and
/// leaves the result's folder alone; `--mesh x.stl` writes STL.
#[test]
fn the_2d_surface_is_a_closed_slab_beside_the_picture() {
    let tmp = tempfile::tempdir().unwrap();
    let nc = voids_result(tmp.path());
    let pics = tmp.path().join("pics");
    std::fs::create_dir(&pics).unwrap();
    run_ok(&[
        "render",
        nc.to_str().unwrap(),
        "--time",
        "0.01",
        "-o",
        pics.join("last.png").to_str().unwrap(),
    ]);
    assert!(!nc.parent().unwrap().join("surface.ply").exists());
    let ply = std::fs::read_to_string(pics.join("last.ply")).unwrap();
    let count = |what: &str| -> usize {
        let l = ply.lines().find(|l| l.starts_with(what)).unwrap();
        l.rsplit(' ').next().unwrap().parse().unwrap()
    };
    let (nv, nf) = (count("element vertex"), count("element face"));
    let body: Vec<&str> = ply
        .lines()
        .skip_while(|l| *l != "end_header")
        .skip(1)
        .collect();
    let verts: Vec<[f64; 3]> = body[..nv]
        .iter()
        .map(|l| {
            let v: Vec<f64> = l.split(' ').map(|x| x.parse().unwrap()).collect();
            [v[0], v[1], v[2]]
        })
        .collect();
    let mut edges = std::collections::HashMap::new();
    for l in &body[nv..nv + nf] {
        let f: Vec<usize> = l.split(' ').skip(1).map(|x| x.parse().unwrap()).collect();
        for k in 0..3 {
            let (a, b) = (f[k], f[(k + 1) % 3]);
            *edges.entry((a.min(b), a.max(b))).or_insert(0) += 1;
        }
    }
    let open = edges.values().filter(|&&c| c != 2).count();
    assert_eq!(open, 0, "{open} edges not shared by two triangles");
    let distinct: std::collections::HashSet<[u64; 3]> =
        verts.iter().map(|v| v.map(f64::to_bits)).collect();
    assert_eq!(distinct.len(), nv, "vertices repeated");
    let z = verts
        .iter()
        .map(|v| v[2])
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), z| {
            (a.min(z), b.max(z))
        });
    assert!(
        (z.0 + 0.0005).abs() < 1e-9 && (z.1 - 0.0005).abs() < 1e-9,
        "{z:?}"
    );
    let stl = tmp.path().join("s.stl");
    run_ok(&[
        "render",
        nc.to_str().unwrap(),
        "--mesh",
        stl.to_str().unwrap(),
        "-o",
        pics.join("x.png").to_str().unwrap(),
    ]);
    let text = std::fs::read_to_string(&stl).unwrap();
    assert!(text.starts_with("solid "), "not STL");
    assert_eq!(text.matches("facet normal").count(), nf);
}

/// The figure's last frame outlines where liquid was shut in until it froze (the
/// report's pocket, in magenta): on the case of `pocket_result`, going out from the
/// core's centre (10, 9) mm along y = 9 mm, the first magenta pixel (the pocket's
/// outline) lies within 0.6 mm of the core's sides at x = 6 and 14 mm.
#[test]
fn render_outlines_the_liquid_shut_in() {
    let tmp = tempfile::tempdir().unwrap();
    let nc = pocket_result(tmp.path());
    let px = render_panel(&nc, &tmp.path().join("p.png"), "0.02", &["--no-mesh"]);
    let liquid = colour::solid_fraction(0.0);
    assert_eq!(px(0.010, 0.009), liquid, "the core is not liquid");
    for (dir, edge) in [(-1.0, 0.006), (1.0, 0.014)] {
        let mut x = 0.010;
        while px(x, 0.009) != colour::ISOLATED && (x - 0.010).abs() < 0.006 {
            x += dir * 1e-5;
        }
        assert_eq!(px(x, 0.009), colour::ISOLATED, "no outline out to x = {x}");
        assert!(
            (x - edge).abs() < 6e-4,
            "outline at x = {x}, the core's side at {edge}"
        );
    }
}
