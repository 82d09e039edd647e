//! `fill_inflow` (design §6): metal enters through an inlet patch (a disk or a
//! rectangle in 3-D, a segment in 2-D) as layers of particles on the r0 lattice of the
//! patch, one layer each time the previous one has travelled r0 at the inlet speed,
//! inside the time window `[start, end)`.
//!
//! Volume. The patch's lattice points are chosen among the lattice offsets (centred
//! on a point or half a spacing off, per tangent axis) as the set whose count N is
//! nearest to area / r0^(d−1). The lattice rarely matches the area exactly, so the
//! particles are driven at u = v · area / (N r0^(d−1)): the emitted volume rate
//! N r0^d · u / r0 is then area × v, and the window emits
//! K = round(area v (end − start) / (N r0^d)) layers, within half a layer of
//! area × v × (end − start). Capacity for the result file is K N, known before the run.
//!
//! Nozzle. A particle stays on its prescribed path (emission point + u (t − t_k) n,
//! velocity u n) while it is within `nozzle` spacings of the patch: the jet leaves
//! the inlet at the set rate whatever the flow solver does near the inlet (creep
//! flow, for instance, has no inertia to carry a jet). Layer k is due at
//! t_k = start + k r0/u; a point waits while metal sits on it (the inlet is flooded
//! or a splash came back), and is emitted as soon as it is clear, so the volume is
//! delivered late rather than lost, and the run waits for it (`pending`). The due
//! layers, waiting points and driven particles are the stage state, so a resumed run
//! emits the same particles.
//!
//! Over ranks the stage runs on each rank's own rows (`Stage::over_own_rows`): a
//! rank drives the nozzle particles it holds, a point is blocked when any rank's
//! metal or mold is on it, and the first rank adds the new particles while every
//! rank keeps the same state and id count.
//!
//! Time step. While layers are left the stage limits Δt to C r0 / u (eq. 12 with the
//! inlet speed): before the first layer is in, the chain's Courant condition sees no
//! moving metal and would take dt_max, which moved the fast pour's first layer a
//! whole spacing in one step at r0 = 2 mm. A step may still reach the window's start.

use serde::{Deserialize, Serialize};

use mpscast_pipeline::config::KernelConfig;
use mpscast_pipeline::stage::{BuildContext, Figures, ParamError, SCENE_FIELDS};
use mpscast_pipeline::table::particle_volume;
use mpscast_pipeline::table::Particle;
use mpscast_pipeline::{Field, Kind, ParticleTable, Stage, StageError, StepContext};

/// The inlet patch.
#[derive(Clone, Debug, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Patch {
    /// A disk (3-D) of the given diameter or area; in 2-D a segment as wide as the
    /// diameter (or `area` m²/m wide).
    Disk {
        #[serde(default)]
        diameter: Option<f64>,
        #[serde(default)]
        area: Option<f64>,
    },
    /// A rectangle with sides `size` along the tangent axes (one side in 2-D), or a
    /// square of the given area.
    Rectangle {
        #[serde(default)]
        size: Option<Vec<f64>>,
        #[serde(default)]
        area: Option<f64>,
    },
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InflowParams {
    /// Name of the poured material.
    pub material: String,
    /// Centre of the patch, m.
    pub centre: Vec<f64>,
    /// Direction of the flow through the patch (normalised here); must be an axis
    /// direction, so that the patch lattice is the scene's lattice.
    pub normal: Vec<f64>,
    pub patch: Patch,
    /// Inlet speed, m/s.
    pub velocity: f64,
    /// Pour temperature, K.
    pub temperature: f64,
    /// Time window, s.
    #[serde(default)]
    pub start: f64,
    pub end: f64,
    /// Length of the driven nozzle, in r0 (default 2).
    #[serde(default = "d_nozzle")]
    pub nozzle: f64,
    /// Spacing of the poured layers, m: the case's r0 (the default) or the spacing of
    /// the region the metal joins (`regions[*].r0`).
    #[serde(default)]
    pub r0: Option<f64>,
}

fn d_nozzle() -> f64 {
    2.0
}

/// A point waits while a metal or mold particle is nearer than this × r0. On the
/// lattice the nearest neighbour is 1 r0 away, and the collision guard acts below
/// 0.5–0.8 r0 (`collision_distance`): a particle emitted closer than 0.8 r0 would be
/// inside the guard's reach from its first step, and its number density (w grows as
/// 1/r) would set a pressure spike that the solve passes on to the whole pour.
const CLEARANCE: f64 = 0.8;

pub struct FillInflow {
    material: u8,
    normal_axis: usize,
    normal_sign: f64,
    /// Patch lattice points, flat, `dim` per point.
    points: Vec<f64>,
    speed: f64,
    layers: u64,
    start: f64,
    end: f64,
    nozzle: f64,
    temperature: f64,
    r0: f64,
    area: f64,
    velocity: f64,
    dim: usize,
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct InflowState {
    /// Layers whose time has come (their points emitted or waiting).
    pub layers: u64,
    /// Particles emitted so far.
    pub particles: u64,
    /// Points (layer, point) due but not yet emitted: something sat on the inlet.
    pub waiting: Vec<(u64, usize)>,
    /// Particles still in the nozzle: id, emission time, point.
    pub driven: Vec<(u32, f64, usize)>,
    /// Most points that had to wait at once.
    pub max_waiting: u64,
}

fn bad<T>(k: &str, m: impl Into<String>) -> Result<T, ParamError> {
    Err((k.to_string(), m.into()))
}

impl FillInflow {
    pub fn build(p: InflowParams, ctx: &BuildContext) -> Result<Self, ParamError> {
        let c = ctx.config;
        let d = c.dimension;
        let r0 = p.r0.unwrap_or(c.r0);
        if mpscast_pipeline::config::spacing_ratio(r0, c.r0).is_none() {
            return bad("r0", mpscast_pipeline::config::spacing_error(r0, c.r0));
        }
        let Some(material) = c.material_index(&p.material) else {
            return bad(
                "material",
                format!(
                    "unknown material `{}` (known: {})",
                    p.material,
                    c.material_names().join(", ")
                ),
            );
        };
        if ctx.materials.get(material).melting.is_none() {
            return bad(
                "material",
                format!(
                    "`{}` has no solidus/liquidus: it is not a metal",
                    p.material
                ),
            );
        }
        if p.centre.len() != d {
            return bad("centre", format!("needs {d} coordinates"));
        }
        if p.normal.len() != d {
            return bad("normal", format!("needs {d} components"));
        }
        let nonzero: Vec<usize> = (0..d).filter(|&a| p.normal[a] != 0.0).collect();
        if nonzero.len() != 1 {
            return bad(
                "normal",
                "must point along one axis, e.g. [0, 0, -1] (the patch lattice is the scene's)",
            );
        }
        let axis = nonzero[0];
        let sign = p.normal[axis].signum();
        if !(p.velocity > 0.0 && p.velocity.is_finite()) {
            return bad("velocity", format!("must be > 0, not {}", p.velocity));
        }
        if !(p.end > p.start) {
            return bad("end", format!("must be after start ({})", p.start));
        }
        if !(p.nozzle >= 0.0) {
            return bad("nozzle", "must be >= 0");
        }
        if !(p.temperature > 0.0) {
            return bad("temperature", "must be > 0 K");
        }
        let tangents: Vec<usize> = (0..d).filter(|&a| a != axis).collect();
        // half sizes along the tangent axes and the inside test
        let (area, inside): (f64, Box<dyn Fn(&[f64]) -> bool>) = match &p.patch {
            Patch::Disk { diameter, area } => {
                let dia = match (diameter, area) {
                    (Some(dd), None) => *dd,
                    (None, Some(a)) if d == 3 => (4.0 * a / std::f64::consts::PI).sqrt(),
                    (None, Some(a)) => *a,
                    _ => return bad("patch.disk", "give exactly one of `diameter`, `area`"),
                };
                if !(dia > 0.0) {
                    return bad("patch.disk", "the size must be > 0");
                }
                let rad = 0.5 * dia;
                let a = if d == 3 {
                    std::f64::consts::PI * rad * rad
                } else {
                    dia
                };
                (
                    a,
                    Box::new(move |x: &[f64]| x.iter().map(|v| v * v).sum::<f64>() <= rad * rad),
                )
            }
            Patch::Rectangle { size, area } => {
                let s: Vec<f64> = match (size, area) {
                    (Some(s), None) => s.clone(),
                    (None, Some(a)) if d == 3 => vec![a.sqrt(); 2],
                    (None, Some(a)) => vec![*a],
                    _ => return bad("patch.rectangle", "give exactly one of `size`, `area`"),
                };
                if s.len() != d - 1 || s.iter().any(|v| !(*v > 0.0)) {
                    return bad(
                        "patch.rectangle.size",
                        format!("needs {} positive side(s)", d - 1),
                    );
                }
                let a = s.iter().product();
                (
                    a,
                    Box::new(move |x: &[f64]| {
                        x.iter().zip(&s).all(|(v, si)| v.abs() <= 0.5 * si + 1e-12)
                    }),
                )
            }
        };
        let target = area / r0.powi(d as i32 - 1);
        // candidate offsets per tangent axis: on the centre or half a spacing off
        let mut best: Option<Vec<Vec<f64>>> = None;
        for code in 0..(1usize << tangents.len()) {
            let off: Vec<f64> = (0..tangents.len())
                .map(|k| if code >> k & 1 == 1 { 0.5 } else { 0.0 })
                .collect();
            let reach = (area.sqrt().max(area) / r0).ceil() as i64 + 2;
            let mut pts = Vec::new();
            let mut idx = vec![-reach; tangents.len()];
            'grid: loop {
                let local: Vec<f64> = idx
                    .iter()
                    .zip(&off)
                    .map(|(&i, o)| (i as f64 + o) * r0)
                    .collect();
                if inside(&local) {
                    pts.push(local.clone());
                }
                for k in 0..idx.len() {
                    idx[k] += 1;
                    if idx[k] <= reach {
                        continue 'grid;
                    }
                    idx[k] = -reach;
                }
                break;
            }
            let better = match &best {
                None => true,
                Some(b) => (pts.len() as f64 - target).abs() < (b.len() as f64 - target).abs(),
            };
            if better && !pts.is_empty() {
                best = Some(pts);
            }
        }
        let Some(local) = best else {
            return bad("patch", format!("holds no lattice point at r0 = {r0}"));
        };
        let npts = local.len();
        let mut points = Vec::with_capacity(npts * d);
        for l in &local {
            let mut x = p.centre.clone();
            for (k, &a) in tangents.iter().enumerate() {
                x[a] += l[k];
            }
            points.extend_from_slice(&x);
        }
        let speed = p.velocity * area / (npts as f64 * r0.powi(d as i32 - 1));
        let layers = (area * p.velocity * (p.end - p.start)
            / (npts as f64 * particle_volume(r0, d)))
        .round()
        .max(1.0) as u64;
        Ok(FillInflow {
            material,
            normal_axis: axis,
            normal_sign: sign,
            points,
            speed,
            layers,
            start: p.start,
            end: p.end,
            nozzle: p.nozzle,
            temperature: p.temperature,
            r0,
            area,
            velocity: p.velocity,
            dim: d,
        })
    }

    fn layer_time(&self, k: u64) -> f64 {
        self.start + k as f64 * self.r0 / self.speed
    }

    /// Volume of `particles` emitted particles, m³ (m² in 2-D).
    pub fn volume(&self, particles: u64) -> f64 {
        particles as f64 * particle_volume(self.r0, self.dim)
    }

    /// The volume the window asks for: area × v × duration.
    pub fn target_volume(&self, duration: f64) -> f64 {
        self.area * self.velocity * duration
    }

    /// Where point `p` emitted at `t_emit` is at time `t`.
    fn place(&self, p: usize, t_emit: f64, t: f64, out: &mut [f64]) {
        let d = self.dim;
        out.copy_from_slice(&self.points[p * d..(p + 1) * d]);
        out[self.normal_axis] += self.normal_sign * self.speed * (t - t_emit);
    }
}

impl Stage for FillInflow {
    type State = InflowState;
    type Scratch = ();

    fn over_ranks(&self) -> bool {
        true
    }
    fn over_own_rows(&self) -> bool {
        // it adds rows, and drives its own wherever they are
        true
    }
    fn name(&self) -> &'static str {
        "fill_inflow"
    }
    fn reads(&self) -> &'static [Field] {
        // kind: the particles still driven in the nozzle, and what blocks the inlet
        &[Field::Kind, Field::Position, Field::Velocity]
    }
    fn writes(&self) -> &'static [Field] {
        // it creates particles: every field the scene sets
        SCENE_FIELDS
    }
    fn reach(&self, _kernel: &KernelConfig) -> f64 {
        // a point is emitted only with no metal or mold within the clearance
        CLEARANCE
    }
    fn spoils(&self) -> &'static [Field] {
        // metal placed where air sits
        &[Field::AirSites]
    }

    fn capacity(&self) -> usize {
        self.layers as usize * self.points.len() / self.dim
    }

    fn places(&self) -> Vec<(&'static str, Vec<f64>)> {
        // a layer is emitted on the patch's points and moves inward from there
        self.points
            .chunks_exact(self.dim)
            .map(|p| ("centre", p.to_vec()))
            .collect()
    }

    fn repeatable(&self) -> bool {
        true
    }

    fn pending(&self, s: &InflowState) -> bool {
        s.layers < self.layers || !s.waiting.is_empty()
    }

    /// The Courant condition on the inlet speed, which the chain's own condition (on
    /// the particles already in the table) cannot see before the first layer is in:
    /// Δt ≤ C r0 / v while layers are left, but a step may reach the window's start.
    fn max_dt(&self, _t: &ParticleTable, s: &InflowState, ctx: &StepContext) -> Option<f64> {
        if !self.pending(s) {
            return None;
        }
        let courant = ctx.courant * self.r0 / self.speed;
        Some(courant.max(self.start - ctx.time))
    }

    fn apply(
        &self,
        t: &mut ParticleTable,
        s: &mut InflowState,
        _scratch: &mut (),
        ctx: &StepContext,
    ) -> Result<(), StageError> {
        let d = self.dim;
        let now = ctx.time;
        let mut x = vec![0.0; d];
        let mut vel = vec![0.0; d];
        vel[self.normal_axis] = self.normal_sign * self.speed;
        // drive the particles still in the nozzle (over ranks, each rank its own)
        if !s.driven.is_empty() {
            let row: std::collections::HashMap<u32, usize> =
                t.id.iter().enumerate().map(|(i, &id)| (id, i)).collect();
            let mine = |id: u32| {
                row.get(&id)
                    .filter(|&&i| t.kind[i] == Kind::Liquid)
                    .copied()
            };
            let here: Vec<bool> = s
                .driven
                .iter()
                .map(|&(id, _, _)| mine(id).is_some())
                .collect();
            let anywhere = match ctx.ranks {
                Some(r) => r.any_each(&here),
                None => here,
            };
            let limit = self.nozzle * self.r0;
            let mut k = 0;
            s.driven.retain(|&(id, t_emit, p)| {
                k += 1;
                if !anywhere[k - 1] || self.speed * (now - t_emit) > limit {
                    return false;
                }
                if let Some(i) = mine(id) {
                    self.place(p, t_emit, now, &mut x);
                    t.position[i * d..(i + 1) * d].copy_from_slice(&x);
                    t.velocity[i * d..(i + 1) * d].copy_from_slice(&vel);
                }
                true
            });
        }
        // the points whose time has come, then those that can be emitted now
        let npts = self.points.len() / d;
        while s.layers < self.layers
            && self.layer_time(s.layers) <= now + 1e-12 * self.r0 / self.speed
        {
            for p in 0..npts {
                s.waiting.push((s.layers, p));
            }
            s.layers += 1;
        }
        if s.waiting.is_empty() {
            return Ok(());
        }
        s.max_waiting = s.max_waiting.max(s.waiting.len() as u64);
        let m = ctx.materials.get(self.material);
        // A point is emitted where its layer has got to by now, at most r0/2 past the
        // patch (a point that waited starts at the patch), and only if no metal or mold
        // particle is nearer than `clearance` r0: a particle placed on another one
        // would make the pressure solve blow up.
        let reach = CLEARANCE * self.r0;
        let near = |x: &[f64], y: &[f64]| {
            let r2: f64 = (0..d).map(|a| (y[a] - x[a]).powi(2)).sum();
            r2 < reach * reach
        };
        let waiting = std::mem::take(&mut s.waiting);
        let places: Vec<(f64, Vec<f64>)> = waiting
            .iter()
            .map(|&(k, p)| {
                let t_emit = self.layer_time(k).max(now - 0.5 * self.r0 / self.speed);
                self.place(p, t_emit, now, &mut x);
                (t_emit, x.clone())
            })
            .collect();
        // the points a particle there before this step blocks (over ranks, any
        // rank's)
        let blockers: Vec<usize> = (0..t.len()).filter(|&i| t.kind[i] != Kind::Air).collect();
        let taken: Vec<bool> = places
            .iter()
            .map(|(_, x)| blockers.iter().any(|&j| near(x, t.pos(j))))
            .collect();
        let taken = match ctx.ranks {
            Some(r) => r.any_each(&taken),
            None => taken,
        };
        // ids are the first rank's to give; the others keep count
        let first = ctx.ranks.is_none_or(|r| r.first());
        let mut emitted: Vec<Vec<f64>> = vec![];
        for (((k, p), (t_emit, x)), taken) in waiting.into_iter().zip(places).zip(taken) {
            // and those just emitted
            if taken || emitted.iter().any(|y| near(&x, y)) {
                s.waiting.push((k, p));
                continue;
            }
            let id = if first {
                t.push(Particle::at_temperature(
                    Kind::Liquid,
                    self.material,
                    m,
                    self.temperature,
                    x.clone(),
                    vel.clone(),
                    self.r0,
                ))
            } else {
                t.next_id += 1;
                t.next_id - 1
            };
            emitted.push(x);
            s.driven.push((id, t_emit, p));
            s.particles += 1;
        }
        Ok(())
    }

    fn figures(&self, s: &InflowState, _scratch: &()) -> Figures {
        let mut f = Figures::new();
        let npts = self.points.len() / self.dim;
        f.insert("patch_points".into(), npts.into());
        f.insert("inlet_speed".into(), self.speed.into());
        f.insert("layers_planned".into(), self.layers.into());
        f.insert("layers_emitted".into(), s.layers.into());
        f.insert("particles_emitted".into(), s.particles.into());
        f.insert("volume_emitted".into(), self.volume(s.particles).into());
        f.insert("points_waiting".into(), s.waiting.len().into());
        f.insert("max_points_waiting".into(), s.max_waiting.into());
        let want = self.target_volume(self.end - self.start);
        f.insert("volume_requested".into(), want.into());
        f.insert(
            "volume_error_final".into(),
            ((self.volume(self.layers * npts as u64) - want) / want).into(),
        );
        f
    }
}
