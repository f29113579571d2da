//! The FMA ceiling of this CPU: independent `mul_add` chains on every thread, apart because it
//! measures the machine, not the model.

use std::hint::black_box;
use std::time::Instant;

use wide::{f32x8, f64x4};

use crate::numerics::error::{Error, Result};

macro_rules! fma_kernel {
    ($name:ident, $v:ty, $lanes:expr) => {
        /// Runs independent FMA chains for `iters` rounds; returns the flops done.
        fn $name(iters: u64) -> f64 {
            // 12 chains: enough to cover 2 FMA pipes × 4-5 cycles latency, few enough to stay
            // in the 16 vector registers.
            const CHAINS: usize = 12;
            let a = black_box(<$v>::splat(0.999_99));
            let b = black_box(<$v>::splat(1e-6));
            let mut seed = <$v>::splat(1.0);
            let mut acc: [$v; CHAINS] = std::array::from_fn(|_| {
                seed += <$v>::splat(0.125);
                seed
            });
            for _ in 0..iters {
                for x in acc.iter_mut() {
                    *x = x.mul_add(a, b);
                }
            }
            black_box(acc);
            (iters as f64) * (CHAINS * $lanes * 2) as f64
        }
    };
}

fma_kernel!(fma_f64x4, f64x4, 4);
fma_kernel!(fma_f32x8, f32x8, 8);

/// The FMA throughput of `threads` threads (0: all cores) [GFLOP/s] in f64x4 and f32x8: every
/// thread runs independent `mul_add` chains at once, best of three runs of ≈ 0.2 s each.
pub fn peak_gflops(threads: usize) -> Result<(f64, f64)> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| Error::Runtime(format!("cannot start {threads} CPU threads: {e}")))?;
    let measure = |kernel: fn(u64) -> f64| {
        // Calibrate on one thread: double the rounds until a run takes 50 ms, then run 4×.
        let mut iters: u64 = 1 << 12;
        loop {
            let t = Instant::now();
            kernel(iters);
            if t.elapsed().as_secs_f64() >= 0.05 || iters >= 1 << 40 {
                break;
            }
            iters *= 2;
        }
        iters *= 4;
        // Best of three: a peak is what the machine can do, and other load only lowers it.
        (0..3)
            .map(|_| {
                let t = Instant::now();
                let flops: f64 = pool.broadcast(|_| kernel(iters)).iter().sum();
                flops / t.elapsed().as_secs_f64() / 1e9
            })
            .fold(0.0, f64::max)
    };
    Ok((measure(fma_f64x4), measure(fma_f32x8)))
}
