//! Writers for what the program produces, and the one policy for every output path:
//!
//! - a regular file or a new path: written to a temporary name beside it and renamed
//!   into place, so a failure or an interruption never leaves a half-written file;
//! - a symbolic link: followed, and its target written the same way (the link stays);
//! - a character device or a FIFO (`/dev/null`, `/dev/stdout`, a named pipe): written
//!   in place, never replaced by a file;
//! - anything else (a folder, a socket, a block device): refused in words.
//!
//! Video goes through `ffmpeg` (the render crate's `video`) by the same policy: ffmpeg writes the
//! temporary file, or the device or FIFO this process opened ([`write_through`]).

use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::os::unix::fs::{FileTypeExt, MetadataExt};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use thiserror::Error;

use crate::cancel;
use crate::sim::Sample;

/// An output path the program cannot write: the user's to fix.
#[derive(Debug, Error)]
pub enum OutputError {
    /// The path is a folder.
    #[error("{0} is a folder; give a file name")]
    Folder(PathBuf),
    /// The path is a socket, a block device or another thing that is not a file.
    #[error("{path} is {what}; give a regular file, a new file name, a device or a FIFO")]
    Unsupported {
        /// The path, as given.
        path: PathBuf,
        /// What it is, in words.
        what: &'static str,
    },
    /// The folder a new file would go into does not exist.
    #[error("{path}: the folder {folder} does not exist; create it first")]
    NoFolder {
        /// The path, as given.
        path: PathBuf,
        /// The folder that is missing.
        folder: PathBuf,
    },
    /// The folder a new file would go into is a file.
    #[error("{path}: {folder} is a file, not a folder")]
    NotAFolder {
        /// The path, as given.
        path: PathBuf,
        /// The file in the folder's place.
        folder: PathBuf,
    },
    /// The path names no file: it is empty, ends in `/` or is `..`.
    #[error("{0} names a folder, not a file; give a file name")]
    NoFileName(PathBuf),
    /// What is at the path cannot be looked at.
    #[error("cannot look at {path}: {error}")]
    Inspect {
        /// The path, as given.
        path: PathBuf,
        /// Why not.
        error: std::io::Error,
    },
}

/// How an output is written, from what is at its path now.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Destination {
    /// A regular file (or none yet) at this path, the link followed: temp, then rename.
    Replace(PathBuf),
    /// A character device or FIFO: opened and written where it is.
    InPlace(PathBuf),
}

fn what_is(ft: std::fs::FileType) -> &'static str {
    if ft.is_socket() {
        "a socket"
    } else if ft.is_block_device() {
        "a block device"
    } else {
        "not a regular file"
    }
}

/// Decides how `path` is written (see the module's policy), before any work begins.
pub fn destination(path: &Path) -> Result<Destination, OutputError> {
    // "x.png/" names a folder: `file_name` would hide the slash.
    if path.as_os_str().is_empty() || path.file_name().is_none() || path.as_os_str().as_encoded_bytes().ends_with(b"/")
    {
        if path.is_dir() {
            return Err(OutputError::Folder(path.to_path_buf()));
        }
        return Err(OutputError::NoFileName(path.to_path_buf()));
    }
    match std::fs::metadata(path) {
        Ok(m) => {
            let ft = m.file_type();
            if ft.is_dir() {
                Err(OutputError::Folder(path.to_path_buf()))
            } else if ft.is_char_device() || ft.is_fifo() {
                Ok(Destination::InPlace(path.to_path_buf()))
            } else if ft.is_file() {
                // `/dev/stdout` redirected to a file, or another /proc link: the file is
                // the caller's open descriptor, so it is written through, not replaced.
                if path.starts_with("/dev") || path.starts_with("/proc") {
                    return Ok(Destination::InPlace(path.to_path_buf()));
                }
                let real = std::fs::canonicalize(path).map_err(|error| OutputError::Inspect {
                    path: path.to_path_buf(),
                    error,
                })?;
                Ok(Destination::Replace(real))
            } else {
                Err(OutputError::Unsupported {
                    path: path.to_path_buf(),
                    what: what_is(ft),
                })
            }
        }
        Err(e)
            if matches!(
                e.kind(),
                std::io::ErrorKind::NotFound | std::io::ErrorKind::NotADirectory
            ) =>
        {
            // A new path, or a link to one that does not exist yet: write the target.
            let mut target = path.to_path_buf();
            for _ in 0..40 {
                match std::fs::read_link(&target) {
                    Ok(next) => {
                        target = match target.parent() {
                            Some(dir) if next.is_relative() => dir.join(next),
                            _ => next,
                        }
                    }
                    Err(_) => break,
                }
            }
            check_folder(path, &target)?;
            Ok(Destination::Replace(target))
        }
        Err(error) => Err(OutputError::Inspect {
            path: path.to_path_buf(),
            error,
        }),
    }
}

/// The folder a new file would go into exists and is a folder.
fn check_folder(path: &Path, target: &Path) -> Result<(), OutputError> {
    let Some(folder) = target.parent().filter(|p| !p.as_os_str().is_empty()) else {
        return Ok(());
    };
    match std::fs::metadata(folder) {
        Ok(m) if m.is_dir() => Ok(()),
        Ok(_) => Err(OutputError::NotAFolder {
            path: path.to_path_buf(),
            folder: folder.to_path_buf(),
        }),
        Err(_) => Err(OutputError::NoFolder {
            path: path.to_path_buf(),
            folder: folder.to_path_buf(),
        }),
    }
}

/// Whether two paths name the same file: the same device and inode where both exist,
/// else the same place once their folders are resolved.
pub fn same_file(a: &Path, b: &Path) -> bool {
    if let (Ok(ma), Ok(mb)) = (std::fs::metadata(a), std::fs::metadata(b)) {
        return ma.dev() == mb.dev() && ma.ino() == mb.ino();
    }
    let resolved = |p: &Path| -> Option<PathBuf> {
        match destination(p).ok()? {
            Destination::Replace(t) | Destination::InPlace(t) => {
                let dir = t
                    .parent()
                    .filter(|d| !d.as_os_str().is_empty())
                    .unwrap_or(Path::new("."));
                Some(std::fs::canonicalize(dir).ok()?.join(t.file_name()?))
            }
        }
    };
    match (resolved(a), resolved(b)) {
        (Some(x), Some(y)) => x == y,
        _ => false,
    }
}

/// Writes `path` through `write` by the module's policy: for a regular file nothing
/// appears at `path` unless every byte was written.
pub fn write_atomic(path: &Path, write: impl FnOnce(&mut BufWriter<File>) -> Result<()>) -> Result<()> {
    write_output(path, false, write)
}

/// As [`write_atomic`]; with `part_of_clip`, the finished file stays registered as this
/// run's output, removed if the run is interrupted before the clip is complete.
pub(crate) fn write_output(
    path: &Path,
    part_of_clip: bool,
    write: impl FnOnce(&mut BufWriter<File>) -> Result<()>,
) -> Result<()> {
    let written = match destination(path)? {
        Destination::InPlace(target) => write_in_place(&target, write),
        Destination::Replace(target) => write_replacing(&target, part_of_clip, write),
    };
    written.with_context(|| format!("writing {}", path.display()))
}

/// Where another program (ffmpeg) writes an output, from [`write_through`].
#[derive(Debug)]
pub enum Sink {
    /// A temporary file beside the destination, created already: written by name, and
    /// renamed into place once the writing returns success.
    Named(PathBuf),
    /// A character device or FIFO, opened here: written where it is, through this file.
    Open(File),
}

/// Writes `path` by the module's policy through another program: `write` is handed
/// the [`Sink`] to give it. For a regular file nothing appears at `path` unless
/// `write` succeeded; on failure the temporary is removed.
pub fn write_through(path: &Path, write: impl FnOnce(Sink) -> Result<()>) -> Result<()> {
    let written = match destination(path)? {
        Destination::InPlace(target) => OpenOptions::new()
            .append(true)
            .open(&target)
            .context("cannot open it")
            .and_then(|file| write(Sink::Open(file))),
        Destination::Replace(target) => replace_through(&target, false, |tmp, file| {
            write(Sink::Named(tmp.to_path_buf()))?;
            Ok(file)
        }),
    };
    written.with_context(|| format!("writing {}", path.display()))
}

fn write_in_place(target: &Path, write: impl FnOnce(&mut BufWriter<File>) -> Result<()>) -> Result<()> {
    let file = OpenOptions::new().append(true).open(target).context("cannot open it")?;
    let mut w = BufWriter::new(file);
    write(&mut w)?;
    w.flush()?;
    Ok(())
}

fn write_replacing(
    target: &Path,
    part_of_clip: bool,
    write: impl FnOnce(&mut BufWriter<File>) -> Result<()>,
) -> Result<()> {
    replace_through(target, part_of_clip, |_, file| {
        let mut w = BufWriter::new(file);
        write(&mut w)?;
        w.flush()?;
        Ok(w.into_inner().map_err(|e| e.into_error())?)
    })
}

/// Creates a temporary beside `target`, has `fill` write it (given its name and the
/// open file, handed back when done), syncs it and renames it into place; on failure
/// or interruption the temporary is removed.
fn replace_through(target: &Path, part_of_clip: bool, fill: impl FnOnce(&Path, File) -> Result<File>) -> Result<()> {
    let tmp = fill_temporary(target, fill)?;
    let registry = cancel::in_progress();
    let renamed = registry.commit(&tmp, target, part_of_clip, || std::fs::rename(&tmp, target));
    if renamed.is_err() {
        discard_temporary(registry, &tmp);
    }
    Ok(renamed?)
}

/// Removes a temporary that will not be put in place and stops tracking it; one that
/// cannot be removed stays tracked, so the clean-up on the way out tries again and
/// names it.
fn discard_temporary(registry: &cancel::Registry, tmp: &Path) {
    match std::fs::remove_file(tmp) {
        Ok(()) => registry.forget(tmp),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => registry.forget(tmp),
        Err(_) => {}
    }
}

/// The temporary of `target`: hidden beside it, named for this process.
fn temporary_of(target: &Path) -> (PathBuf, PathBuf) {
    let dir = match target.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    (dir, tmp)
}

/// Creates the temporary of `target`, tracked, has `fill` write it and syncs it;
/// returns its name, still tracked (removed if the run is interrupted). On failure
/// it is removed.
fn fill_temporary(target: &Path, fill: impl FnOnce(&Path, File) -> Result<File>) -> Result<PathBuf> {
    let (dir, tmp) = temporary_of(target);
    let registry = cancel::in_progress();
    registry.track(&tmp);
    let result = (|| -> Result<()> {
        // A stop requested before the file is begun: begin nothing.
        cancel::check()?;
        let file = File::create(&tmp).with_context(|| format!("cannot create a file in {}", dir.display()))?;
        // A replaced file keeps its permissions (a private 0600 stays private).
        if let Ok(old) = std::fs::metadata(target) {
            file.set_permissions(old.permissions())?;
        }
        let file = fill(&tmp, file)?;
        file.sync_all()?;
        Ok(())
    })();
    match result {
        Ok(()) => Ok(tmp),
        Err(e) => {
            discard_temporary(registry, &tmp);
            Err(e)
        }
    }
}

/// An output written in full to its temporary but not yet in place: a command that
/// writes several outputs stages each, then puts them all in place with [`commit`],
/// so that a failure or a Ctrl+C before then leaves every one as it was. Dropped
/// uncommitted, the temporary is removed.
#[derive(Debug)]
pub struct Staged {
    /// The temporary and where it goes; None for a device or FIFO, written already.
    rename: Option<(PathBuf, PathBuf)>,
}

impl Drop for Staged {
    fn drop(&mut self) {
        if let Some((tmp, _)) = self.rename.take() {
            discard_temporary(cancel::in_progress(), &tmp);
        }
    }
}

/// Writes `path` through `write` by the module's policy, all but the rename: a
/// regular file is left in its temporary until [`commit`]; a device or FIFO is written
/// in place at once.
pub fn write_staged(path: &Path, write: impl FnOnce(&mut BufWriter<File>) -> Result<()>) -> Result<Staged> {
    let staged = match destination(path)? {
        Destination::InPlace(target) => write_in_place(&target, write).map(|()| Staged { rename: None }),
        Destination::Replace(target) => fill_temporary(&target, |_, file| {
            let mut w = BufWriter::new(file);
            write(&mut w)?;
            w.flush()?;
            Ok(w.into_inner().map_err(|e| e.into_error())?)
        })
        .map(|tmp| Staged {
            rename: Some((tmp, target)),
        }),
    };
    staged.with_context(|| format!("writing {}", path.display()))
}

/// Puts every staged output in place, all under one hold of the registry: a signal's
/// clean-up sees all of them in place or none. A stop asked for before then renames
/// nothing (the temporaries go when the staged outputs are dropped).
pub fn commit(staged: Vec<Staged>) -> Result<()> {
    let mut renames: Vec<(PathBuf, PathBuf)> = Vec::new();
    for mut s in staged {
        renames.extend(s.rename.take());
    }
    let registry = cancel::in_progress();
    let result = registry.commit_all(&renames);
    if result.is_err() {
        for (tmp, _) in &renames {
            discard_temporary(registry, tmp);
        }
    }
    result
}

/// The CSV header of `simulate --csv`.
pub const CSV_HEADER: &str = "t,q1,dq1,q2,dq2,tau,E_minus_Etop,V,mode";

/// The columns `simulate --csv` adds when the hardware is not ideal: what the
/// controller read, the torque it asked for, and the disturbance torques.
pub(crate) const CSV_HARDWARE_COLUMNS: &str =
    "q1_measured,dq1_measured,q2_measured,dq2_measured,tau_desired,tau_pulse1,tau_pulse2";

/// The CSV header, with the hardware columns or without.
pub fn csv_header(hardware: bool) -> String {
    if hardware {
        format!("{CSV_HEADER},{CSV_HARDWARE_COLUMNS}")
    } else {
        CSV_HEADER.to_string()
    }
}

/// One CSV row, every number as [`number`] prints it; with `hardware`, the hardware
/// columns of [`csv_header`] too (the measurement is the true state where the sensors
/// are exact).
pub fn csv_row(w: &mut (impl Write + ?Sized), s: &Sample, hardware: bool) -> std::io::Result<()> {
    let x = s.state;
    write!(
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
    )?;
    if hardware {
        let m = s.measured.unwrap_or(x);
        write!(
            w,
            ",{},{},{},{},{},{},{}",
            number(m.q1),
            number(m.dq1),
            number(m.q2),
            number(m.dq2),
            number(s.tau_desired),
            number(s.disturbance[0]),
            number(s.disturbance[1])
        )?;
    }
    writeln!(w)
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

/// Writes RGBA8 pixels as a PNG, by the output policy.
pub fn write_png(path: &Path, width: u32, height: u32, rgba: &[u8]) -> Result<()> {
    write_output(path, false, |w| encode_png(w, width, height, rgba))
}

/// Writes RGBA8 pixels as a PNG, by the output policy, all but the rename (see
/// [`Staged`]).
pub fn stage_png(path: &Path, width: u32, height: u32, rgba: &[u8]) -> Result<Staged> {
    write_staged(path, |w| encode_png(w, width, height, rgba))
}

/// Writes one frame of a clip as a PNG: removed again if the clip is not completed.
pub fn write_frame_png(path: &Path, width: u32, height: u32, rgba: &[u8]) -> Result<()> {
    write_output(path, true, |w| encode_png(w, width, height, rgba))
}

/// Every PNG is encoded with fdeflate's fastest deflate and the Up filter on every
/// row (the `png` crate's `Compression::Fastest`); still lossless. Measured on a
/// 1280x720 export frame (`cargo bench --bench frame -- png`): 2.1 ms and 468 KB,
/// against 3.7 ms and 259 KB with the adaptive filter (which tries all five filters
/// on each row), 13.8 ms and 221 KB for zlib level 1, 66 ms and 172 KB for level 6.
/// A clip's frames are encoded while the next ones render on the same two cores, so
/// the encoder's time is the clip's; `render` writes the same bytes as `export`.
fn encode_png(w: &mut BufWriter<File>, width: u32, height: u32, rgba: &[u8]) -> Result<()> {
    let mut encoder = png::Encoder::new(w, width, height);
    encoder.set_color(png::ColorType::Rgba);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.set_deflate_compression(png::DeflateCompression::FdeflateUltraFast);
    encoder.set_filter(png::Filter::Up);
    let mut writer = encoder.write_header()?;
    writer.write_image_data(rgba)?;
    writer.finish()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_kind_of_path_gets_its_policy() {
        let dir = tempfile::tempdir().expect("temp dir");
        let file = dir.path().join("a.csv");
        std::fs::write(&file, "old").expect("write");
        let real = std::fs::canonicalize(&file).expect("canonical");
        assert_eq!(destination(&file).expect("file"), Destination::Replace(real.clone()));
        let link = dir.path().join("link.csv");
        std::os::unix::fs::symlink(&file, &link).expect("symlink");
        assert_eq!(destination(&link).expect("link"), Destination::Replace(real));
        let new = dir.path().join("new.csv");
        assert_eq!(destination(&new).expect("new"), Destination::Replace(new.clone()));
        let null = Path::new("/dev/null");
        assert_eq!(
            destination(null).expect("device"),
            Destination::InPlace(null.to_path_buf())
        );
        assert!(matches!(destination(dir.path()), Err(OutputError::Folder(_))));
        let socket = dir.path().join("s");
        let _listener = std::os::unix::net::UnixListener::bind(&socket).expect("socket");
        assert!(matches!(
            destination(&socket),
            Err(OutputError::Unsupported { what: "a socket", .. })
        ));
        assert!(matches!(
            destination(&file.join("x.csv")),
            Err(OutputError::NotAFolder { .. })
        ));
        assert!(matches!(
            destination(&dir.path().join("no/x.csv")),
            Err(OutputError::NoFolder { .. })
        ));
    }

    #[test]
    fn a_failed_write_leaves_the_old_file_and_no_temporary() {
        let dir = tempfile::tempdir().expect("temp dir");
        let file = dir.path().join("a.csv");
        std::fs::write(&file, "old").expect("write");
        let result = write_atomic(&file, |w| {
            w.write_all(b"half")?;
            anyhow::bail!("the writer failed")
        });
        assert!(result.is_err());
        assert_eq!(std::fs::read_to_string(&file).expect("read"), "old");
        assert_eq!(std::fs::read_dir(dir.path()).expect("dir").count(), 1);
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&file, std::fs::Permissions::from_mode(0o600)).expect("chmod");
        write_atomic(&file, |w| Ok(w.write_all(b"new")?)).expect("written");
        assert_eq!(std::fs::read_to_string(&file).expect("read"), "new");
        let mode = std::fs::metadata(&file).expect("meta").permissions().mode();
        assert_eq!(mode & 0o777, 0o600, "the replaced file keeps its permissions");
    }

    #[test]
    fn pngs_read_back_pixel_for_pixel() {
        // Flat runs, edges, a gradient and noise, with every alpha: what the fast
        // filter and deflate must keep exactly.
        let (w, h) = (37u32, 23u32);
        let mut state = 0x9e37_79b9_u32;
        let rgba: Vec<u8> = (0..w * h * 4)
            .map(|i| {
                let (p, c) = (i / 4, i % 4);
                let (x, y) = (p % w, p / w);
                state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                match (y / 6, c) {
                    (0, _) => 40,
                    (1, _) => {
                        if x < 18 {
                            0
                        } else {
                            255
                        }
                    }
                    (2, _) => (x * 7 + c * 30) as u8,
                    _ => (state >> 24) as u8,
                }
            })
            .collect();
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("p.png");
        write_png(&path, w, h, &rgba).expect("written");
        let decoder = png::Decoder::new(std::io::BufReader::new(File::open(&path).expect("open")));
        let mut reader = decoder.read_info().expect("a PNG");
        let mut back = vec![0; reader.output_buffer_size().expect("size")];
        let info = reader.next_frame(&mut back).expect("a frame");
        assert_eq!((info.width, info.height, info.color_type), (w, h, png::ColorType::Rgba));
        assert_eq!(back, rgba);
    }

    #[test]
    fn same_file_sees_through_links_and_relative_names() {
        let dir = tempfile::tempdir().expect("temp dir");
        let file = dir.path().join("m.png");
        let link = dir.path().join("l.png");
        std::os::unix::fs::symlink(&file, &link).expect("symlink");
        // Neither exists yet: compared by where they would be written.
        assert!(same_file(&file, &dir.path().join(".").join("m.png")));
        assert!(same_file(&file, &link));
        std::fs::write(&file, "x").expect("write");
        assert!(same_file(&file, &link));
        assert!(!same_file(&file, &dir.path().join("other.png")));
    }

    mod number_notation {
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
}
