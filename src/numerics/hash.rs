//! A stable 64-bit hash for digests and checksums: FNV-1a, the same on every platform and
//! version (std's hashers promise neither).

/// The FNV-1a hash of `bytes`, as 16 hex digits.
pub fn fnv1a(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}
