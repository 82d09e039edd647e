//! The flow step's defaults for a pour. With a `fill_inflow` in the chain, each
//! option a case leaves out takes the value the shipped pour cases run with
//! (configs/al_pour_*.yaml, which say why each is there): the mixed PPE source at
//! γ 0.3, the corrected gradient, the neighbour-distribution surface test, the
//! collision guard at 0.8 r0, and creep flow from 0.05 s after the last inflow ends
//! with κ = 0.1 (2-D) or 0.025 (3-D). Without them a plain top pour blows up
//! (docs/notes.md, 2026-12-21). A case without an inflow keeps the general defaults
//! of [`super::params`].

use serde_json::{json, Map, Value};

use mpscast_pipeline::config::Config;

/// `params` with the pour defaults filled in where `c`'s chain pours and the key is
/// absent; unchanged otherwise.
pub fn with_pour_defaults(params: &Value, c: &Config) -> Value {
    let ends: Vec<f64> = c
        .stage_params("fill_inflow")
        .filter_map(|p| p.get("end").and_then(Value::as_f64))
        .collect();
    let pours = c.stage_params("fill_inflow").next().is_some();
    let Value::Object(given) = params else {
        return params.clone();
    };
    if !pours {
        return params.clone();
    }
    let mut out: Map<String, Value> = given.clone();
    let mut add = |k: &str, v: Value| {
        out.entry(k.to_string()).or_insert(v);
    };
    add("ppe_source", json!("mixed"));
    add("relaxation", json!(0.3));
    add("corrected_gradient", json!(true));
    add("surface_test", json!("neighbour_distribution"));
    add("collision_distance", json!(0.8));
    if !given.contains_key("creep") {
        if let Some(end) = ends.iter().copied().reduce(f64::max) {
            add("creep_after", json!(end + 0.05));
        }
    }
    if !given.contains_key("creep_displacement") {
        add(
            "gravity_scale",
            json!(if c.dimension == 2 { 0.1 } else { 0.025 }),
        );
    }
    Value::Object(out)
}
