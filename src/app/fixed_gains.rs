//! `adapt --voyages --fixed-from DIR`: the departure and oracle gains of an earlier run of the
//! same voyages, read back from its `voyages.json`, so a sweep of the re-tuning settings tunes
//! them once (docs/adapt.md).

use std::path::Path;

use serde_json::Value;

use crate::de::DeSettings;
use crate::experiment::adapt::{AdaptSettings, FixedGains};
use crate::model::control::Gains;
use crate::numerics::error::{Error, Result};
use crate::scenario::ensemble::EnsembleSpec;
use crate::scenario::voyages::VoyagesSpec;

fn json<T: serde::Serialize>(v: &T) -> Value {
    serde_json::to_value(v).unwrap_or(Value::Null)
}

/// Each voyage's departure and oracle gains from the `voyages.json` in `dir`, refused unless
/// that run drew the same voyages with the same model error and tuned them with the same budget.
pub fn fixed_from(
    dir: &Path,
    voyages: &VoyagesSpec,
    departure: &EnsembleSpec,
    settings: &AdaptSettings,
    offline_de: &DeSettings,
) -> Result<Vec<FixedGains>> {
    let path = dir.join("voyages.json");
    let refuse = |why: String| Error::field("--fixed-from", dir.display(), why);
    let text = std::fs::read_to_string(&path)
        .map_err(|e| refuse(format!("a run folder with voyages.json ({e})")))?;
    let earlier: Value = serde_json::from_str(&text)
        .map_err(|e| refuse(format!("a readable voyages.json ({e})")))?;
    let expected = [
        ("voyages", json(voyages)),
        ("departure", json(departure)),
        ("offline_de", json(offline_de)),
        ("settings.model_mismatch", json(&settings.model_mismatch)),
        ("settings.de.seed", json(&settings.de.seed)),
    ];
    for (key, want) in expected {
        let got = key.split('.').fold(&earlier, |v, k| &v[k]);
        if *got != want {
            return Err(refuse(format!(
                "a run of the same voyages: its {key} differs ({got} there, {want} here)"
            )));
        }
    }
    let mut fixed = vec![FixedGains::default(); voyages.count];
    for o in earlier["outcomes"].as_array().into_iter().flatten() {
        let gains = |k: &str| -> Option<Gains> {
            let v: Vec<f64> = o[k].as_array()?.iter().filter_map(Value::as_f64).collect();
            Some(Gains(v.try_into().ok()?))
        };
        let index = o["index"].as_u64().and_then(|i| usize::try_from(i).ok());
        if let (Some(i), Some(d), Some(a)) =
            (index, gains("departure_gains"), gains("oracle_gains"))
        {
            if let Some(slot) = fixed.get_mut(i) {
                *slot = FixedGains {
                    departure: Some(d),
                    oracle: Some(a),
                };
            }
        }
    }
    Ok(fixed)
}
