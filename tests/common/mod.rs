//! Helpers shared by the tests that run the real binary.
#![allow(dead_code, reason = "each test file uses only some of these helpers")]
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, reason = "tests fail loud")]

use std::process::{Command, Output};

use pendubot_gpu::Gpu;

pub fn pendubot(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pendubot"))
        .args(args)
        .output()
        .expect("the binary runs")
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A bad input: `args` plus each output flag pointed at a file in a fresh folder must
/// exit with code 2 and `message`, never panic, and leave the folder empty.
#[track_caller]
pub fn assert_rejected_with(args: &[&str], outputs: &[(&str, &str)], message: &str) {
    let dir = tempfile::tempdir().expect("temp dir");
    let paths: Vec<(String, String)> = outputs
        .iter()
        .map(|(flag, name)| (flag.to_string(), dir.path().join(name).to_string_lossy().into_owned()))
        .collect();
    let mut all: Vec<&str> = args.to_vec();
    for (flag, path) in &paths {
        all.extend([flag.as_str(), path.as_str()]);
    }
    let o = pendubot(&all);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert!(err.contains(message), "{args:?}: expected '{message}' in: {err}");
    assert!(!err.contains("panicked"), "{err}");
    let left: Vec<_> = std::fs::read_dir(dir.path()).expect("dir").collect();
    assert!(left.is_empty(), "{args:?} left files behind: {left:?}");
}

/// The binary, not yet run: for tests that set its environment or streams.
pub fn command(args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_pendubot"));
    c.args(args);
    c
}

/// Sends `signal` (e.g. "INT", "TERM") to the process `pid`.
pub fn send_signal(pid: u32, signal: &str) {
    let sent = Command::new("kill")
        .args([format!("-{signal}"), pid.to_string()])
        .status()
        .expect("kill runs");
    assert!(sent.success(), "kill -{signal} {pid}");
}

/// Waits up to 20 s for `ready` to hold; false if it never did.
pub fn wait_until(mut ready: impl FnMut() -> bool) -> bool {
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(20);
    while std::time::Instant::now() < deadline {
        if ready() {
            return true;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    false
}

/// The names in `dir`, sorted (hidden temporaries included).
pub fn names_in(dir: &std::path::Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .map(|entries| {
            entries
                .filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    names.sort();
    names
}

/// A frame maker on a software adapter; no adapter is a failure, never a skip.
pub fn frame_maker() -> pendubot_app::headless::FrameMaker {
    pendubot_app::headless::FrameMaker::new(None).unwrap_or_else(|e| {
        panic!("rendering tests need a software adapter (apt-get install mesa-vulkan-drivers): {e}")
    })
}

/// The software adapter the GPU tests run on; no adapter is a failure, never a skip.
pub fn software_gpu() -> Gpu {
    let gpu = pendubot_gpu::headless(None)
        .unwrap_or_else(|e| panic!("the GPU tests need a software adapter (lavapipe or llvmpipe): {e}"));
    let info = gpu.adapter.get_info();
    assert_eq!(
        info.device_type,
        wgpu::DeviceType::Cpu,
        "expected a software adapter, got {}",
        pendubot_gpu::describe(&info)
    );
    gpu
}

/// `scenario`'s map of `spec` on the GPU in f32, whole and split (a third of the
/// steps per dispatch, 10 cells a batch), asserted to be the same map; the whole one.
#[track_caller]
pub fn gpu_map_whole_and_split(
    gpu: &Gpu,
    scenario: &pendubot_core::scenario::Scenario,
    spec: &pendubot_batch::MapSpec,
) -> pendubot_batch::Map {
    gpu_map_whole_and_split_in(gpu, scenario, spec, pendubot_batch::Precision::F32)
}

/// [`gpu_map_whole_and_split`] in `precision`.
#[track_caller]
pub fn gpu_map_whole_and_split_in(
    gpu: &Gpu,
    scenario: &pendubot_core::scenario::Scenario,
    spec: &pendubot_batch::MapSpec,
    precision: pendubot_batch::Precision,
) -> pendubot_batch::Map {
    use pendubot_batch::{GpuBatchOptions, run_gpu_with};
    let whole = run_gpu_with(
        gpu,
        scenario,
        spec,
        GpuBatchOptions {
            precision,
            ..GpuBatchOptions::default()
        },
    )
    .expect("GPU map");
    let options = GpuBatchOptions {
        steps_per_dispatch: 333,
        max_cells_per_batch: 10,
        precision,
        ..GpuBatchOptions::default()
    };
    let split = run_gpu_with(gpu, scenario, spec, options).expect("split GPU map");
    assert_eq!(whole, split);
    whole
}
