//! The GPU backend's error type; the layers above see it boxed in the shared error
//! ([`Error::Backend`]).

use crate::numerics::error::Error;

/// Everything that can go wrong in the GPU backend. None of these is a panic: the CLI's
/// `--backend auto` falls back to the CPU on any of them.
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    /// No adapter matched (no driver, no device, or `WGPU_BACKEND` excludes them all).
    #[error("no GPU adapter found ({0}); WGPU_BACKEND selects the backends, --backend cpu avoids the GPU")]
    NoAdapter(String),
    /// The adapter refused to open a device.
    #[error("cannot open a device on {adapter}: {message}")]
    RequestDevice {
        /// The adapter's description.
        adapter: String,
        /// What wgpu said.
        message: String,
    },
    /// The WGSL module failed to parse or validate.
    #[error("the WGSL kernel failed validation: {0}")]
    Shader(String),
    /// The compute pipeline failed validation.
    #[error("the compute pipeline failed validation: {0}")]
    Pipeline(String),
    /// A wgpu validation error outside shader and pipeline creation.
    #[error("GPU validation error while {what}: {message}")]
    Validation {
        /// What the backend was doing.
        what: String,
        /// What wgpu said.
        message: String,
    },
    /// The device ran out of memory.
    #[error("out of GPU memory while {0}")]
    OutOfMemory(String),
    /// The device was lost (driver reset, removal, or destruction).
    #[error(
        "the GPU device was lost ({0}). The usual cause is a driver reset after a dispatch ran \
         past the driver's watchdog (about 2 s on desktop Windows and on GPUs that drive a \
         display); otherwise the GPU was removed or its driver failed. No result of this batch \
         is used. Give each dispatch less work: fewer steps per dispatch \
         (DETUNE_GPU_STEPS_PER_DISPATCH, by default about 2e8 instance-steps a dispatch), a \
         smaller population or ensemble; or run on a GPU without a display, or use --backend \
         cpu"
    )]
    DeviceLost(String),
    /// Mapping a read-back buffer failed.
    #[error("cannot read GPU results back: {0}")]
    Map(String),
    /// A buffer would exceed the device's binding or buffer size limit.
    #[error("{what} needs {bytes} bytes, more than this device binds at once ({limit} bytes)")]
    BufferTooLarge {
        /// The buffer.
        what: String,
        /// Bytes it would need.
        bytes: u64,
        /// The device limit.
        limit: u64,
    },
    /// Waiting for the queue failed.
    #[error("waiting for the GPU failed: {0}")]
    Poll(String),
    /// The device ended a lane's run early without a runaway: a driver cap on loop iterations
    /// (lavapipe stops after 65535 iterations per invocation, so at most 65535 steps per run).
    #[error(
        "lane {lane} stopped after {steps_run} of {steps} steps without running away: the \
         device cut the kernel's loop short (lavapipe caps a run at 65535 steps)"
    )]
    Truncated {
        /// The lane (batch index).
        lane: usize,
        /// Steps it ran.
        steps_run: u32,
        /// Steps it should have run.
        steps: u32,
    },
    /// A batch the backend cannot run (malformed or non-finite genomes, bad indices).
    #[error("bad input for the GPU backend: {0}")]
    Input(String),
    /// A `DETUNE_GPU_*` environment variable with a value outside its range: the user's
    /// setting, so a usage error.
    #[error("{0}")]
    Setting(String),
    /// A scenario the GPU layout cannot hold.
    #[error("not supported by the GPU backend: {0}")]
    Unsupported(String),
}

impl From<GpuError> for Error {
    fn from(e: GpuError) -> Self {
        match e {
            // A bad setting is the user's input: exit 2 like any other, named as they wrote it.
            GpuError::Setting(message) => Error::Invalid(message),
            e => Error::Backend(Box::new(e)),
        }
    }
}

/// Runs `work`, turning a panic (wgpu's and naga's code may still panic on input they accepted)
/// into `Err(on_panic(message))`, so a caller that must answer other threads never unwinds.
pub(crate) fn panic_as_error<T, E>(
    work: impl FnOnce() -> std::result::Result<T, E>,
    on_panic: impl FnOnce(&str) -> E,
) -> std::result::Result<T, E> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(work)).unwrap_or_else(|panic| {
        let why = panic
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| panic.downcast_ref::<&str>().copied())
            .unwrap_or("a panic without a message");
        Err(on_panic(why))
    })
}

#[cfg(test)]
mod tests {
    use super::panic_as_error;

    #[test]
    fn a_panic_becomes_the_error_with_its_message() {
        let ok: Result<u8, String> = panic_as_error(|| Ok(3), |why| why.to_string());
        assert_eq!(ok, Ok(3));
        let failed: Result<u8, String> = panic_as_error(|| Err("no".into()), |why| why.into());
        assert_eq!(failed, Err("no".to_string()));
        let n = 7;
        let panicked: Result<u8, String> =
            panic_as_error(|| panic!("lane {n} broke"), |why| format!("caught: {why}"));
        assert_eq!(panicked, Err("caught: lane 7 broke".to_string()));
        let literal: Result<u8, String> = panic_as_error(|| panic!("static"), |why| why.into());
        assert_eq!(literal, Err("static".to_string()));
    }
}
