//! Material presets: `materials: {tin: {preset: Sn}}` takes a table's values, and
//! any key given beside `preset` replaces the preset's. The values and their
//! standing are those of docs/casting_facts.md: §2.1 (Sn, with Hirata's densities),
//! §2.2 (Al, near-melting values), §2.3 (sand, grey iron, air at 300 K); the others
//! (A356, low-carbon steel, H13) are standard handbook values, "[M]" in that file's
//! terms: check them before relying on them.

use serde_json::{json, Value};

/// The presets' names, as a case writes them.
pub const NAMES: &[&str] = &[
    "Sn",
    "Al",
    "A356",
    "grey_iron",
    "steel",
    "H13",
    "sand",
    "air",
];

/// The keys of preset `name`, or None if there is no such preset.
pub fn preset(name: &str) -> Option<Value> {
    Some(match name {
        // §2.1: densities as Hirata's review; k, c near the melting point [M]
        "Sn" => json!({
            "density": {"liquid": 6957, "solid": 7157},
            "conductivity": {"liquid": 30, "solid": 60},
            "specific_heat": {"liquid": 250, "solid": 240},
            "latent_heat": 59200,
            "solidus": 505.08, "liquidus": 505.08,
            "viscosity": 1.9e-3
        }),
        // §2.2: at the melting point, ρ_l from Assael 2006, ρ_s ≈ 2550 near T_m
        "Al" => json!({
            "density": {"liquid": 2377, "solid": 2550},
            "conductivity": {"liquid": 92, "solid": 210},
            "specific_heat": {"liquid": 1180, "solid": 1200},
            "latent_heat": 396000,
            "solidus": 933.47, "liquidus": 933.47,
            "viscosity": 1.3e-3
        }),
        // Al-7Si-0.3Mg: liquidus 615 °C, solidus 555 °C, L 389 kJ/kg [M]
        "A356" => json!({
            "density": {"liquid": 2400, "solid": 2620},
            "conductivity": {"liquid": 80, "solid": 150},
            "specific_heat": {"liquid": 1170, "solid": 1080},
            "latent_heat": 389000,
            "solidus": 828.15, "liquidus": 888.15,
            "viscosity": 1.4e-3
        }),
        // §2.3: as a mold or chill (no melting in a casting's range)
        "grey_iron" => json!({
            "density": 7200, "conductivity": 50, "specific_heat": 500
        }),
        // low-carbon steel (AISI 1010) as a mold or chill, room temperature [M]
        "steel" => json!({
            "density": 7850, "conductivity": 52, "specific_heat": 470
        }),
        // H13 hot-work tool steel, a die material, at about 200 °C [M]
        "H13" => json!({
            "density": 7800, "conductivity": 28.6, "specific_heat": 460
        }),
        // §2.3: dry silica sand, textbook
        "sand" => json!({
            "density": 1600, "conductivity": 0.52, "specific_heat": 1170
        }),
        // §2.3: air at 300 K
        "air" => json!({
            "density": 1.161, "conductivity": 0.0263, "specific_heat": 1007,
            "viscosity": 1.85e-5
        }),
        _ => return None,
    })
}

/// Replaces each `preset` key under `materials` by the preset's keys that the
/// material does not give itself. Errors are (key path, message).
pub fn expand(tree: &mut Value) -> Result<(), (String, String)> {
    let Some(materials) = tree.get_mut("materials").and_then(Value::as_object_mut) else {
        return Ok(());
    };
    for (name, m) in materials.iter_mut() {
        let Some(obj) = m.as_object_mut() else {
            continue;
        };
        let Some(p) = obj.remove("preset") else {
            continue;
        };
        let key = format!("materials.{name}.preset");
        let Some(pname) = p.as_str() else {
            return Err((
                key,
                format!("must be the name of a preset ({})", NAMES.join(", ")),
            ));
        };
        let Some(Value::Object(values)) = preset(pname) else {
            return Err((
                key,
                format!("unknown preset `{pname}` (presets: {})", NAMES.join(", ")),
            ));
        };
        for (k, v) in values {
            obj.entry(k).or_insert(v);
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_preset_loads_as_a_material() {
        for n in NAMES {
            let v = preset(n).unwrap();
            let m: crate::config::MaterialSpec =
                serde_json::from_value(v).unwrap_or_else(|e| panic!("{n}: {e}"));
            assert!(m.latent_heat >= 0.0, "{n}");
        }
    }

    #[test]
    fn a_key_beside_the_preset_wins() {
        let mut t = json!({"materials": {"tin": {"preset": "Sn", "latent_heat": 1.0}}});
        expand(&mut t).unwrap();
        assert_eq!(t["materials"]["tin"]["latent_heat"], 1.0);
        assert_eq!(t["materials"]["tin"]["solidus"], 505.08);
        assert!(t["materials"]["tin"].get("preset").is_none());
        let mut bad = json!({"materials": {"x": {"preset": "Snn"}}});
        let (k, m) = expand(&mut bad).unwrap_err();
        assert_eq!(k, "materials.x.preset");
        assert!(
            m.contains("unknown preset `Snn`") && m.contains("A356"),
            "{m}"
        );
    }
}
