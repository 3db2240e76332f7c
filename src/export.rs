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

/// One CSV row, every number as [`number`] prints it.
pub fn csv_row(w: &mut (impl Write + ?Sized), s: &Sample) -> std::io::Result<()> {
    let x = s.state;
    writeln!(
        w,
        "{},{},{},{},{},{},{},{},{}",
        number(s.t),
        number(x.q1),
        number(x.dq1),
        number(x.q2),
        number(x.dq2),
        number(s.tau),
        number(s.energy_error),
        number(s.lyapunov),
        s.mode.as_str()
    )
}

/// A number as the CSV files print it: the shortest text that reads back as the same
/// f64, in exponent notation (`1e-300`, `1.5e-5`) where that is shorter than the plain
/// decimals (`0.25`, `123456789`), which win ties.
pub fn number(v: f64) -> impl std::fmt::Display {
    Shortest(v)
}

struct Shortest(f64);

impl std::fmt::Display for Shortest {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // The same shortest digits either way; the exponent form is at most 24 bytes
        // (sign, 17 digits, point, e-324), the plain one up to ~330 (1e-300).
        let mut buf = [0u8; 32];
        let mut cursor = std::io::Cursor::new(&mut buf[..]);
        if !self.0.is_finite() || write!(cursor, "{:e}", self.0).is_err() {
            return write!(f, "{}", self.0);
        }
        let len = cursor.position() as usize;
        let exp_text = std::str::from_utf8(&buf[..len]).map_err(|_| std::fmt::Error)?;
        let Some((mantissa, exponent)) = exp_text.split_once('e') else {
            return write!(f, "{}", self.0);
        };
        let exponent: i64 = exponent.parse().map_err(|_| std::fmt::Error)?;
        let sign = usize::from(mantissa.starts_with('-'));
        let digits = mantissa.bytes().filter(u8::is_ascii_digit).count() as i64;
        // d.ddd x 10^e written out: an integer (e + 1 digits), digits with a point,
        // or "0." and -e - 1 zeros before the digits.
        let plain = sign as i64
            + if exponent >= 0 {
                if digits - 1 <= exponent {
                    exponent + 1
                } else {
                    digits + 1
                }
            } else {
                digits + 1 - exponent
            };
        if (len as i64) < plain {
            f.write_str(exp_text)
        } else {
            write!(f, "{}", self.0)
        }
    }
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

#[cfg(test)]
mod tests {
    use super::number;

    #[test]
    fn numbers_read_back_bit_for_bit() {
        let mut values = vec![
            0.0,
            -0.0,
            1.0,
            -1.5,
            0.1,
            1.0 / 3.0,
            f64::MIN_POSITIVE,
            5e-324,
            f64::MAX,
            f64::MIN,
        ];
        // A spread over every magnitude, with awkward mantissas.
        let mut bits = 0x3ff0_0000_0000_0001u64;
        for k in 0..20_000u64 {
            bits = bits.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let v = f64::from_bits(bits);
            if v.is_finite() {
                values.push(v);
            }
            values.push((k as f64 - 10_000.0) * 1e-3);
        }
        for v in values {
            let text = number(v).to_string();
            let back: f64 = text.parse().unwrap_or_else(|e| panic!("{text}: {e}"));
            assert_eq!(back.to_bits(), v.to_bits(), "{v:e} printed as {text}");
            // Never longer than either notation Rust prints on its own.
            assert!(text.len() <= format!("{v}").len().min(format!("{v:e}").len()), "{text}");
        }
    }

    #[test]
    fn the_shorter_notation_is_chosen() {
        assert_eq!(number(1e-300).to_string(), "1e-300");
        assert_eq!(number(0.001).to_string(), "1e-3");
        assert_eq!(number(0.01).to_string(), "0.01");
        assert_eq!(number(123456789.0).to_string(), "123456789");
        assert_eq!(number(1e21).to_string(), "1e21");
        assert_eq!(number(-1.8381197936328487e-5).to_string(), "-1.8381197936328487e-5");
        assert_eq!(number(0.5).to_string(), "0.5");
        assert_eq!(number(0.0).to_string(), "0");
        assert_eq!(number(-2.82528).to_string(), "-2.82528");
        assert_eq!(number(f64::INFINITY).to_string(), "inf");
        assert_eq!(number(f64::NAN).to_string(), "NaN");
    }
}
