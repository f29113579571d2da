//! The device check's choice of kernel defaults (`scripts/device-choose.awk`, the rule of
//! docs/gpu.md §Workgroup size) and the per-vendor table it feeds
//! (`detune::eval::gpu::vendor::MEASURED_WORKGROUPS`). No GPU needed.

use std::path::Path;

use detune::eval::gpu::vendor::{MeasuredWorkgroup, MEASURED_WORKGROUPS};

/// One row of workgroups.txt as `scripts/device-check.sh` writes it: the label, then a `gpu`
/// row of `detune bench`'s table (rate, spread and the kernel's own rate where timed).
fn row(label: &str, wall: f64, spread_pct: f64, kernel: Option<f64>) -> String {
    let kernel = kernel.map_or("-".to_string(), |k| format!("{k:.3e}"));
    format!(
        "{label}: gpu          65536     1  16    300   {wall:.3e}    0.0200 {spread_pct:>5.1}%    \
         0.050  900.00   40.0%   900.0       -    120.0 {kernel:>11}\n"
    )
}

/// What the choice rule prints for `rows`; `None` (noted) where there is no awk.
fn choose(rows: &str) -> Option<String> {
    choose_for(rows, &[])
}

/// As [`choose`] with awk variables (`vendor=4318`) set.
fn choose_for(rows: &str, variables: &[&str]) -> Option<String> {
    static CALLS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let call = CALLS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let dir = crate::common::temp_dir(&format!("device-choose-{call}"));
    let file = dir.join("workgroups.txt");
    std::fs::write(&file, rows).expect("write rows");
    let script = crate::common::repo_root().join("scripts/device-choose.awk");
    let mut awk = std::process::Command::new("awk");
    for v in variables {
        awk.arg("-v").arg(v);
    }
    let out = match awk.arg("-f").arg(&script).arg(&file).output() {
        Ok(out) => out,
        Err(e) => {
            crate::common::note(&format!("no awk ({e}): the choice rule is not run"));
            return None;
        }
    };
    let _ = std::fs::remove_dir_all(&dir);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    Some(String::from_utf8(out.stdout).expect("utf-8"))
}

fn choice<'a>(printed: &'a str, what: &str) -> &'a str {
    let head = format!("choose {what}: ");
    printed
        .lines()
        .find_map(|l| l.strip_prefix(head.as_str()))
        .unwrap_or_else(|| panic!("no {head:?} line in\n{printed}"))
}

/// What the rule prints for `rows`, which must keep workgroup 64.
#[track_caller]
fn keeps_64(rows: &[String]) -> String {
    let printed = choose(&rows.concat()).expect("awk ran before");
    assert!(
        choice(&printed, "workgroup size").starts_with("64 (kept"),
        "{printed}"
    );
    printed
}

/// A size faster than 64 by more than 5 % and the spreads is chosen, the fastest of those;
/// a smaller gain, or one the repeat of the default shows to be noise, keeps 64.
#[test]
fn the_workgroup_size_is_chosen_only_beyond_the_noise() {
    let base = row("workgroup 64", 1.0e10, 1.0, Some(1.2e10));
    let rows = [
        base.clone(),
        row("workgroup 32", 0.9e10, 1.0, Some(1.1e10)),
        row("workgroup 128", 1.1e10, 1.5, Some(1.35e10)),
        row("workgroup 256", 1.1e10, 1.5, Some(1.40e10)),
        row("workgroup 64 again", 1.0e10, 1.0, Some(1.21e10)),
    ]
    .concat();
    let Some(printed) = choose(&rows) else { return };
    assert!(
        choice(&printed, "workgroup size").starts_with("256 (kernel 1.167 x workgroup 64"),
        "{printed}"
    );
    // Given the adapter, the line to add to the vendor table.
    let printed =
        choose_for(&rows, &["vendor=4318", "card=NVIDIA H100 80GB HBM3"]).expect("awk ran before");
    assert!(
        printed.contains(
            "MeasuredWorkgroup { vendor: 0x10de, workgroup_size: 256, card: \"NVIDIA H100 80GB HBM3\""
        ),
        "{printed}"
    );
    // 4 % is inside the 5 % floor.
    keeps_64(&[
        base.clone(),
        row("workgroup 128", 1.0e10, 1.0, Some(1.248e10)),
    ]);
    // 8 % against a default that moved 10 % between its two measurements.
    let printed = keeps_64(&[
        base.clone(),
        row("workgroup 128", 1.0e10, 1.0, Some(1.296e10)),
        row("workgroup 64 again", 1.0e10, 1.0, Some(1.32e10)),
    ]);
    assert!(printed.contains("differs by 10.0 %"), "{printed}");
    // 8 % with a 9 % spread in the faster row.
    keeps_64(&[base, row("workgroup 128", 1.0e10, 9.0, Some(1.296e10))]);
}

/// Without timestamps the wall-clock rates decide; a slower setting is kept out and said to be
/// slower; the running window sum, the one setting that changes results, says the committed
/// results must be regenerated with it; no default row, no choice.
#[test]
fn the_other_settings_follow_the_same_rule() {
    let rows = [
        row("workgroup 64", 1.0e10, 1.0, None),
        row("workgroup 128", 1.2e10, 1.0, None),
        row("params storage", 0.8e10, 1.0, None),
        row("window full", 0.9e10, 1.0, None),
        row("window running", 1.3e10, 1.0, None),
        row("rk4 sums early", 1.02e10, 1.0, None),
        row("leg held", 1.1e10, 1.0, None),
        row("steps per dispatch 500", 0.97e10, 1.0, None),
    ]
    .concat();
    let Some(printed) = choose(&rows) else { return };
    for (what, starts) in [
        ("workgroup size", "128 (wall 1.200"),
        ("params memory", "uniform (kept: storage is slower, 0.800"),
        ("rk4 sums", "end (kept: early 1.020"),
        ("leg loads", "held (wall 1.100"),
    ] {
        assert!(
            choice(&printed, what).starts_with(starts),
            "{what}: {printed}"
        );
    }
    let window = choice(&printed, "window sum");
    assert!(
        window.starts_with("running (wall 1.300") && window.contains("regenerated"),
        "{printed}"
    );
    assert!(
        printed.contains("split in time: 500-step dispatches run at 0.970 x"),
        "{printed}"
    );
    let printed = choose(&row("workgroup 128", 1.2e10, 1.0, None)).expect("awk ran before");
    assert!(printed.starts_with("choose: nothing"), "{printed}");
}

/// An entry of the vendor table is backed by the device-check output it cites: the rule chose
/// that size there, on that card of that vendor.
fn check_measured(entry: &MeasuredWorkgroup, root: &Path) -> Result<(), String> {
    let size = entry.workgroup_size;
    if !size.is_power_of_two() || size > 1024 {
        return Err(format!("workgroup size {size}: a power of two up to 1024"));
    }
    let dir = root.join(entry.measured_in);
    let read = |name: &str| {
        std::fs::read_to_string(dir.join(name))
            .map_err(|e| format!("{}: {e}", dir.join(name).display()))
    };
    let summary = read("summary.txt")?;
    if !summary.contains(&format!("choose workgroup size: {size} (")) {
        return Err(format!(
            "{}/summary.txt does not choose workgroup size {size}",
            entry.measured_in
        ));
    }
    let bench: serde_json::Value =
        serde_json::from_str(&read("bench-gpu.json")?).map_err(|e| e.to_string())?;
    let adapter = bench["gpu"]["adapter"].as_str().unwrap_or_default();
    if !adapter.starts_with(entry.card) {
        return Err(format!(
            "{}/bench-gpu.json ran on {adapter:?}, not {:?}",
            entry.measured_in, entry.card
        ));
    }
    if bench["gpu"]["vendor"].as_u64() != Some(u64::from(entry.vendor)) {
        return Err(format!(
            "{}/bench-gpu.json has vendor {}, not {:#x}",
            entry.measured_in, bench["gpu"]["vendor"], entry.vendor
        ));
    }
    Ok(())
}

/// Every vendor default cites a committed device check that chose it, one entry per vendor;
/// the check itself is tried on a folder made here, so it is known to catch a wrong entry.
#[test]
fn vendor_defaults_cite_their_measurements() {
    let root = crate::common::repo_root();
    for entry in MEASURED_WORKGROUPS {
        check_measured(entry, &root).unwrap_or_else(|e| panic!("{entry:?}: {e}"));
        let same = MEASURED_WORKGROUPS
            .iter()
            .filter(|m| m.vendor == entry.vendor);
        assert_eq!(same.count(), 1, "vendor {:#x} listed twice", entry.vendor);
    }

    let dir = crate::common::temp_dir("vendor-defaults");
    std::fs::write(
        dir.join("summary.txt"),
        "choose workgroup size: 128 (kernel 1.120 x workgroup 64, noise 5.0 %)\n",
    )
    .expect("write");
    std::fs::write(
        dir.join("bench-gpu.json"),
        r#"{"gpu": {"adapter": "NVIDIA H100 80GB HBM3, Vulkan, DiscreteGpu", "vendor": 4318}}"#,
    )
    .expect("write");
    let parent = dir.parent().expect("temp parent");
    let name = dir.file_name().and_then(|n| n.to_str()).expect("name");
    let cited = MeasuredWorkgroup {
        vendor: 0x10de,
        workgroup_size: 128,
        card: "NVIDIA H100 80GB HBM3",
        measured_in: Box::leak(name.to_string().into_boxed_str()),
    };
    assert_eq!(check_measured(&cited, parent), Ok(()));
    for wrong in [
        MeasuredWorkgroup {
            workgroup_size: 256,
            ..cited
        },
        MeasuredWorkgroup {
            workgroup_size: 96,
            ..cited
        },
        MeasuredWorkgroup {
            card: "NVIDIA A100",
            ..cited
        },
        MeasuredWorkgroup {
            vendor: 0x1002,
            ..cited
        },
        MeasuredWorkgroup {
            measured_in: "no-such-folder",
            ..cited
        },
    ] {
        assert!(check_measured(&wrong, parent).is_err(), "{wrong:?}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
