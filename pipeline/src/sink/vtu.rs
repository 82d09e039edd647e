//! ParaView output: one VTK XML UnstructuredGrid file per frame
//! (`vtu/frame_NNNNNN.vtu`: the live particles as vertex cells, every per-particle
//! field as point data, inline base64 binary) and a `result.pvd` collection that
//! lists each frame with its simulated time, so ParaView opens the run as a time
//! series. Positions and velocities are written with three components (z = 0 in 2-D).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use base64::Engine as _;

use crate::checkpoint::write_atomic;
use crate::table::ParticleTable;

/// The run's VTU frames and their collection file.
pub struct VtuSink {
    dir: PathBuf,
    /// The case's material names, by index (field data `material_names`).
    materials: Vec<String>,
    /// (frame index, time) of the frames listed in the collection.
    entries: Vec<(usize, f64)>,
}

fn b64<T: Copy>(values: &[T], to_bytes: impl Fn(T) -> Vec<u8>) -> String {
    let mut raw: Vec<u8> = Vec::with_capacity(4 + values.len() * 8);
    let mut body = Vec::with_capacity(values.len() * 8);
    for &v in values {
        body.extend(to_bytes(v));
    }
    raw.extend_from_slice(&(body.len() as u32).to_le_bytes());
    raw.extend(body);
    base64::engine::general_purpose::STANDARD.encode(raw)
}

fn f64s(v: &[f64]) -> String {
    b64(v, |x| x.to_le_bytes().to_vec())
}

fn array(out: &mut String, name: &str, ty: &str, comps: usize, data: String) {
    let _ = writeln!(
        out,
        r#"        <DataArray type="{ty}" Name="{name}" NumberOfComponents="{comps}" format="binary">{data}</DataArray>"#
    );
}

impl VtuSink {
    /// A sink writing into `dir` (`dir/vtu/`, `dir/result.pvd`); on resume, the
    /// collection's existing entries are kept.
    pub fn open(dir: &Path, materials: &[String]) -> std::io::Result<Self> {
        std::fs::create_dir_all(dir.join("vtu"))?;
        let mut entries = vec![];
        if let Ok(text) = std::fs::read_to_string(dir.join("result.pvd")) {
            for line in text.lines().filter(|l| l.contains("<DataSet")) {
                let attr = |name: &str| {
                    line.split(&format!("{name}=\""))
                        .nth(1)
                        .and_then(|r| r.split('"').next())
                        .map(str::to_string)
                };
                if let (Some(t), Some(f)) = (attr("timestep"), attr("file")) {
                    let idx = f
                        .trim_start_matches("vtu/frame_")
                        .trim_end_matches(".vtu")
                        .parse()
                        .ok();
                    if let (Ok(t), Some(i)) = (t.parse(), idx) {
                        entries.push((i, t));
                    }
                }
            }
        }
        Ok(VtuSink {
            dir: dir.to_path_buf(),
            materials: materials.to_vec(),
            entries,
        })
    }

    pub fn frame_path(&self, index: usize) -> PathBuf {
        self.dir.join("vtu").join(format!("frame_{index:06}.vtu"))
    }

    /// Writes frame `index` and the collection listing frames 0..=index.
    pub fn write_frame(
        &mut self,
        index: usize,
        time: f64,
        t: &ParticleTable,
    ) -> std::io::Result<()> {
        let n = t.len();
        let d = t.dim;
        let pad3 = |col: &[f64]| -> Vec<f64> {
            let mut v = Vec::with_capacity(3 * n);
            for i in 0..n {
                for a in 0..3 {
                    v.push(if a < d { col[i * d + a] } else { 0.0 });
                }
            }
            v
        };
        let mut s = String::new();
        s.push_str("<?xml version=\"1.0\"?>\n");
        s.push_str("<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt32\">\n");
        s.push_str("  <UnstructuredGrid>\n");
        let _ = writeln!(s, "    <FieldData>");
        let _ = writeln!(
            s,
            r#"      <DataArray type="Float64" Name="TimeValue" NumberOfTuples="1" format="ascii">{time:e}</DataArray>"#
        );
        // a string array in VTK's ascii form: each name's bytes, then a 0
        let codes: Vec<String> = self
            .materials
            .iter()
            .flat_map(|m| m.bytes().chain([0]).map(|b| b.to_string()))
            .collect();
        let _ = writeln!(
            s,
            r#"      <Array type="String" Name="material_names" NumberOfTuples="{}" format="ascii">{}</Array>"#,
            self.materials.len(),
            codes.join(" ")
        );
        let _ = writeln!(s, "    </FieldData>");
        let _ = writeln!(
            s,
            "    <Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{n}\">"
        );
        s.push_str("      <Points>\n");
        array(&mut s, "position", "Float64", 3, f64s(&pad3(&t.position)));
        s.push_str("      </Points>\n");
        s.push_str("      <Cells>\n");
        let conn: Vec<i64> = (0..n as i64).collect();
        let offs: Vec<i64> = (1..=n as i64).collect();
        array(
            &mut s,
            "connectivity",
            "Int64",
            1,
            b64(&conn, |x| x.to_le_bytes().to_vec()),
        );
        array(
            &mut s,
            "offsets",
            "Int64",
            1,
            b64(&offs, |x| x.to_le_bytes().to_vec()),
        );
        array(&mut s, "types", "UInt8", 1, b64(&vec![1u8; n], |x| vec![x]));
        s.push_str("      </Cells>\n");
        s.push_str("      <PointData Scalars=\"temperature\" Vectors=\"velocity\">\n");
        array(&mut s, "velocity", "Float64", 3, f64s(&pad3(&t.velocity)));
        for (name, col) in [
            ("pressure", &t.pressure),
            ("temperature", &t.temperature),
            ("solid_fraction", &t.solid_fraction),
            ("density", &t.density),
            ("enthalpy", &t.enthalpy),
            ("r0", &t.r0),
            ("mass", &t.mass),
            ("freezing_time", &t.freeze_time),
            ("freezing_gradient", &t.freeze_gradient),
            ("freezing_cooling_rate", &t.freeze_cooling_rate),
        ] {
            array(&mut s, name, "Float64", 1, f64s(col));
        }
        let niyama: Vec<f64> = t
            .freeze_gradient
            .iter()
            .zip(&t.freeze_cooling_rate)
            .map(|(g, r)| g / r.sqrt())
            .collect();
        array(&mut s, "niyama", "Float64", 1, f64s(&niyama));
        let kind: Vec<i8> = t.kind.iter().map(|k| *k as i8).collect();
        let mat: Vec<i8> = t.material.iter().map(|m| *m as i8).collect();
        let id: Vec<i32> = t.id.iter().map(|i| *i as i32).collect();
        array(
            &mut s,
            "kind",
            "Int8",
            1,
            b64(&kind, |x| x.to_le_bytes().to_vec()),
        );
        array(
            &mut s,
            "material",
            "Int8",
            1,
            b64(&mat, |x| x.to_le_bytes().to_vec()),
        );
        array(
            &mut s,
            "id",
            "Int32",
            1,
            b64(&id, |x| x.to_le_bytes().to_vec()),
        );
        s.push_str("      </PointData>\n    </Piece>\n  </UnstructuredGrid>\n</VTKFile>\n");
        write_atomic(&self.frame_path(index), s.as_bytes())?;

        self.entries.retain(|(i, _)| *i < index);
        self.entries.push((index, time));
        self.write_collection()
    }

    /// Keeps frames 0..frames and removes the later ones' files (a run resumed from
    /// an earlier checkpoint).
    pub fn keep_frames(&mut self, frames: usize) -> std::io::Result<()> {
        if self.entries.iter().all(|(i, _)| *i < frames) {
            return Ok(());
        }
        for (i, _) in self.entries.iter().filter(|(i, _)| *i >= frames) {
            let p = self.frame_path(*i);
            if p.exists() {
                std::fs::remove_file(p)?;
            }
        }
        self.entries.retain(|(i, _)| *i < frames);
        self.write_collection()
    }

    fn write_collection(&self) -> std::io::Result<()> {
        let mut c = String::from("<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <Collection>\n");
        for (i, tm) in &self.entries {
            let _ = writeln!(c, "    <DataSet timestep=\"{tm:e}\" group=\"\" part=\"0\" file=\"vtu/frame_{i:06}.vtu\"/>");
        }
        c.push_str("  </Collection>\n</VTKFile>\n");
        write_atomic(&self.dir.join("result.pvd"), c.as_bytes())
    }
}
