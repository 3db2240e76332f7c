//! Adapter and device policy, and reading a texture back into RGBA bytes.
//!
//! The window asks for hardware first and falls back to software; the headless path
//! and the tests ask for a software adapter first, for repeatable pixels. Both honour
//! `WGPU_BACKEND`, and an explicit adapter name overrides the order.

use std::time::Duration;

use thiserror::Error;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AdapterPolicy {
    /// Hardware first, software as fallback (the window).
    HardwareFirst,
    /// Software (CPU) adapters first (headless, tests, CI).
    SoftwareFirst,
}

#[derive(Debug, Error)]
pub enum GpuError {
    #[error(
        "no GPU adapter found (tried backends {backends}; adapters seen: {seen}). Install a software renderer, e.g. `apt-get install mesa-vulkan-drivers` for lavapipe, or set WGPU_BACKEND=gl for llvmpipe"
    )]
    NoAdapter { backends: String, seen: String },
    #[error("no adapter named like '{wanted}'; the adapters are: {seen}")]
    NoSuchAdapter { wanted: String, seen: String },
    #[error("the adapter {adapter} refused a device: {message}")]
    Device { adapter: String, message: String },
    #[error("reading the frame back from the GPU failed: {0}")]
    Readback(String),
    #[error(
        "WGPU_BACKEND={value}: '{name}' is not a backend; give one or more of vulkan (vk), gl (gles, opengl), metal (mtl), dx12 (d3d12), webgpu, separated by commas, or unset it"
    )]
    BadBackendVariable { value: String, name: String },
    #[error("{0} frames are being drawn or read back already: read one back before submitting another")]
    FramesInFlight(usize),
    #[error(transparent)]
    Size(#[from] SizeError),
}

/// Refuses a `WGPU_BACKEND` naming no backend wgpu knows (wgpu itself drops such a
/// name in silence, then finds no adapter on no backends).
pub(crate) fn check_backend_variable() -> Result<(), GpuError> {
    let Ok(value) = std::env::var("WGPU_BACKEND") else {
        return Ok(());
    };
    for name in value.split(',') {
        if wgpu::Backends::from_comma_list(name).is_empty() {
            return Err(GpuError::BadBackendVariable {
                value: value.clone(),
                name: name.trim().to_string(),
            });
        }
    }
    Ok(())
}

/// A frame this adapter cannot draw or read back.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SizeError {
    #[error("a {w}x{h} frame: this adapter draws at most {max} pixels a side")]
    TooLarge { w: u32, h: u32, max: u32 },
    #[error(
        "a {w}x{h} frame needs a readback buffer of {bytes} bytes, more than this adapter's largest buffer ({max} bytes): choose a smaller size"
    )]
    ReadbackTooLarge { w: u32, h: u32, bytes: u64, max: u64 },
}

/// An adapter with its device and queue.
pub struct Gpu {
    pub instance: wgpu::Instance,
    pub adapter: wgpu::Adapter,
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
}

/// A one-line description of an adapter, for logs and errors.
pub fn describe(info: &wgpu::AdapterInfo) -> String {
    format!("{} ({:?}, {:?})", info.name, info.backend, info.device_type)
}

fn rank(policy: AdapterPolicy, info: &wgpu::AdapterInfo) -> u32 {
    use wgpu::DeviceType::*;
    let device = match (policy, info.device_type) {
        (AdapterPolicy::SoftwareFirst, Cpu) => 0,
        (AdapterPolicy::SoftwareFirst, DiscreteGpu) => 1,
        (AdapterPolicy::SoftwareFirst, _) => 2,
        (AdapterPolicy::HardwareFirst, DiscreteGpu) => 0,
        (AdapterPolicy::HardwareFirst, IntegratedGpu) => 1,
        (AdapterPolicy::HardwareFirst, Cpu) => 3,
        (AdapterPolicy::HardwareFirst, _) => 2,
    };
    // Vulkan before GL: better coverage in wgpu, and what the reference images use.
    let backend = match info.backend {
        wgpu::Backend::Vulkan | wgpu::Backend::Metal | wgpu::Backend::Dx12 => 0,
        _ => 1,
    };
    device * 2 + backend
}

/// Picks an adapter by `policy` (or by name), optionally one that can present to
/// `surface`, and opens a device with the adapter's own limits (and its `SHADER_F64`).
pub fn request(
    instance: wgpu::Instance,
    policy: AdapterPolicy,
    adapter_name: Option<&str>,
    surface: Option<&wgpu::Surface<'_>>,
) -> Result<Gpu, GpuError> {
    check_backend_variable()?;
    // Vulkan, Metal or DX12 first; GL only where none of them has an adapter (probing
    // GL/EGL is slow and noisy). WGPU_BACKEND chooses outright.
    let (backends, mut adapters) = match wgpu::Backends::from_env() {
        Some(b) => (b, pollster::block_on(instance.enumerate_adapters(b))),
        None => {
            let primary = pollster::block_on(instance.enumerate_adapters(wgpu::Backends::PRIMARY));
            if primary.is_empty() {
                let all = wgpu::Backends::all();
                (all, pollster::block_on(instance.enumerate_adapters(all)))
            } else {
                (wgpu::Backends::PRIMARY, primary)
            }
        }
    };
    let seen = adapters
        .iter()
        .map(|a| describe(&a.get_info()))
        .collect::<Vec<_>>()
        .join(", ");
    let seen = if seen.is_empty() { "none".to_string() } else { seen };
    if let Some(s) = surface {
        adapters.retain(|a| a.is_surface_supported(s));
    }
    let adapter = match adapter_name {
        Some(wanted) => {
            let w = wanted.to_lowercase();
            adapters
                .into_iter()
                .find(|a| a.get_info().name.to_lowercase().contains(&w))
                .ok_or_else(|| GpuError::NoSuchAdapter {
                    wanted: wanted.to_string(),
                    seen: seen.clone(),
                })?
        }
        None => {
            adapters.sort_by_key(|a| rank(policy, &a.get_info()));
            adapters.into_iter().next().ok_or_else(|| GpuError::NoAdapter {
                backends: format!("{backends:?}"),
                seen: seen.clone(),
            })?
        }
    };
    let info = adapter.get_info();
    log::info!("adapter: {}", describe(&info));
    let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
        label: Some("pendubot"),
        required_limits: adapter.limits(),
        // Double precision in shaders where the adapter has it (the batch's f64).
        required_features: adapter.features() & wgpu::Features::SHADER_F64,
        ..Default::default()
    }))
    .map_err(|e| GpuError::Device {
        adapter: describe(&info),
        message: e.to_string(),
    })?;
    Ok(Gpu {
        instance,
        adapter,
        device,
        queue,
    })
}

/// A headless device: software first. Without `WGPU_BACKEND`, Vulkan (lavapipe) is
/// tried before GL (llvmpipe), whose probing is slow and noisy on machines without it.
pub fn headless(adapter_name: Option<&str>) -> Result<Gpu, GpuError> {
    check_backend_variable()?;
    let instance_for = |backends: wgpu::Backends| {
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
        desc.backends = backends;
        wgpu::Instance::new(desc)
    };
    if wgpu::Backends::from_env().is_some() {
        return request(
            instance_for(wgpu::Backends::all()),
            AdapterPolicy::SoftwareFirst,
            adapter_name,
            None,
        );
    }
    match request(
        instance_for(wgpu::Backends::PRIMARY),
        AdapterPolicy::SoftwareFirst,
        adapter_name,
        None,
    ) {
        Err(GpuError::NoAdapter { .. } | GpuError::NoSuchAdapter { .. }) => request(
            instance_for(wgpu::Backends::all()),
            AdapterPolicy::SoftwareFirst,
            adapter_name,
            None,
        ),
        other => other,
    }
}

/// Software rasterizers are slow: wait generously.
pub(crate) const POLL_TIMEOUT: Duration = Duration::from_secs(30);

/// Waits for `submission` to finish.
pub fn wait(device: &wgpu::Device, submission: wgpu::SubmissionIndex) -> Result<(), GpuError> {
    device
        .poll(wgpu::PollType::Wait {
            submission_index: Some(submission),
            timeout: Some(POLL_TIMEOUT),
        })
        .map(|_| ())
        .map_err(|e| GpuError::Readback(e.to_string()))
}

/// Bytes per row of a texture copy: rows are padded to 256 bytes.
pub fn padded_row(width: u32) -> u32 {
    (width * 4).div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT
}

/// A buffer to read a `width` x `height` RGBA8 texture back into.
pub fn readback_buffer(device: &wgpu::Device, width: u32, height: u32) -> wgpu::Buffer {
    device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("readback"),
        size: u64::from(padded_row(width)) * u64::from(height),
        usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
        mapped_at_creation: false,
    })
}

/// Copies an RGBA8 texture into tightly packed rows (the copy pads rows to 256 bytes).
pub fn read_rgba(device: &wgpu::Device, queue: &wgpu::Queue, texture: &wgpu::Texture) -> Result<Vec<u8>, GpuError> {
    let buffer = readback_buffer(device, texture.width(), texture.height());
    let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
        label: Some("readback"),
    });
    copy_to_buffer(&mut encoder, texture, &buffer);
    let submission = queue.submit([encoder.finish()]);
    let mut out = Vec::new();
    read_buffer(device, &buffer, submission, |bytes| {
        pack_rows(bytes, texture.width(), &mut out)
    })?;
    Ok(out)
}

/// The rows of a copy made by [`copy_to_buffer`] for a texture `width` wide, without
/// their padding, into `out` (cleared first; its allocation is reused).
pub fn pack_rows(padded_bytes: &[u8], width: u32, out: &mut Vec<u8>) {
    let (row, padded) = ((width * 4) as usize, padded_row(width) as usize);
    out.clear();
    out.reserve(row * (padded_bytes.len() / padded));
    for r in padded_bytes.chunks_exact(padded) {
        out.extend_from_slice(&r[..row]);
    }
}

/// Records the copy of a whole RGBA8 texture into a buffer made by [`readback_buffer`].
pub fn copy_to_buffer(encoder: &mut wgpu::CommandEncoder, texture: &wgpu::Texture, buffer: &wgpu::Buffer) {
    encoder.copy_texture_to_buffer(
        texture.as_image_copy(),
        wgpu::TexelCopyBufferInfo {
            buffer,
            layout: wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(padded_row(texture.width())),
                rows_per_image: None,
            },
        },
        texture.size(),
    );
}

/// Maps `buffer` after `submission` and hands its bytes to `read`.
pub fn read_buffer<T>(
    device: &wgpu::Device,
    buffer: &wgpu::Buffer,
    submission: wgpu::SubmissionIndex,
    read: impl FnOnce(&[u8]) -> T,
) -> Result<T, GpuError> {
    let mapped = request_map(buffer);
    read_mapped(device, buffer, submission, mapped, read)
}

/// The answer to a [`request_map`].
pub type MapRequest = std::sync::mpsc::Receiver<Result<(), wgpu::BufferAsyncError>>;

/// Asks for `buffer` to be mapped for reading once the work submitted so far is done;
/// returns at once.
pub fn request_map(buffer: &wgpu::Buffer) -> MapRequest {
    let (tx, rx) = std::sync::mpsc::channel();
    buffer.slice(..).map_async(wgpu::MapMode::Read, move |r| {
        #[expect(
            clippy::let_underscore_must_use,
            reason = "the receiver is gone only once the read gave up waiting: nobody is left to hear the answer"
        )]
        let _ = tx.send(r);
    });
    rx
}

/// Waits for `submission` and the mapping asked for by `mapped`, hands the buffer's
/// bytes to `read`, and unmaps it.
pub fn read_mapped<T>(
    device: &wgpu::Device,
    buffer: &wgpu::Buffer,
    submission: wgpu::SubmissionIndex,
    mapped: MapRequest,
    read: impl FnOnce(&[u8]) -> T,
) -> Result<T, GpuError> {
    wait(device, submission)?;
    mapped
        .recv_timeout(POLL_TIMEOUT)
        .map_err(|e| GpuError::Readback(e.to_string()))?
        .map_err(|e| GpuError::Readback(e.to_string()))?;
    let out = {
        let view = buffer
            .slice(..)
            .get_mapped_range()
            .map_err(|e| GpuError::Readback(e.to_string()))?;
        read(&view)
    };
    buffer.unmap();
    Ok(out)
}
