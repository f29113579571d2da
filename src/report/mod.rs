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
