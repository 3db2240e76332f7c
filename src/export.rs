//! Writers for what the program produces. Every file is written to a temporary name
//! beside its destination and renamed into place, so a failure never leaves a
//! half-written file.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

use crate::sim::Sample;

/// Writes `path` through `write`, atomically: nothing appears at `path` unless every
/// byte was written.
pub fn write_atomic(path: &Path, write: impl FnOnce(&mut BufWriter<File>) -> Result<()>) -> Result<()> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path
        .file_name()
        .with_context(|| format!("{} is not a file name", path.display()))?;
    if path.is_dir() {
        anyhow::bail!("{} is a directory; give a file name", path.display());
    }
    let tmp = dir.join(format!(".{}.tmp-{}", name.to_string_lossy(), std::process::id()));
    let result = (|| -> Result<()> {
        let file = File::create(&tmp).with_context(|| format!("cannot write to {}", dir.display()))?;
        let mut w = BufWriter::new(file);
        write(&mut w)?;
        w.flush()?;
        w.get_ref().sync_all().ok();
        std::fs::rename(&tmp, path).with_context(|| format!("cannot create {}", path.display()))?;
        Ok(())
    })();
    if result.is_err() {
        std::fs::remove_file(&tmp).ok();
    }
    result.with_context(|| format!("writing {}", path.display()))
}

/// The CSV header of `simulate --csv`.
pub const CSV_HEADER: &str = "t,q1,dq1,q2,dq2,tau,E_minus_Etop,V,mode";

/// One CSV row; `{}` prints the shortest text that reads back as the same f64.
pub fn csv_row(w: &mut (impl Write + ?Sized), s: &Sample) -> std::io::Result<()> {
    let x = s.state;
    writeln!(
        w,
        "{},{},{},{},{},{},{},{},{}",
        s.t,
        x.q1,
        x.dq1,
        x.q2,
        x.dq2,
        s.tau,
        s.energy_error,
        s.lyapunov,
        s.mode.as_str()
    )
}

/// Writes RGBA8 pixels as a PNG, atomically.
pub fn write_png(path: &Path, width: u32, height: u32, rgba: &[u8]) -> Result<()> {
    write_atomic(path, |w| {
        let mut encoder = png::Encoder::new(w, width, height);
        encoder.set_color(png::ColorType::Rgba);
        encoder.set_depth(png::BitDepth::Eight);
        encoder.set_compression(png::Compression::Fast);
        let mut writer = encoder.write_header()?;
        writer.write_image_data(rgba)?;
        writer.finish()?;
        Ok(())
    })
}
