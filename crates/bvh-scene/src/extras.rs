//! The lecture's parameters in glTF `extras` (schema in the crate docs).

use glam::Vec3;
use serde_json::Value;

use crate::{LectureParams, LobeForm, SceneLecture};

/// Parses a raw `extras` value into JSON; `None` when absent.
pub(crate) fn parse_raw(raw: &gltf::json::Extras) -> Result<Option<Value>, String> {
    match raw {
        None => Ok(None),
        Some(raw) => serde_json::from_str(raw.get())
            .map(Some)
            .map_err(|e| format!("extras are not valid JSON: {e}")),
    }
}

fn rgb(v: &Value, key: &str) -> Result<Vec3, String> {
    let arr = v
        .as_array()
        .filter(|a| a.len() == 3)
        .ok_or_else(|| format!("`{key}` must be an array of 3 numbers, found {v}"))?;
    let mut out = [0.0f32; 3];
    for (slot, x) in out.iter_mut().zip(arr) {
        let f = x
            .as_f64()
            .filter(|f| f.is_finite())
            .ok_or_else(|| format!("`{key}` must hold finite numbers, found {x}"))?;
        *slot = f as f32;
    }
    Ok(Vec3::from_array(out))
}

fn number(v: &Value, key: &str) -> Result<f32, String> {
    v.as_f64()
        .filter(|f| f.is_finite())
        .map(|f| f as f32)
        .ok_or_else(|| format!("`{key}` must be a finite number, found {v}"))
}

/// `extras.lecture` of a material: `{"Ka": [r,g,b], "Kd": [r,g,b], "Km": [r,g,b],
/// "s": 32.0, "lobe": "half-vector" | "mirror"}`; missing keys: colours 0, `s` 1,
/// lobe half-vector. `Ok(None)` when there is no `lecture` object.
pub(crate) fn material_lecture(extras: Option<&Value>) -> Result<Option<LectureParams>, String> {
    let Some(lecture) = extras.and_then(|e| e.get("lecture")) else {
        return Ok(None);
    };
    let obj = lecture
        .as_object()
        .ok_or_else(|| format!("`lecture` must be an object, found {lecture}"))?;
    let colour = |key: &str| obj.get(key).map_or(Ok(Vec3::ZERO), |v| rgb(v, key));
    let shininess = obj.get("s").map_or(Ok(1.0), |v| number(v, "s"))?;
    if shininess < 0.0 {
        return Err(format!("`s` must be ≥ 0, found {shininess}"));
    }
    let lobe = match obj.get("lobe") {
        None => LobeForm::HalfVector,
        Some(Value::String(s)) if s == "half-vector" => LobeForm::HalfVector,
        Some(Value::String(s)) if s == "mirror" => LobeForm::Mirror,
        Some(other) => {
            return Err(format!(
                "`lobe` must be \"half-vector\" or \"mirror\", found {other}"
            ));
        }
    };
    Ok(Some(LectureParams {
        ka: colour("Ka")?,
        kd: colour("Kd")?,
        km: colour("Km")?,
        shininess,
        lobe,
    }))
}

/// Scene-level parameters: `extras.lecture.{Ia, k}` and `extras.environment.radiance`,
/// each key taken from the scene's extras, else from the asset's.
pub(crate) fn scene_lecture(
    scene: Option<&Value>,
    asset: Option<&Value>,
) -> Result<SceneLecture, (String, String)> {
    let pick = |section: &str, key: &str| -> Option<(&'static str, &Value)> {
        scene
            .and_then(|e| e.get(section))
            .and_then(|s| s.get(key))
            .map(|v| ("scene", v))
            .or_else(|| {
                asset
                    .and_then(|e| e.get(section))
                    .and_then(|s| s.get(key))
                    .map(|v| ("asset", v))
            })
    };
    for (who, extras) in [("scene", scene), ("asset", asset)] {
        for section in ["lecture", "environment"] {
            if let Some(v) = extras.and_then(|e| e.get(section))
                && !v.is_object()
            {
                return Err((
                    who.to_string(),
                    format!("`{section}` must be an object, found {v}"),
                ));
            }
        }
    }
    let ambient = match pick("lecture", "Ia") {
        Some((who, v)) => Some(rgb(v, "Ia").map_err(|m| (who.to_string(), m))?),
        None => None,
    };
    let attenuation_k = match pick("lecture", "k") {
        Some((who, v)) => {
            let k = number(v, "k").map_err(|m| (who.to_string(), m))?;
            if k < 0.0 {
                return Err((who.to_string(), format!("`k` must be ≥ 0, found {k}")));
            }
            Some(k)
        }
        None => None,
    };
    let env_radiance = match pick("environment", "radiance") {
        Some((who, v)) => Some(rgb(v, "radiance").map_err(|m| (who.to_string(), m))?),
        None => None,
    };
    Ok(SceneLecture {
        ambient,
        attenuation_k,
        env_radiance,
    })
}
