//! `detune maneuver`: the standard turning circle and zig-zag trials of a ship.

use std::path::Path;

use super::print_stdout;
use crate::app::cli::ManeuverCommand;
use crate::app::config::{apply_common, maneuver_name_as_written, rate_source, CommonSettings};
use crate::app::run_folder::RunFolder;
use crate::numerics::error::{Error, Result};
use crate::numerics::fs::write_atomic;
use crate::report::csv::{maneuver_rows, write_table, MANEUVER_HEADER};
use crate::sim::maneuver::{
    turning_run, zigzag_run, ManeuverSeries, TurningOptions, ZigzagOptions,
};

/// Runs `detune maneuver turning|zigzag`.
pub fn maneuver_command(cmd: &ManeuverCommand) -> Result<()> {
    let (common, ship, json, series, table) = match cmd {
        ManeuverCommand::Turning(a) => {
            let ship = crate::scenario::load_ship(&a.common.ship, None)?;
            let mut opts = TurningOptions::for_ship(&ship);
            if let Some(rudder) = a.rudder {
                opts = opts.with_rudder(rudder);
            }
            apply_common(
                &a.common,
                CommonSettings {
                    speed_kn: &mut opts.speed_kn,
                    rudder_rate_degs: &mut opts.rudder_rate_degs,
                    dt_s: &mut opts.dt_s,
                    run_length_s: &mut opts.run_length_s,
                    propeller_rps: &mut opts.propeller_rps,
                },
            );
            let run = turning_run::<f64>(&ship, &opts)
                .map_err(|e| maneuver_name_as_written(e, "turning", &a.common))?;
            let r = &run.result;
            let l = ship.lpp;
            let table = format!(
                "{} turning circle, rudder {:+} deg at {} deg/s, {} kn, {:.4} rps ({}), dt {} s\n\
                 advance            {:9.1} m  ({:.3} L)\n\
                 transfer           {:9.1} m  ({:.3} L)\n\
                 tactical diameter  {:9.1} m  ({:.3} L)\n\
                 steady diameter    {:9.1} m  ({:.3} L)\n\
                 speed loss         {:9.1} %\n",
                ship.name,
                opts.rudder_deg,
                opts.rudder_rate_degs,
                opts.speed_kn,
                r.propeller_rps,
                rate_source(&a.common),
                opts.dt_s,
                r.advance_m,
                r.advance_m / l,
                r.transfer_m,
                r.transfer_m / l,
                r.tactical_diameter_m,
                r.tactical_diameter_m / l,
                r.steady_diameter_m,
                r.steady_diameter_m / l,
                r.speed_loss_pct
            );
            let json =
                serde_json::to_string_pretty(r).map_err(|e| Error::Runtime(e.to_string()))?;
            (&a.common, ship, json, run.series, table)
        }
        ManeuverCommand::Zigzag(a) => {
            let ship = crate::scenario::load_ship(&a.common.ship, None)?;
            let mut opts = ZigzagOptions::for_ship(&ship, a.angle);
            apply_common(
                &a.common,
                CommonSettings {
                    speed_kn: &mut opts.speed_kn,
                    rudder_rate_degs: &mut opts.rudder_rate_degs,
                    dt_s: &mut opts.dt_s,
                    run_length_s: &mut opts.run_length_s,
                    propeller_rps: &mut opts.propeller_rps,
                },
            );
            let run = zigzag_run::<f64>(&ship, &opts)
                .map_err(|e| maneuver_name_as_written(e, "zigzag", &a.common))?;
            let r = &run.result;
            let table = format!(
                "{} {}/{} zig-zag ({} first) at {} deg/s, {} kn, {:.4} rps ({}), dt {} s\n\
                 first overshoot    {:8.2} deg\n\
                 second overshoot   {:8.2} deg\n\
                 first reversal     {:8.1} s\n\
                 second reversal    {:8.1} s\n",
                ship.name,
                opts.rudder_deg.abs(),
                opts.heading_deg,
                if opts.rudder_deg > 0.0 {
                    "starboard"
                } else {
                    "port"
                },
                opts.rudder_rate_degs,
                opts.speed_kn,
                r.propeller_rps,
                rate_source(&a.common),
                opts.dt_s,
                r.first_overshoot_deg,
                r.second_overshoot_deg,
                r.first_reversal_s,
                r.second_reversal_s
            );
            let json =
                serde_json::to_string_pretty(r).map_err(|e| Error::Runtime(e.to_string()))?;
            (&a.common, ship, json, run.series, table)
        }
    };
    if let Some(dir) = &common.out {
        let folder = RunFolder::create(dir, common.force, false)?;
        write_atomic(&folder.path().join("maneuver.json"), json.as_bytes())?;
        write_series(&series, &folder.path().join("maneuver.csv"))?;
        crate::app::resume::keep_ship(folder.path(), &common.ship, &ship)?;
    }
    if common.json {
        print_stdout(&(json + "\n"))
    } else {
        print_stdout(&table)
    }
}

fn write_series(series: &ManeuverSeries, path: &Path) -> Result<()> {
    write_table(path, MANEUVER_HEADER, maneuver_rows(series, 1))
}
