//! The particle table: plain data, struct of arrays, one row per live particle.
//!
//! Every vector field is stored flat with stride `dim` (2 or 3), so the table is the
//! same type in 2-D and 3-D and every operator is written once for both. A particle's `id` is assigned once and never reused;
//! it is also its index along the `particle` dimension of the NetCDF result, so one
//! particle can be followed through time even when rows are removed (air leaving the
//! domain) or appended (inflow).

use serde::{Deserialize, Serialize};

/// V = r0^d, the volume (area in 2-D) of a particle of size `r0`: the lattice cell it
/// stands for, and the weight by which the mixed-size operators pair it (eq. 14).
#[inline]
pub fn particle_volume(r0: f64, dim: usize) -> f64 {
    r0.powi(dim as i32)
}

/// What a particle is for the solvers (design §1).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, PartialOrd, Ord)]
#[serde(rename_all = "snake_case")]
#[repr(u8)]
pub enum Kind {
    /// Metal that moves with the flow.
    Liquid = 0,
    /// Metal fixed in space after freezing; a wall for the flow.
    Solid = 1,
    /// Fixed mold material; wall or dummy for the flow, conductor for heat.
    Mold = 2,
    /// Moved only by the air coupling; invisible to the flow solve.
    Air = 3,
}

impl Kind {
    pub const ALL: [Kind; 4] = [Kind::Liquid, Kind::Solid, Kind::Mold, Kind::Air];

    pub fn name(self) -> &'static str {
        match self {
            Kind::Liquid => "liquid",
            Kind::Solid => "solid",
            Kind::Mold => "mold",
            Kind::Air => "air",
        }
    }

    /// The kind whose discriminant is `k` (a kind sent as a number).
    pub fn from_u8(k: u8) -> Kind {
        Kind::ALL[k as usize]
    }

    /// Fixed particles never move (solid metal and mold).
    pub fn is_fixed(self) -> bool {
        matches!(self, Kind::Solid | Kind::Mold)
    }

    /// Metal particles carry mass that is conserved and freezing records.
    pub fn is_metal(self) -> bool {
        matches!(self, Kind::Liquid | Kind::Solid)
    }
}

/// The particle table (struct of arrays). All columns have one entry per row
/// (`position`, `velocity`: `dim` entries per row).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ParticleTable {
    /// Spatial dimension, 2 or 3.
    pub dim: usize,
    /// Stable identity; index along the NetCDF `particle` dimension.
    pub id: Vec<u32>,
    pub kind: Vec<Kind>,
    /// Index into the run's material list (order of the YAML `materials` map).
    pub material: Vec<u8>,
    /// m, flat `[x0, y0, (z0,) x1, ...]`.
    pub position: Vec<f64>,
    /// m/s, flat like `position`.
    pub velocity: Vec<f64>,
    /// Pa.
    pub pressure: Vec<f64>,
    /// kg per particle (per unit depth in 2-D); never changes.
    pub mass: Vec<f64>,
    /// Specific enthalpy, J/kg (h = 0 at T = 0 K).
    pub enthalpy: Vec<f64>,
    /// K.
    pub temperature: Vec<f64>,
    /// 0 (liquid) … 1 (solid).
    pub solid_fraction: Vec<f64>,
    /// kg/m³.
    pub density: Vec<f64>,
    /// Particle size, m: r0_i = (m_i/ρ_i)^(1/d) (design eq. 13).
    pub r0: Vec<f64>,
    /// Simulated time at which the particle froze, s; NaN while it has not.
    pub freeze_time: Vec<f64>,
    /// |∇T| at freezing, K/m; NaN while not frozen.
    pub freeze_gradient: Vec<f64>,
    /// −dT/dt at freezing, K/s; NaN while not frozen.
    pub freeze_cooling_rate: Vec<f64>,
    /// dh/dt over the last thermal step, J/(kg s).
    pub enthalpy_rate: Vec<f64>,
    /// The id the next created particle gets.
    pub next_id: u32,
}

/// One particle's values, for building tables row by row.
#[derive(Clone, Debug, PartialEq)]
pub struct Particle {
    pub kind: Kind,
    pub material: u8,
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
    pub mass: f64,
    pub enthalpy: f64,
    pub temperature: f64,
    pub solid_fraction: f64,
    pub density: f64,
    pub r0: f64,
}

impl Particle {
    /// A particle of material `m` (index `material`) created at `temperature` on the
    /// lattice of spacing `r0`: enthalpy from T (the solid branch at the melting point
    /// unless it is liquid), T and f_s back from h, density from both, and the mass
    /// ρ r0^d that it keeps for ever. The scene, the inflow and the air all create
    /// particles this way.
    pub fn at_temperature(
        kind: Kind,
        material: u8,
        m: &crate::material::Material,
        temperature: f64,
        position: Vec<f64>,
        velocity: Vec<f64>,
        r0: f64,
    ) -> Self {
        let h = m.enthalpy(temperature, kind != Kind::Liquid);
        let (t, fs) = m.state(h);
        let rho = m.density(t, fs);
        Particle {
            kind,
            material,
            mass: rho * particle_volume(r0, position.len()),
            position,
            velocity,
            enthalpy: h,
            temperature: t,
            solid_fraction: fs,
            density: rho,
            r0,
        }
    }
}

impl ParticleTable {
    pub fn new(dim: usize) -> Self {
        assert!(dim == 2 || dim == 3, "dimension must be 2 or 3");
        ParticleTable {
            dim,
            ..Default::default()
        }
    }

    pub fn len(&self) -> usize {
        self.id.len()
    }

    /// A digest of the particles' state, for telling two runs apart: FNV-1a (64 bits)
    /// over each row's id, kind, position, temperature and solid fraction, in row
    /// order, bit for bit.
    pub fn digest(&self) -> u64 {
        let d = self.dim;
        (0..self.len())
            .fold(crate::fnv::Fnv1a::default(), |h, i| {
                let h = h.word(self.id[i] as u64).word(self.kind[i] as u64);
                let h = self.position[i * d..(i + 1) * d]
                    .iter()
                    .fold(h, |h, x| h.word(x.to_bits()));
                h.word(self.temperature[i].to_bits())
                    .word(self.solid_fraction[i].to_bits())
            })
            .finish()
    }

    /// Bytes a row takes in memory (one copy of the table): the id and every column.
    pub fn bytes_per_row(d: usize) -> usize {
        std::mem::size_of::<u32>()
            + crate::stage::COLUMN_FIELDS
                .iter()
                .map(|f| f.bytes(d))
                .sum::<usize>()
    }

    /// V_i = r0_i^d of every row.
    pub fn volumes(&self) -> Vec<f64> {
        self.r0
            .iter()
            .map(|&r| particle_volume(r, self.dim))
            .collect()
    }

    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }

    /// Appends a particle with a fresh id and returns that id.
    pub fn push(&mut self, p: Particle) -> u32 {
        assert_eq!(p.position.len(), self.dim);
        assert_eq!(p.velocity.len(), self.dim);
        let id = self.next_id;
        self.next_id += 1;
        self.id.push(id);
        self.kind.push(p.kind);
        self.material.push(p.material);
        self.position.extend_from_slice(&p.position);
        self.velocity.extend_from_slice(&p.velocity);
        self.pressure.push(0.0);
        self.mass.push(p.mass);
        self.enthalpy.push(p.enthalpy);
        self.temperature.push(p.temperature);
        self.solid_fraction.push(p.solid_fraction);
        self.density.push(p.density);
        self.r0.push(p.r0);
        self.freeze_time.push(f64::NAN);
        self.freeze_gradient.push(f64::NAN);
        self.freeze_cooling_rate.push(f64::NAN);
        self.enthalpy_rate.push(0.0);
        id
    }

    /// Appends a particle that left the table earlier under `id` (air coming back in
    /// through the open top): the same particle again, so its id is not new.
    pub fn push_returning(&mut self, id: u32, p: Particle) {
        assert!(
            id < self.next_id,
            "a returning particle has an id given before"
        );
        debug_assert!(
            !self.id.contains(&id),
            "particle {id} is still in the table"
        );
        let fresh = self.push(p);
        self.next_id -= 1;
        debug_assert_eq!(fresh, self.next_id);
        *self.id.last_mut().expect("pushed") = id;
    }

    /// Keeps the rows for which `keep` is true, in order. Ids are not reused.
    pub fn retain(&mut self, keep: &[bool]) {
        assert_eq!(keep.len(), self.len());
        let d = self.dim;
        fn filter<T: Copy>(v: &mut Vec<T>, keep: &[bool], stride: usize) {
            let mut w = 0;
            for (i, &k) in keep.iter().enumerate() {
                if k {
                    for c in 0..stride {
                        v[w * stride + c] = v[i * stride + c];
                    }
                    w += 1;
                }
            }
            v.truncate(w * stride);
        }
        filter(&mut self.id, keep, 1);
        filter(&mut self.kind, keep, 1);
        filter(&mut self.material, keep, 1);
        filter(&mut self.position, keep, d);
        filter(&mut self.velocity, keep, d);
        filter(&mut self.pressure, keep, 1);
        filter(&mut self.mass, keep, 1);
        filter(&mut self.enthalpy, keep, 1);
        filter(&mut self.temperature, keep, 1);
        filter(&mut self.solid_fraction, keep, 1);
        filter(&mut self.density, keep, 1);
        filter(&mut self.r0, keep, 1);
        filter(&mut self.freeze_time, keep, 1);
        filter(&mut self.freeze_gradient, keep, 1);
        filter(&mut self.freeze_cooling_rate, keep, 1);
        filter(&mut self.enthalpy_rate, keep, 1);
    }

    /// A table of the rows `rows` of this one, in that order (ids and `next_id`
    /// kept): what one rank sends another.
    pub fn select(&self, rows: &[usize]) -> ParticleTable {
        let d = self.dim;
        fn pick<T: Copy>(v: &[T], rows: &[usize], stride: usize) -> Vec<T> {
            let mut out = Vec::with_capacity(rows.len() * stride);
            for &i in rows {
                out.extend_from_slice(&v[i * stride..(i + 1) * stride]);
            }
            out
        }
        ParticleTable {
            dim: d,
            id: pick(&self.id, rows, 1),
            kind: pick(&self.kind, rows, 1),
            material: pick(&self.material, rows, 1),
            position: pick(&self.position, rows, d),
            velocity: pick(&self.velocity, rows, d),
            pressure: pick(&self.pressure, rows, 1),
            mass: pick(&self.mass, rows, 1),
            enthalpy: pick(&self.enthalpy, rows, 1),
            temperature: pick(&self.temperature, rows, 1),
            solid_fraction: pick(&self.solid_fraction, rows, 1),
            density: pick(&self.density, rows, 1),
            r0: pick(&self.r0, rows, 1),
            freeze_time: pick(&self.freeze_time, rows, 1),
            freeze_gradient: pick(&self.freeze_gradient, rows, 1),
            freeze_cooling_rate: pick(&self.freeze_cooling_rate, rows, 1),
            enthalpy_rate: pick(&self.enthalpy_rate, rows, 1),
            next_id: self.next_id,
        }
    }

    /// Appends the rows of `other` (the same dimension), ids as they are.
    pub fn append(&mut self, other: &ParticleTable) {
        assert_eq!(self.dim, other.dim);
        self.id.extend_from_slice(&other.id);
        self.kind.extend_from_slice(&other.kind);
        self.material.extend_from_slice(&other.material);
        self.position.extend_from_slice(&other.position);
        self.velocity.extend_from_slice(&other.velocity);
        self.pressure.extend_from_slice(&other.pressure);
        self.mass.extend_from_slice(&other.mass);
        self.enthalpy.extend_from_slice(&other.enthalpy);
        self.temperature.extend_from_slice(&other.temperature);
        self.solid_fraction.extend_from_slice(&other.solid_fraction);
        self.density.extend_from_slice(&other.density);
        self.r0.extend_from_slice(&other.r0);
        self.freeze_time.extend_from_slice(&other.freeze_time);
        self.freeze_gradient
            .extend_from_slice(&other.freeze_gradient);
        self.freeze_cooling_rate
            .extend_from_slice(&other.freeze_cooling_rate);
        self.enthalpy_rate.extend_from_slice(&other.enthalpy_rate);
        self.next_id = self.next_id.max(other.next_id);
    }

    /// Keeps the first `n` rows.
    pub fn truncate(&mut self, n: usize) {
        let keep: Vec<bool> = (0..self.len()).map(|i| i < n).collect();
        self.retain(&keep);
    }

    /// The rows of the tables `parts` (each rank's, say) in ascending id order, with
    /// the id counter `next_id`: the table one process would hold.
    pub fn merged(
        dim: usize,
        next_id: u32,
        parts: impl IntoIterator<Item = ParticleTable>,
    ) -> ParticleTable {
        let mut t = ParticleTable::new(dim);
        for part in parts {
            t.append(&part);
        }
        let mut t = t.sorted_by_id();
        t.next_id = next_id;
        t
    }

    /// The rows in ascending id order (the order of a table that one process
    /// built and stepped: rows are appended with rising ids and removed in place).
    pub fn sorted_by_id(&self) -> ParticleTable {
        let mut rows: Vec<usize> = (0..self.len()).collect();
        rows.sort_unstable_by_key(|&i| self.id[i]);
        self.select(&rows)
    }

    /// The values of `fields` (columns) of the rows `rows`, row after row, each as
    /// f64 (kinds and materials are small integers, exact as f64).
    pub fn pack(&self, rows: &[usize], fields: &[crate::stage::Field]) -> Vec<f64> {
        use crate::stage::Field as F;
        let d = self.dim;
        let mut out = Vec::new();
        for &i in rows {
            for f in fields {
                match f {
                    F::Kind => out.push(self.kind[i] as u8 as f64),
                    F::Material => out.push(self.material[i] as f64),
                    F::Position => out.extend_from_slice(&self.position[i * d..(i + 1) * d]),
                    F::Velocity => out.extend_from_slice(&self.velocity[i * d..(i + 1) * d]),
                    F::FreezeRecord => out.extend_from_slice(&[
                        self.freeze_time[i],
                        self.freeze_gradient[i],
                        self.freeze_cooling_rate[i],
                    ]),
                    F::AirSites => {}
                    f => out.push(self.scalar(*f)[i]),
                }
            }
        }
        out
    }

    /// Writes values packed by [`ParticleTable::pack`] into the rows `rows`.
    pub fn unpack(&mut self, rows: &[usize], fields: &[crate::stage::Field], values: &[f64]) {
        use crate::stage::Field as F;
        let d = self.dim;
        let mut k = 0;
        let mut take = |n: usize| {
            k += n;
            &values[k - n..k]
        };
        for &i in rows {
            for f in fields {
                match f {
                    F::Kind => self.kind[i] = Kind::from_u8(take(1)[0] as u8),
                    F::Material => self.material[i] = take(1)[0] as u8,
                    F::Position => self.position[i * d..(i + 1) * d].copy_from_slice(take(d)),
                    F::Velocity => self.velocity[i * d..(i + 1) * d].copy_from_slice(take(d)),
                    F::FreezeRecord => {
                        let v = take(3);
                        self.freeze_time[i] = v[0];
                        self.freeze_gradient[i] = v[1];
                        self.freeze_cooling_rate[i] = v[2];
                    }
                    F::AirSites => {}
                    f => self.scalar_mut(*f)[i] = take(1)[0],
                }
            }
        }
        debug_assert_eq!(k, values.len());
    }

    fn scalar(&self, f: crate::stage::Field) -> &[f64] {
        use crate::stage::Field as F;
        match f {
            F::Pressure => &self.pressure,
            F::Mass => &self.mass,
            F::Enthalpy => &self.enthalpy,
            F::Temperature => &self.temperature,
            F::SolidFraction => &self.solid_fraction,
            F::Density => &self.density,
            F::R0 => &self.r0,
            F::EnthalpyRate => &self.enthalpy_rate,
            f => unreachable!("{} is not one f64 a row", f.name()),
        }
    }

    fn scalar_mut(&mut self, f: crate::stage::Field) -> &mut [f64] {
        use crate::stage::Field as F;
        match f {
            F::Pressure => &mut self.pressure,
            F::Mass => &mut self.mass,
            F::Enthalpy => &mut self.enthalpy,
            F::Temperature => &mut self.temperature,
            F::SolidFraction => &mut self.solid_fraction,
            F::Density => &mut self.density,
            F::R0 => &mut self.r0,
            F::EnthalpyRate => &mut self.enthalpy_rate,
            f => unreachable!("{} is not one f64 a row", f.name()),
        }
    }

    /// Position of row `i` as a slice of length `dim`.
    pub fn pos(&self, i: usize) -> &[f64] {
        &self.position[i * self.dim..(i + 1) * self.dim]
    }

    pub fn vel(&self, i: usize) -> &[f64] {
        &self.velocity[i * self.dim..(i + 1) * self.dim]
    }

    /// Number of rows of each kind, in [`Kind::ALL`] order.
    pub fn count_by_kind(&self) -> [usize; 4] {
        let mut c = [0; 4];
        for k in &self.kind {
            c[*k as usize] += 1;
        }
        c
    }

    /// Σ m over metal particles (fixed-order sum; 0, not −0, with no metal).
    pub fn metal_mass(&self) -> f64 {
        self.metal_mass_of(self.len())
    }

    /// [`ParticleTable::metal_mass`] over the first `n` rows (a rank's own).
    pub fn metal_mass_of(&self, n: usize) -> f64 {
        self.kind[..n]
            .iter()
            .zip(&self.mass)
            .filter(|(k, _)| k.is_metal())
            .fold(0.0, |a, (_, m)| a + m)
    }

    /// Σ m h over all particles, J (per unit depth in 2-D); fixed-order sum.
    pub fn total_energy(&self) -> f64 {
        self.total_energy_of(self.len())
    }

    /// [`ParticleTable::total_energy`] over the first `n` rows (a rank's own).
    pub fn total_energy_of(&self, n: usize) -> f64 {
        self.mass[..n]
            .iter()
            .zip(&self.enthalpy)
            .map(|(m, h)| m * h)
            .sum()
    }

    /// Σ r0^d over metal particles: the metal volume (area in 2-D).
    pub fn metal_volume(&self) -> f64 {
        self.metal_volume_of(self.len())
    }

    /// [`ParticleTable::metal_volume`] over the first `n` rows (a rank's own).
    pub fn metal_volume_of(&self, n: usize) -> f64 {
        let d = self.dim as i32;
        self.kind[..n]
            .iter()
            .zip(&self.r0)
            .filter(|(k, _)| k.is_metal())
            .map(|(_, r)| r.powi(d))
            .sum()
    }

    /// Checks that every column has the right length; used after deserialising.
    pub fn check_consistent(&self) -> Result<(), String> {
        let n = self.len();
        let cols: [(&str, usize, usize); 16] = [
            ("enthalpy_rate", self.enthalpy_rate.len(), 1),
            ("kind", self.kind.len(), 1),
            ("material", self.material.len(), 1),
            ("position", self.position.len(), self.dim),
            ("velocity", self.velocity.len(), self.dim),
            ("pressure", self.pressure.len(), 1),
            ("mass", self.mass.len(), 1),
            ("enthalpy", self.enthalpy.len(), 1),
            ("temperature", self.temperature.len(), 1),
            ("solid_fraction", self.solid_fraction.len(), 1),
            ("density", self.density.len(), 1),
            ("r0", self.r0.len(), 1),
            ("freeze_time", self.freeze_time.len(), 1),
            ("freeze_gradient", self.freeze_gradient.len(), 1),
            ("freeze_cooling_rate", self.freeze_cooling_rate.len(), 1),
            ("id", self.id.len(), 1),
        ];
        for (name, len, stride) in cols {
            if len != n * stride {
                return Err(format!(
                    "column {name} has {len} entries, expected {}",
                    n * stride
                ));
            }
        }
        if self.id.iter().any(|&id| id >= self.next_id) {
            return Err("an id is not below next_id".into());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A row is its id (u32), kind and material (a byte each), position and velocity
    /// (d f64 each), seven f64 columns, the freezing record (three f64) and dh/dt.
    #[test]
    fn a_row_takes_the_bytes_of_its_columns() {
        assert_eq!(std::mem::size_of::<Kind>(), 1);
        for d in [2, 3] {
            assert_eq!(
                ParticleTable::bytes_per_row(d),
                4 + 2 + 16 * d + 7 * 8 + 24 + 8
            );
        }
        assert_eq!(ParticleTable::bytes_per_row(3), 142);
    }
}
