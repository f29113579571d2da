//! The commands with `--backend gpu`, run as child processes: what a user sees, end to end,
//! beyond what the library tests reach (the summary's backend, the bench's adapter and
//! workgroup size, the environment variable that picks it).

use super::shared_gpu;

/// `detune adapt --backend gpu` runs a short voyage end to end with its horizons on the GPU and
/// names that backend in the summary.
#[test]
fn adapt_cli_runs_its_horizons_on_the_gpu() {
    let Some(shared) = shared_gpu("adapt_cli_runs_its_horizons_on_the_gpu") else {
        return;
    };
    // Held while the child runs, so no other GPU test shares the device with it.
    let _held = shared;
    let (out, dir) = crate::adapt::short_adapt("gpu");
    let v = crate::common::json_stdout(&out);
    let backend = v["backend"].as_str().expect("backend named");
    assert!(backend.starts_with("gpu horizon ("), "{backend}");
    let retunes = v["retunes"].as_array().expect("retunes");
    assert_eq!(retunes.len(), 2);
    for r in retunes {
        assert!(r["real_time_factor"].as_f64().is_some_and(|x| x > 0.0));
        assert!(r["horizon_J"].as_f64().is_some_and(f64::is_finite));
    }
    assert!(dir.join("summary.json").exists() && dir.join("gains.csv").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// `detune bench --backend gpu` names the adapter and the workgroup size it measured with (and
/// where that size came from), has
/// a GPU row per population and a robust-tuning row, with the kernel's own time where the
/// adapter has timestamp queries; `DETUNE_GPU_WORKGROUP_SIZE` picks the size,
/// and a size that is not a power of two is an error naming the variable.
#[test]
fn gpu_bench_reports_its_adapter_and_workgroup_size() {
    let Some(shared) = shared_gpu("gpu_bench_reports_its_adapter_and_workgroup_size") else {
        return;
    };
    // Held while the children run, so no other GPU test shares the device with them.
    let _held = shared;
    let bench = |size: Option<&str>| {
        let mut cmd = std::process::Command::new(crate::common::detune_bin());
        cmd.args([
            "bench",
            "--backend",
            "gpu",
            "--pop",
            "8",
            "--duration",
            "10",
            "--reps",
            "1",
            "--ensemble",
            "2",
            "--ensemble-pop",
            "4",
            "--json",
        ]);
        if let Some(size) = size {
            cmd.env("DETUNE_GPU_WORKGROUP_SIZE", size);
        }
        cmd.output().expect("run detune")
    };
    for (size, want) in [(None, 64), (Some("32"), 32)] {
        let out = bench(size);
        let v = crate::common::json_stdout(&out);
        assert!(
            v["gpu"]["adapter"].as_str().is_some_and(|a| !a.is_empty()),
            "{v}"
        );
        assert_eq!(v["gpu"]["workgroup_size"], want);
        // Where the size came from: the variable, else the vendor's measured default or the
        // generic one (lavapipe's vendor has no measurement).
        let origin = v["gpu"]["workgroup_origin"].as_str().unwrap_or_default();
        match size {
            Some(_) => assert_eq!(origin, "DETUNE_GPU_WORKGROUP_SIZE", "{v}"),
            None => assert!(
                origin.starts_with("generic default") || origin.starts_with("measured default"),
                "{v}"
            ),
        }
        assert!(v["gpu"]["fused_fma"].is_boolean(), "{v}");
        assert!(v["gpu"]["vendor"].is_u64(), "{v}");
        assert_eq!(v["gpu"]["params_memory"], "uniform", "{v}");
        let rows = v["rows"].as_array().expect("rows");
        assert!(rows
            .iter()
            .any(|r| r["backend"] == "gpu" && r["members"] == 1));
        assert!(rows
            .iter()
            .any(|r| r["backend"] == "gpu" && r["members"] == 2 && r["pop"] == 4));
        for r in rows.iter().filter(|r| r["backend"] == "gpu") {
            assert_eq!(
                r["dispatches_per_generation"], 1.0,
                "one dispatch per batch: {r}"
            );
        }
        // With timestamps the kernel's own time is there, and within the wall time.
        if v["gpu"]["timestamps"] == true {
            for r in rows.iter().filter(|r| r["backend"] == "gpu") {
                let kernel = r["kernel_generation_s"].as_f64().expect("kernel time");
                let wall = r["generation_max_s"].as_f64().unwrap();
                assert!(
                    kernel > 0.0 && kernel <= wall * 1.01,
                    "kernel {kernel} s, wall {wall} s"
                );
            }
        }
    }
    // Runs of 100 steps split into dispatches of at most 30 steps: four per generation.
    let split = std::process::Command::new(crate::common::detune_bin())
        .args([
            "bench",
            "--backend",
            "gpu",
            "--pop",
            "8",
            "--duration",
            "10",
            "--reps",
            "1",
        ])
        .args(["--ensemble", "none", "--json"])
        .env("DETUNE_GPU_STEPS_PER_DISPATCH", "30")
        .output()
        .expect("run detune");
    let v = crate::common::json_stdout(&split);
    for r in v["rows"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|r| r["backend"] == "gpu")
    {
        assert_eq!(r["dispatches_per_generation"], 4.0, "{r}");
    }
    let out = bench(Some("48"));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        out.status.code(),
        Some(2),
        "a bad setting is a usage error: {stderr}"
    );
    assert!(
        stderr.contains("DETUNE_GPU_WORKGROUP_SIZE") && stderr.contains("power of two"),
        "{stderr}"
    );
    // `--backend all` does not drop its GPU rows over a bad setting: it stops naming it.
    let all = std::process::Command::new(crate::common::detune_bin())
        .args([
            "bench",
            "--backend",
            "all",
            "--pop",
            "8",
            "--duration",
            "10",
            "--reps",
            "1",
        ])
        .args(["--ensemble", "none", "--json"])
        .env("DETUNE_GPU_WORKGROUP_SIZE", "48")
        .output()
        .expect("run detune");
    let stderr = String::from_utf8_lossy(&all.stderr);
    assert_eq!(all.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("DETUNE_GPU_WORKGROUP_SIZE"), "{stderr}");
}

/// `--backend auto` picks the GPU only when a real adapter exists: with only a CPU-emulated
/// adapter (lavapipe) or none at all (a Vulkan-only box asked for Metal) it runs the CPU f64
/// reference — the same J as `--backend cpu` — and says why on stderr; on a machine with a
/// real GPU it names the GPU.
#[test]
fn auto_falls_back_to_the_cpu_without_a_real_gpu() {
    let run = |backend: &str, env: Option<(&str, &str)>| {
        let mut cmd = std::process::Command::new(crate::common::detune_bin());
        cmd.args([
            "simulate",
            "--backend",
            backend,
            "--duration",
            "60",
            "--json",
        ]);
        if let Some((k, v)) = env {
            cmd.env(k, v);
        }
        cmd.output().unwrap()
    };
    let reference = crate::common::json_stdout(&run("cpu", None));
    let real = detune::eval::gpu::probe().is_some_and(|a| !a.is_software());
    let cases: [(Option<(&str, &str)>, bool); 2] =
        [(None, real), (Some(("WGPU_BACKEND", "metal")), false)];
    for (env, expect_gpu) in cases {
        let out = run("auto", env);
        let v = crate::common::json_stdout(&out);
        let stderr = String::from_utf8_lossy(&out.stderr);
        let backend = v["backend"].as_str().unwrap();
        if expect_gpu {
            assert!(backend.starts_with("gpu"), "{env:?}: {backend}");
            continue;
        }
        assert!(backend.starts_with("cpu-f64"), "{env:?}: {backend}");
        assert!(
            stderr.contains("using the CPU backend (f64)"),
            "{env:?}: {stderr}"
        );
        assert_eq!(v["J"], reference["J"], "{env:?}: the CPU reference's J");
    }
}
