//! The departure and oracle gains kept for a later run, so they are tuned once: from an earlier
//! run of the same voyages (`adapt --voyages --fixed-from DIR`, its `voyages.json`), and, for
//! one voyage, printed as the flags that give them as each fixed tune ends (docs/adapt.md).

use std::cell::Cell;
use std::path::Path;

use serde_json::Value;

use crate::app::config::{gains_flag_text, parse_gains_flag};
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

/// The gains of `--departure-gains` and `--offline-gains`, where given.
pub fn fixed_gains_flags(departure: Option<&str>, oracle: Option<&str>) -> Result<FixedGains> {
    Ok(FixedGains {
        departure: departure
            .map(|t| parse_gains_flag("--departure-gains", t))
            .transpose()?,
        oracle: oracle
            .map(|t| parse_gains_flag("--offline-gains", t))
            .transpose()?,
    })
}

/// One voyage's fixed tunes as they end: each tune's gains printed as the flag that gives them
/// (`--departure-gains`, `--offline-gains`), and kept, so that a run stopped in the oracle's
/// tune repeats the departure tune's flag in its message instead of losing minutes of tuning.
pub struct TunedAsFlags {
    known: Cell<FixedGains>,
    given: FixedGains,
}

impl TunedAsFlags {
    /// Before the fixed tunes, `given` the gains passed as flags (those are not tuned).
    pub fn new(given: FixedGains) -> Self {
        TunedAsFlags {
            known: Cell::new(given),
            given,
        }
    }

    /// Hears the gains known after a fixed tune ([`crate::experiment::adapt::Watch::tuned`]).
    pub fn hear(&self, now: &FixedGains) {
        let was = self.known.replace(*now);
        for (tune, flag, g) in as_flags(&now.added_since(&was)) {
            crate::numerics::say!(
                "adapt: {tune} tune done: {flag} {} gives these gains without tuning",
                gains_flag_text(&g)
            );
        }
    }

    /// `e`, a stop before the voyage sailed, with the flags of the tunes that had ended.
    pub fn interrupted(&self, e: Error) -> Error {
        let flags: Vec<String> = as_flags(&self.known.get().added_since(&self.given))
            .map(|(_, flag, g)| format!("{flag} {}", gains_flag_text(&g)))
            .collect();
        match e {
            Error::Interrupted { code, message } if !flags.is_empty() => Error::Interrupted {
                code,
                message: format!(
                    "{message}; the same command with {} does not tune those gains again",
                    flags.join(" ")
                ),
            },
            other => other,
        }
    }
}

/// Each gain vector `gains` holds, with its tune's name and the flag that gives it.
fn as_flags(gains: &FixedGains) -> impl Iterator<Item = (&'static str, &'static str, Gains)> {
    [
        ("departure", "--departure-gains", gains.departure),
        ("oracle", "--offline-gains", gains.oracle),
    ]
    .into_iter()
    .filter_map(|(tune, flag, g)| g.map(|g| (tune, flag, g)))
}
