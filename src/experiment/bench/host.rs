//! What the report says about the machine and the build (CPU, commit, peak memory, date, SIMD
//! features), apart because it reads the operating system, not the model.

use super::report::Device;

/// The CPU from `/proc/cpuinfo` (a virtual machine often masks its model name, "AMD EPYC", but
/// passes family and model through, which tell a Zen 3 from a Zen 4), whether it runs AVX-512,
/// and the cores available.
pub fn device() -> Device {
    let cpuinfo = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let field = |name: &str| {
        cpuinfo
            .lines()
            .take_while(|l| !l.trim().is_empty())
            .find(|l| l.split(':').next().is_some_and(|k| k.trim() == name))
            .and_then(|l| l.split_once(':'))
            .map(|(_, v)| v.trim().to_string())
    };
    let cpu = field("model name").unwrap_or_else(|| "unknown CPU".into());
    let family = field("cpu family").and_then(|v| v.parse().ok());
    let model = field("model").and_then(|v| v.parse().ok());
    let vendor = field("vendor_id").unwrap_or_default();
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    Device {
        cpu,
        cores,
        family,
        model,
        core: family.zip(model).and_then(|(f, m)| amd_core(&vendor, f, m)),
        avx512: avx512(),
    }
}

/// The core of an AMD family and model, after AMD's revision guides and processor programming
/// references (family 17h Zen to Zen 2, 19h Zen 3 and Zen 4, 1Ah Zen 5); `None` elsewhere,
/// where the model name says enough or nothing known is claimed.
fn amd_core(vendor: &str, family: u32, model: u32) -> Option<&'static str> {
    if vendor != "AuthenticAMD" {
        return None;
    }
    match (family, model) {
        (0x17, 0x00..=0x2f) => Some("Zen or Zen+"),
        (0x17, 0x30..=0xff) => Some("Zen 2"),
        (0x19, 0x00..=0x0f | 0x20..=0x5f) => Some("Zen 3"),
        (0x19, 0x10..=0x1f | 0x60..=0x7f | 0xa0..=0xaf) => Some("Zen 4"),
        (0x1a, _) => Some("Zen 5"),
        _ => None,
    }
}

/// Whether this CPU runs AVX-512 (the foundation subset) at all, whatever this build uses.
fn avx512() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx512f")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// The commit of the binary: `DETUNE_COMMIT` where set (a binary carried to a machine without
/// its checkout: scripts/device-check.sh sets it), else `git rev-parse HEAD` in the folder the
/// binary is in (target/release of its checkout, wherever it is run from), else in the working
/// directory, else "unknown". Not embedded at build time: that would rebuild the crate at every
/// commit.
pub fn commit() -> String {
    if let Some(given) = std::env::var("DETUNE_COMMIT")
        .ok()
        .filter(|c| !c.trim().is_empty())
    {
        return given.trim().to_string();
    }
    let binary_dir = std::env::current_exe()
        .ok()
        .and_then(|exe| exe.parent().map(std::path::Path::to_path_buf));
    let head_in = |dir: Option<&std::path::Path>| {
        let mut git = std::process::Command::new("git");
        if let Some(dir) = dir {
            git.current_dir(dir);
        }
        git.args(["rev-parse", "HEAD"])
            .output()
            .ok()
            .filter(|o| o.status.success())
            .and_then(|o| String::from_utf8(o.stdout).ok())
            .map(|s| s.trim().to_string())
            .filter(|s| !s.is_empty())
    };
    binary_dir
        .as_deref()
        .and_then(|d| head_in(Some(d)))
        .or_else(|| head_in(None))
        .unwrap_or_else(|| "unknown".into())
}

/// Peak resident memory of this process [MiB] (`VmHWM` of `/proc/self/status`).
pub fn peak_rss_mib() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = text.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

/// The current UTC time as `YYYY-MM-DDTHH:MM:SSZ`.
pub fn utc_now() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    utc_from_unix(secs)
}

/// `secs` after 1970-01-01T00:00:00Z as `YYYY-MM-DDTHH:MM:SSZ` (proleptic Gregorian calendar,
/// the civil-from-days algorithm of H. Hinnant).
fn utc_from_unix(secs: u64) -> String {
    let (days, rem) = (secs / 86_400, secs % 86_400);
    let z = i64::try_from(days).unwrap_or(0) + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        (rem / 60) % 60,
        rem % 60
    )
}

pub(super) fn target_features() -> String {
    let f = [
        ("sse4.1", cfg!(target_feature = "sse4.1")),
        ("avx", cfg!(target_feature = "avx")),
        ("avx2", cfg!(target_feature = "avx2")),
        ("fma", cfg!(target_feature = "fma")),
        ("avx512f", cfg!(target_feature = "avx512f")),
    ];
    let on: Vec<&str> = f.iter().filter(|(_, on)| *on).map(|(n, _)| *n).collect();
    if on.is_empty() {
        "baseline (no AVX)".into()
    } else {
        on.join("+")
    }
}
#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn amd_families_name_their_core() {
        let amd = "AuthenticAMD";
        assert_eq!(amd_core(amd, 25, 1), Some("Zen 3"));
        assert_eq!(amd_core(amd, 25, 0x11), Some("Zen 4"));
        assert_eq!(amd_core(amd, 25, 0x61), Some("Zen 4"));
        assert_eq!(amd_core(amd, 25, 0x21), Some("Zen 3"));
        assert_eq!(amd_core(amd, 23, 0x31), Some("Zen 2"));
        assert_eq!(amd_core(amd, 26, 2), Some("Zen 5"));
        assert_eq!(amd_core(amd, 25, 0x90), None);
        assert_eq!(amd_core("GenuineIntel", 6, 143), None);
    }

    #[test]
    fn utc_dates_follow_the_gregorian_calendar() {
        assert_eq!(utc_from_unix(0), "1970-01-01T00:00:00Z");
        assert_eq!(utc_from_unix(951_782_400), "2000-02-29T00:00:00Z");
        assert_eq!(utc_from_unix(1_700_000_000), "2023-11-14T22:13:20Z");
        assert_eq!(utc_now().len(), 20);
    }
}
