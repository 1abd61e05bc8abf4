//! `beadscope geometry`.

use beadscope::layer::bead_geometry::{
    deposited_area_mm2, model_error_pct, MeasuredProfile, Profile, FLAT_STEP_OVER, PROFILES, TANGENT_STEP_OVER,
};
use serde_json::{json, Map, Value};

use super::GeometryArgs;

/// Prints the chapter 3 models for the given parameters as JSON.
pub fn run(args: &GeometryArgs) -> anyhow::Result<()> {
    for (name, v) in [("--wfs-m-min", args.wfs_m_min), ("--ts-mm-s", args.ts_mm_s), ("--wire-mm", args.wire_mm)] {
        anyhow::ensure!(v > 0.0 && v.is_finite(), "{name} {v}: must be a positive number");
    }
    anyhow::ensure!(
        args.efficiency > 0.0 && args.efficiency <= 1.0,
        "--efficiency {}: must be in (0, 1]",
        args.efficiency
    );
    if let Some(w) = args.width_mm {
        anyhow::ensure!(w > 0.0 && w.is_finite(), "--width-mm {w}: must be a positive number");
    }
    let area = deposited_area_mm2(args.wfs_m_min, args.ts_mm_s, args.wire_mm, args.efficiency);
    let mut out = Map::new();
    out.insert(
        "inputs".into(),
        json!({"wfs_m_min": args.wfs_m_min, "ts_mm_s": args.ts_mm_s, "wire_mm": args.wire_mm, "efficiency": args.efficiency, "width_mm": args.width_mm}),
    );
    out.insert("deposited_area_mm2".into(), json!(area));
    let profile = args.profile.as_deref().map(MeasuredProfile::read_csv).transpose()?;
    // The width for the models: given, else the measured profile's.
    let width = args.width_mm.or(profile.as_ref().map(|p| p.width_mm));
    if let Some(w) = width {
        let mut models = Map::new();
        for p in PROFILES {
            let h = p.height_for_area(w, area);
            let name = serde_json::to_value(p)?.as_str().unwrap_or_default().to_string();
            models.insert(
                name,
                json!({
                    "height_mm": h,
                    "area_mm2": h.map(|h| p.area_mm2(w, h)),
                    "lambda": h.map(|h| w / h),
                }),
            );
        }
        out.insert("width_mm".into(), json!(w));
        out.insert("models".into(), Value::Object(models));
        out.insert(
            "step_over_mm".into(),
            json!({"flat_overlapping": FLAT_STEP_OVER * w, "tangent_overlapping": TANGENT_STEP_OVER * w}),
        );
    }
    if let Some(m) = &profile {
        let mut errors = Map::new();
        for p in PROFILES {
            let name = serde_json::to_value(p)?.as_str().unwrap_or_default().to_string();
            let predicted = Profile::area_mm2(p, m.width_mm, m.height_mm);
            errors.insert(name, json!({"area_mm2": predicted, "error_pct": model_error_pct(predicted, m.area_mm2)}));
        }
        out.insert(
            "profile".into(),
            json!({"width_mm": m.width_mm, "height_mm": m.height_mm, "area_mm2": m.area_mm2, "lambda": m.width_mm / m.height_mm, "models": errors}),
        );
    }
    println!("{}", serde_json::to_string_pretty(&Value::Object(out))?);
    Ok(())
}
