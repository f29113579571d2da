//! A run of voyages continued from the report of an earlier run of the same voyages: one that
//! was stopped part-way, or one of fewer voyages (voyage i does not depend on the count). The
//! finished voyages are reported as they are and only the others sail, so the report equals
//! that of one run never stopped, the wall times aside (docs/model.md §8.8). `adapt --resume
//! DIR` reads the report from its folder; Python's `voyages(finished=…)` from a notebook.

use serde_json::Value;

use super::{summarise, VoyagesInputs, VoyagesRecord, VoyagesReport};
use crate::eval::backend::kind_of;
use crate::eval::Backend;
use crate::experiment::adapt::AdaptSettings;
use crate::scenario::voyages::VoyagesSpec;
use crate::scenario::Scenario;

impl VoyagesRecord {
    /// Reads the JSON text of the report `what` names (`voyages.json`, "the report"), checking
    /// its outcomes ([`VoyagesRecord::check_outcomes`]); the error is the reason, for the caller to
    /// name its field or file with.
    pub fn parse(text: &str, what: &str) -> Result<Self, String> {
        let was: VoyagesRecord =
            serde_json::from_str(text).map_err(|e| format!("a readable {what} ({e})"))?;
        was.check_outcomes(what)?;
        Ok(was)
    }

    /// Every finished voyage must be one of the run's, once, with the DE seed its index gives.
    pub fn check_outcomes(&self, what: &str) -> Result<(), String> {
        let mut seen = vec![false; self.voyages.count];
        for o in &self.outcomes {
            let seed = self.settings.de.seed.wrapping_add(o.index as u64);
            match seen.get_mut(o.index) {
                Some(s) if !*s && o.de_seed == seed => *s = true,
                _ => {
                    return Err(format!(
                        "a {what} of this run's voyages: voyage {} is not one of its {} (or \
                         comes twice, or has another seed)",
                        o.index, self.voyages.count
                    ))
                }
            }
        }
        Ok(())
    }

    /// The kind of backend the finished voyages re-tuned on (`cpu-f64`, `gpu`, ...).
    pub fn backend_kind(&self) -> &str {
        kind_of(&self.backend)
    }

    /// False for a report written before reports recorded their backend
    /// ([`super::UNRECORDED_BACKEND`]): a continuation cannot check the backend it is given.
    pub fn backend_recorded(&self) -> bool {
        self.backend != super::UNRECORDED_BACKEND
    }

    /// The backend the voyages left re-tune on when `asked` is asked for, so that one report
    /// never mixes two precisions: for [`Backend::Auto`] the kind the finished voyages
    /// re-tuned on; otherwise `asked`, which must be that kind, unless the report records none
    /// (then it cannot be checked). Each face words the refusal for its own flag or argument.
    pub fn backend_to_continue_on(&self, asked: Backend) -> Result<Backend, BackendRefusal> {
        let kind = self.backend_kind();
        if asked == Backend::Auto {
            return match kind.parse::<Backend>() {
                Ok(recorded) if self.backend_recorded() && recorded != Backend::Auto => {
                    Ok(recorded)
                }
                _ => Err(BackendRefusal::Unnamed),
            };
        }
        if self.backend_recorded() && asked.name() != kind {
            return Err(BackendRefusal::OtherKind {
                recorded: kind.to_string(),
            });
        }
        Ok(asked)
    }
}

/// Why a continued run cannot re-tune on the backend asked for.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum BackendRefusal {
    /// `auto` was asked and the report names no backend kind to take (one written before
    /// reports recorded it, or a description without a kind): the caller must name one.
    Unnamed,
    /// Another kind than the one the finished voyages re-tuned on.
    OtherKind {
        /// The recorded kind (`cpu-f64`, ...).
        recorded: String,
    },
}

impl VoyagesInputs {
    /// These inputs continuing the run `was` records: its finished voyages are kept, not
    /// sailed again. `was` must be a run of these voyages (a count up to this one's), with
    /// the same departure seas, re-tuning settings (the thread count aside) and fixed tunes'
    /// budget, on the same kind of backend, so that no voyage of the report was sailed another
    /// way; `Backend::Auto` takes the recorded kind. The error is the reason, naming the first
    /// setting that differs.
    pub fn continuing(mut self, was: VoyagesRecord) -> Result<Self, String> {
        if was.voyages.count > self.voyages.count {
            return Err(format!(
                "a run of at most this run's {} voyages (it has {}: a run is extended, never \
                 cut short)",
                self.voyages.count, was.voyages.count
            ));
        }
        let spec = VoyagesSpec {
            count: self.voyages.count,
            ..was.voyages.clone()
        };
        let settings = AdaptSettings {
            threads: self.settings.threads,
            ..was.settings.clone()
        };
        differs("voyages", &spec, &self.voyages)?;
        differs("departure", &was.departure, &self.departure)?;
        differs("settings", &settings, &self.settings)?;
        differs("offline_de", &was.offline_de, &self.offline_de)?;
        self.backend = match was.backend_to_continue_on(self.backend) {
            Ok(backend) => backend,
            Err(BackendRefusal::Unnamed) => {
                return Err(format!(
                    "a report that records the backend its voyages re-tuned on, or a backend \
                     named for the voyages left: this report's is {}",
                    was.backend
                ))
            }
            Err(BackendRefusal::OtherKind { recorded }) => {
                return Err(format!(
                    "a run on this run's backend: its voyages re-tuned on {recorded}, and {} \
                     would give the voyages left another precision",
                    self.backend.name()
                ))
            }
        };
        was.check_outcomes("report")?;
        // Gains given for a voyage must be those it finished with.
        for o in &was.outcomes {
            let given = self.fixed.get(o.index);
            let departure = given.and_then(|f| f.departure);
            let oracle = given.and_then(|f| f.oracle);
            if departure.is_some_and(|g| g != o.departure_gains)
                || oracle.is_some_and(|g| g != o.oracle_gains)
            {
                return Err(format!(
                    "a run that sailed with the fixed gains given: voyage {} finished with \
                     other departure or oracle gains",
                    o.index
                ));
            }
        }
        self.finished = was.outcomes;
        Ok(self)
    }

    /// The voyages still to sail, drawn around `sc`, in [`VoyagesInputs::to_sail`] order:
    /// what their horizons are made for.
    pub fn left_to_sail(&self, sc: &Scenario) -> crate::numerics::error::Result<Vec<Scenario>> {
        let drawn = self.voyages.draw(sc, &self.departure)?;
        Ok(self.to_sail().iter().map(|&i| drawn[i].clone()).collect())
    }
}

/// The reason `was` and `now` (the table `table` of two runs) cannot be one run, naming the
/// first field that differs, or nothing when they are equal.
fn differs<T: serde::Serialize + PartialEq>(table: &str, was: &T, now: &T) -> Result<(), String> {
    if was == now {
        return Ok(());
    }
    let (a, b) = (
        serde_json::to_value(was).unwrap_or(Value::Null),
        serde_json::to_value(now).unwrap_or(Value::Null),
    );
    let (field, a, b) = first_difference(table.to_string(), &a, &b);
    Err(format!(
        "a run of the same voyages: its {field} is {a}, this run's {b}"
    ))
}

/// The path of the first value where `a` and `b` differ, with the two values there.
fn first_difference(path: String, a: &Value, b: &Value) -> (String, Value, Value) {
    if let (Value::Object(x), Value::Object(y)) = (a, b) {
        for (key, va) in x {
            let vb = y.get(key).unwrap_or(&Value::Null);
            if va != vb {
                return first_difference(format!("{path}.{key}"), va, vb);
            }
        }
    }
    (path, a.clone(), b.clone())
}

/// Where a continued run's re-tunes ran: `now` where the finished voyages ran there too, else
/// both, so that the report says its voyages were sailed in two goes.
pub fn resumed_backend(was: &str, now: String) -> String {
    if was == now {
        now
    } else {
        format!("{was}; resumed on {now}")
    }
}

impl VoyagesInputs {
    /// The report of a continued run with no voyage left to sail: the finished ones', on the
    /// backend `was` they ran on.
    pub fn finished_report(&self, was: String) -> crate::numerics::error::Result<VoyagesReport> {
        summarise(
            &self.voyages,
            &self.departure,
            &self.fleet(),
            was,
            vec![self.finished_share()],
        )
    }
}
