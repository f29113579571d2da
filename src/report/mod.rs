//! What a run leaves behind for a person to read (docs/model.md §9).
//!
//! [`summary`] holds the run summary (JSON and the printed table). [`plot`] draws the report
//! figures, the counterparts of the source paper's Figs. 4–8: the DE fitness curve, the
//! trajectory against the reference path, the tracking errors y_e and φ_e, the rudder angle δ
//! and the gains k0..k5. Every figure is written twice, as a PNG for slides and documents and as
//! an SVG for print, with an embedded font so the output does not depend on the fonts installed
//! on the machine.

pub mod adapt;
pub mod csv;
pub mod figures;
pub mod plot;
pub mod summary;
pub mod tune;
pub mod voyages;

use crate::experiment::paired::Paired;

/// The printed paired differences of `n` runs (voyages or seas), one line each, under their
/// heading.
pub fn paired_lines(paired: &[Paired], n: usize) -> String {
    let mut text = String::from(
        "paired J differences (negative: the first is better), 95 % bootstrap interval of the mean:\n",
    );
    for p in paired {
        text.push_str(&format!(
            "  {} - {}: mean {:+.3} [{:+.3}, {:+.3}], median {:+.3}; better on {} of {n}, worse on {}\n",
            p.controller, p.versus, p.mean, p.ci95[0], p.ci95[1], p.median, p.wins, p.losses
        ));
    }
    text
}
