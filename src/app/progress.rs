//! Progress of a DE run on stderr: an indicatif bar on a terminal, plain lines otherwise.

use std::io::IsTerminal;
use std::time::Instant;

use crate::de::{GenerationStats, Observer};

/// Progress: an indicatif bar on a terminal, plain lines otherwise (both on stderr).
pub struct Progress {
    bar: Option<indicatif::ProgressBar>,
    total: usize,
    steps_per_eval: u64,
    started: Instant,
    first_evals: Option<u64>,
}

impl Progress {
    /// A progress report of `total` generations whose candidates take `steps_per_eval`
    /// instance-steps each; `quiet_bar` prints lines even on a terminal.
    pub fn new(total: usize, steps_per_eval: u64, quiet_bar: bool) -> Self {
        let bar = (std::io::stderr().is_terminal() && !quiet_bar).then(|| {
            let bar = indicatif::ProgressBar::new(total as u64);
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "gen {pos:>3}/{len} [{bar:30}] {msg} ETA {eta}",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
                .progress_chars("=> "),
            );
            bar
        });
        Progress {
            bar,
            total,
            steps_per_eval,
            started: Instant::now(),
            first_evals: None,
        }
    }
}

/// "" for a feasible best, else " (infeasible, violation X m)": among infeasible members DE
/// keeps the smallest violation whatever its J, so a best J that rises while the violation
/// falls reads as progress only with the violation beside it.
pub fn infeasible_note(feasible: bool, violation_m: f64) -> String {
    if feasible {
        String::new()
    } else {
        format!(" (infeasible, violation {violation_m:.3} m)")
    }
}

impl Observer for Progress {
    fn stop_requested(&mut self) -> bool {
        crate::app::signals::received().is_some()
    }

    fn generation(&mut self, s: &GenerationStats) {
        let first = *self
            .first_evals
            .get_or_insert(s.evaluations - s.population as u64);
        let elapsed = self.started.elapsed().as_secs_f64().max(1e-9);
        let rate = (s.evaluations - first) as f64 / elapsed;
        let mean = s
            .mean_feasible_j
            .map_or("n/a".to_string(), |m| format!("{m:.3}"));
        let infeasible = infeasible_note(s.best_feasible, s.best_violation);
        let msg = format!(
            "best J {:.4}{infeasible} | mean J {mean} | feasible {}/{} | {:.0} evals/s ({:.2e} \
             steps/s)",
            s.best_j,
            s.feasible,
            s.population,
            rate,
            rate * self.steps_per_eval as f64
        );
        match &self.bar {
            Some(bar) => {
                bar.set_position(s.generation as u64);
                bar.set_message(msg);
            }
            None => crate::numerics::say!("gen {:>3}/{} {msg}", s.generation, self.total),
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        if let Some(bar) = &self.bar {
            bar.finish();
        }
    }
}
