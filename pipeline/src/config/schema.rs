//! The YAML case schema (design §1, §8). All quantities are SI: m, s, kg, K, W, J, Pa.
//! Unknown keys are refused everywhere (`deny_unknown_fields`).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::table::Kind;

/// A whole case.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// Free text naming the case (written to the result).
    #[serde(default)]
    pub name: String,
    /// 2 or 3. The vertical axis is the last one (y in 2-D, z in 3-D).
    pub dimension: usize,
    /// Particle spacing at creation, m.
    pub r0: f64,
    /// Gravity vector, m/s²; default (0, −9.81) or (0, 0, −9.81).
    #[serde(default)]
    pub gravity: Option<Vec<f64>>,
    #[serde(default)]
    pub kernel: KernelConfig,
    /// Materials by name; a material's index is its rank in name order.
    pub materials: BTreeMap<String, MaterialSpec>,
    /// Interface thermal resistances between pairs of materials, m²K/W.
    #[serde(default)]
    pub interfaces: Vec<InterfaceSpec>,
    /// Regions filled on the r0 lattice (or a coarser one, `regions[*].r0`); a lattice
    /// point belongs to at most one.
    pub regions: Vec<RegionSpec>,
    /// The box the particles live in (default: the regions' bounding box widened by
    /// 4 r0) and what happens to one that leaves it.
    #[serde(default)]
    pub domain: Option<DomainSpec>,
    pub time: TimeConfig,
    /// The stage chain, in order: a list of one-key maps `- stage_name: {params}`.
    pub stages: Vec<BTreeMap<String, serde_json::Value>>,
    pub output: OutputConfig,
    #[serde(default)]
    pub checkpoint: CheckpointConfig,
    /// Thermocouples: points where the temperature and solid fraction are sampled
    /// (every step, or every `output.probes_every` seconds).
    #[serde(default)]
    pub probes: Vec<ProbeSpec>,
}

/// One probe point.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ProbeSpec {
    /// Its label in the result and the CSV (letters, digits, `_`, `-`).
    pub name: String,
    /// Where it is, m.
    pub at: Vec<f64>,
}

/// MPS kernel choices (design §2).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct KernelConfig {
    #[serde(default)]
    pub weight: WeightKind,
    /// re/r0 for number density and gradient.
    #[serde(default = "default_re_pnd")]
    pub re_pnd: f64,
    /// re/r0 for the Laplacian (viscosity and heat).
    #[serde(default = "default_re_laplacian")]
    pub re_laplacian: f64,
}

fn default_re_pnd() -> f64 {
    2.1
}
fn default_re_laplacian() -> f64 {
    4.0
}

impl Default for KernelConfig {
    fn default() -> Self {
        KernelConfig {
            weight: WeightKind::default(),
            re_pnd: default_re_pnd(),
            re_laplacian: default_re_laplacian(),
        }
    }
}

/// Weight function: the article's eq. (1) or eq. (2).
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum WeightKind {
    #[default]
    Mps,
    Spline,
}

/// A property that may differ between the liquid and the solid phase.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum PhaseValue {
    Same(f64),
    Phases { liquid: f64, solid: f64 },
}

impl PhaseValue {
    pub fn liquid(&self) -> f64 {
        match *self {
            PhaseValue::Same(v) => v,
            PhaseValue::Phases { liquid, .. } => liquid,
        }
    }
    pub fn solid(&self) -> f64 {
        match *self {
            PhaseValue::Same(v) => v,
            PhaseValue::Phases { solid, .. } => solid,
        }
    }
}

/// Material data. A material without `solidus`/`liquidus` never changes phase
/// (mold, air) and uses its `solid` values if phase values are given.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MaterialSpec {
    /// kg/m³.
    pub density: PhaseValue,
    /// W/(m K).
    pub conductivity: PhaseValue,
    /// J/(kg K).
    pub specific_heat: PhaseValue,
    /// J/kg.
    #[serde(default)]
    pub latent_heat: f64,
    /// K; a pure metal has solidus = liquidus.
    #[serde(default)]
    pub solidus: Option<f64>,
    #[serde(default)]
    pub liquidus: Option<f64>,
    /// Solid fraction against temperature inside the freezing range, as
    /// `[[T, f_s], ...]` with T rising; default linear from 1 at solidus to 0 at liquidus.
    #[serde(default)]
    pub freezing_curve: Option<Vec<[f64; 2]>>,
    /// Dynamic viscosity of the liquid, Pa s.
    #[serde(default)]
    pub viscosity: Option<f64>,
    /// Linear thermal expansion coefficient per phase, 1/K (default 0).
    #[serde(default)]
    pub thermal_expansion: Option<PhaseValue>,
    /// Temperature at which `density` holds when `thermal_expansion` is set, K
    /// (default: the solidus for the solid, the liquidus for the liquid).
    #[serde(default)]
    pub expansion_reference: Option<f64>,
}

/// R between two materials, m²K/W (0 inside one material).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct InterfaceSpec {
    pub between: [String; 2],
    pub resistance: f64,
}

/// A region of particles of one material and kind.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RegionSpec {
    #[serde(default)]
    pub name: Option<String>,
    pub material: String,
    pub kind: Kind,
    /// Initial temperature, K.
    pub temperature: f64,
    /// Initial velocity, m/s (default 0).
    #[serde(default)]
    pub velocity: Option<Vec<f64>>,
    /// The region's particle spacing, m: the case's `r0` (the default) times 1, 2, 4
    /// or 8. Where a coarse block of the region would overlap another region it is
    /// split into smaller particles down to `r0`, so the regions tile the space as on
    /// the `r0` lattice.
    #[serde(default)]
    pub r0: Option<f64>,
    /// With a coarse `r0`, the thickness of the mold next to metal, air and a shell's
    /// cavity that keeps the case's `r0`, m. Default: the reach of a particle of twice
    /// the case's spacing, 2 c_k r0 (the least that keeps every moving particle's
    /// neighbours at its own spacing). A thicker layer carries more of the mold's
    /// temperature gradient at the fine spacing.
    #[serde(default)]
    pub wall_layer: Option<f64>,
    pub shape: Shape,
}

/// The largest ratio between a region's spacing and the case's `r0`.
pub const MAX_SPACING_RATIO: u32 = 8;

impl RegionSpec {
    /// The region's spacing as a multiple of the case's `r0` (1 when unset; `None` when
    /// it is not a power of two up to [`MAX_SPACING_RATIO`]).
    pub fn spacing_ratio(&self, case_r0: f64) -> Option<u32> {
        self.r0.map_or(Some(1), |r| spacing_ratio(r, case_r0))
    }
}

/// `r0 / case_r0` when it is 1, 2, 4 or 8 (to 1e-9), else `None`: the spacings a
/// region, an inlet or re-seeded air may have.
pub fn spacing_ratio(r0: f64, case_r0: f64) -> Option<u32> {
    let q = r0 / case_r0;
    let n = q.round();
    let ok = (1.0..=MAX_SPACING_RATIO as f64).contains(&n)
        && (q - n).abs() <= 1e-9 * n
        && (n as u32).is_power_of_two();
    ok.then_some(n as u32)
}

/// The message for a spacing that is not one of [`spacing_ratio`]'s.
pub fn spacing_error(r0: f64, case_r0: f64) -> String {
    format!(
        "must be the case's r0 ({case_r0}) times 1, 2, 4 or 8, not {r0}: the case's r0 is \
         the finest spacing"
    )
}

/// Axis-aligned box `[min, max)` per axis.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BoxSpec {
    pub min: Vec<f64>,
    pub max: Vec<f64>,
}

/// The domain: a box and what becomes of a particle that leaves it.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct DomainSpec {
    pub min: Vec<f64>,
    pub max: Vec<f64>,
    #[serde(default)]
    pub on_exit: OnExit,
}

impl DomainSpec {
    pub fn bounds(&self) -> BoxSpec {
        BoxSpec {
            min: self.min.clone(),
            max: self.max.clone(),
        }
    }
}

/// What becomes of a (non-air) particle that leaves the domain.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum OnExit {
    /// The run stops with a diagnosis (a casting's metal has nowhere to go).
    #[default]
    Stop,
    /// The particle is deleted at the end of the step, counted with its mass in the
    /// log and the summary (spray over a tank wall).
    Remove,
}

/// Geometry primitives. Cylinders stand on the vertical axis (the last one); in 2-D a
/// cylinder is its vertical mid-section, a rectangle of width 2 × radius.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Shape {
    Box {
        min: Vec<f64>,
        max: Vec<f64>,
    },
    /// The walls around the cavity `[min, max)`, `thickness` thick; `open_top` leaves
    /// out the wall above the cavity.
    BoxShell {
        min: Vec<f64>,
        max: Vec<f64>,
        thickness: f64,
        #[serde(default)]
        open_top: bool,
    },
    /// `base` is the centre of the bottom face.
    Cylinder {
        base: Vec<f64>,
        radius: f64,
        height: f64,
    },
    /// Walls around the cylindrical cavity (`base`, `radius`, `height`): a side wall
    /// and a bottom, `thickness` thick; `open_top` leaves out the lid.
    CylindricalShell {
        base: Vec<f64>,
        radius: f64,
        height: f64,
        thickness: f64,
        #[serde(default)]
        open_top: bool,
    },
}

/// Time control (design §3, eq. 12).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TimeConfig {
    /// Simulated end time, s.
    pub end: f64,
    /// Courant number C_n in Δt ≤ C_n r0/|u|max.
    #[serde(default = "default_courant")]
    pub courant: f64,
    /// Largest Δt, s.
    pub dt_max: f64,
    /// Δt below this stops the run as unstable, s.
    #[serde(default = "default_dt_min")]
    pub dt_min: f64,
    /// End the run as soon as every metal particle is solid (and no stage, such as
    /// an inflow, has work pending); `end` is then a limit.
    #[serde(default)]
    pub until_solid: bool,
    /// Stop after this many steps (for tries and restart tests).
    #[serde(default)]
    pub max_steps: Option<u64>,
}

fn default_courant() -> f64 {
    0.2
}
fn default_dt_min() -> f64 {
    1e-9
}

/// Result formats.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq, Hash)]
#[serde(rename_all = "snake_case")]
pub enum Format {
    Netcdf,
    Vtu,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct OutputConfig {
    /// Simulated seconds between frames (the first frame is the initial state).
    pub every: f64,
    #[serde(default = "default_formats")]
    pub format: Vec<Format>,
    /// Simulated seconds between probe samples (default: every step).
    #[serde(default)]
    pub probes_every: Option<f64>,
}

fn default_formats() -> Vec<Format> {
    vec![Format::Netcdf]
}

#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CheckpointConfig {
    /// Write a checkpoint every this many steps.
    #[serde(default)]
    pub every_steps: Option<u64>,
    /// Write a checkpoint every this many simulated seconds.
    #[serde(default)]
    pub every_time: Option<f64>,
}

impl Config {
    /// Gravity with its default filled in.
    pub fn gravity(&self) -> Vec<f64> {
        match &self.gravity {
            Some(g) => g.clone(),
            None => {
                let mut g = vec![0.0; self.dimension];
                g[self.dimension - 1] = -9.81;
                g
            }
        }
    }

    /// Material names in index order.
    /// The parameter maps of the chain's stages named `name`, in chain order.
    pub fn stage_params<'a>(
        &'a self,
        name: &'a str,
    ) -> impl Iterator<Item = &'a serde_json::Value> {
        self.stages.iter().filter_map(move |s| s.get(name))
    }

    pub fn material_names(&self) -> Vec<&str> {
        self.materials.keys().map(String::as_str).collect()
    }

    pub fn material_index(&self, name: &str) -> Option<u8> {
        self.materials
            .keys()
            .position(|k| k == name)
            .map(|i| i as u8)
    }

    /// Name and parameters of each stage, in chain order (validated to one key each).
    pub fn stage_list(&self) -> Vec<(&str, &serde_json::Value)> {
        self.stages
            .iter()
            .filter_map(|m| m.iter().next().map(|(k, v)| (k.as_str(), v)))
            .collect()
    }
}
