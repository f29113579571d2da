//! The kernel default that depends on the GPU: the workgroup size, per PCI vendor, each entry
//! chosen from a committed device measurement by the rule of docs/gpu.md §Workgroup size.
//!
//! Only the workgroup size is per vendor: it changes no result (`workgroup_size_changes_no_result`),
//! so a vendor's own default keeps every backend's numbers the same. The other kernel settings
//! stay one default for all, since one of them (the running window sum) changes results at
//! rounding level and must change the same way everywhere.

/// A workgroup size measured best on one vendor's GPU.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MeasuredWorkgroup {
    /// PCI vendor id, as wgpu's `AdapterInfo::vendor` reports it.
    pub vendor: u32,
    /// Invocations per workgroup.
    pub workgroup_size: u32,
    /// The card it was measured on, as the adapter names itself.
    pub card: &'static str,
    /// The committed device-check output it was chosen from, relative to the repository root
    /// (its `workgroups.txt`, whose rows the choice rule read).
    pub measured_in: &'static str,
}

/// Every vendor whose workgroup size has been measured. Empty until a device check has run on
/// a real GPU (docs/gpu.md §On a real GPU): every adapter uses
/// [`super::layout::WORKGROUP_SIZE`] meanwhile. `vendor_defaults_cite_their_measurements`
/// checks each entry against the output it cites.
pub const MEASURED_WORKGROUPS: &[MeasuredWorkgroup] = &[];

/// Where a kernel's workgroup size came from, for reports.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum WorkgroupOrigin {
    /// `DETUNE_GPU_WORKGROUP_SIZE`.
    Environment,
    /// The measured default of the adapter's vendor.
    Measured(MeasuredWorkgroup),
    /// The generic default: nothing measured for this vendor.
    Generic {
        /// The adapter's PCI vendor id.
        vendor: u32,
    },
    /// Given by the caller ([`super::GpuContext::with_workgroup_size`]).
    Given,
}

impl WorkgroupOrigin {
    /// One line for `bench` and logs, e.g. `generic default: nothing measured for Mesa,
    /// vendor 0x10005`.
    pub fn describe(&self) -> String {
        match self {
            WorkgroupOrigin::Environment => super::kernel::WORKGROUP_SIZE_ENV.to_string(),
            WorkgroupOrigin::Measured(m) => format!(
                "measured default for {}: {}, {}",
                vendor_name(m.vendor),
                m.card,
                m.measured_in
            ),
            WorkgroupOrigin::Generic { vendor } => format!(
                "generic default: nothing measured for {}",
                vendor_name(*vendor)
            ),
            WorkgroupOrigin::Given => "given by the caller".to_string(),
        }
    }
}

/// The default workgroup size for an adapter of `vendor` in `table` (normally
/// [`MEASURED_WORKGROUPS`]), at most `limit`, and where it came from.
pub fn default_workgroup_size(
    vendor: u32,
    limit: u32,
    table: &[MeasuredWorkgroup],
) -> (u32, WorkgroupOrigin) {
    match table.iter().find(|m| m.vendor == vendor) {
        Some(m) => (m.workgroup_size.min(limit), WorkgroupOrigin::Measured(*m)),
        None => (
            super::layout::WORKGROUP_SIZE.min(limit),
            WorkgroupOrigin::Generic { vendor },
        ),
    }
}

/// A PCI vendor id with its name where it is a known GPU vendor: `NVIDIA, vendor 0x10de`.
pub fn vendor_name(vendor: u32) -> String {
    let name = match vendor {
        0x10de => "NVIDIA",
        0x1002 | 0x1022 => "AMD",
        0x8086 => "Intel",
        0x106b => "Apple",
        0x13b5 => "Arm",
        0x5143 => "Qualcomm",
        0x1010 => "Imagination",
        0x1414 => "Microsoft",
        // Vulkan's VK_VENDOR_ID_MESA: lavapipe and other Mesa software drivers.
        0x10005 => "Mesa",
        _ => return format!("vendor {vendor:#x}"),
    };
    format!("{name}, vendor {vendor:#x}")
}

#[cfg(test)]
mod tests {
    use super::*;

    const TABLE: &[MeasuredWorkgroup] = &[MeasuredWorkgroup {
        vendor: 0x10de,
        workgroup_size: 128,
        card: "NVIDIA H100 80GB HBM3",
        measured_in: "docs/results/device/h100",
    }];

    #[test]
    fn a_measured_vendor_gets_its_size_and_others_the_generic_one() {
        let (size, origin) = default_workgroup_size(0x10de, 1024, TABLE);
        assert_eq!(size, 128);
        assert_eq!(origin, WorkgroupOrigin::Measured(TABLE[0]));
        assert!(
            origin.describe().contains("NVIDIA H100"),
            "{}",
            origin.describe()
        );
        // A device whose limit is below the measured size still gets a size it can build.
        assert_eq!(default_workgroup_size(0x10de, 64, TABLE).0, 64);
        let (size, origin) = default_workgroup_size(0x10005, 1024, TABLE);
        assert_eq!(size, super::super::layout::WORKGROUP_SIZE);
        assert_eq!(
            origin.describe(),
            "generic default: nothing measured for Mesa, vendor 0x10005"
        );
        assert_eq!(vendor_name(0xabcd), "vendor 0xabcd");
    }
}
