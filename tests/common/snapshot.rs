//! Regression images: compare with a reference in tests/snapshots/ per pixel, with a
//! threshold and a count of pixels allowed to fail. On a mismatch NAME.new.png and
//! NAME.diff.png are written beside the reference; `UPDATE_SNAPSHOTS=1 cargo test`
//! rewrites the references. References come from Mesa's lavapipe, as CI's.

use std::path::{Path, PathBuf};

/// Per pixel: a channel off by more than THRESHOLD fails the pixel; up to
/// MAX_FAILED_FRACTION of the pixels may fail (text antialiasing, rasterizer jitter).
pub const THRESHOLD: u8 = 24;
pub const MAX_FAILED_FRACTION: f64 = 0.002;

pub fn read_png(path: &Path) -> Option<(u32, u32, Vec<u8>)> {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).ok()?));
    let mut reader = decoder.read_info().ok()?;
    let mut buf = vec![0; reader.output_buffer_size()?];
    let info = reader.next_frame(&mut buf).ok()?;
    buf.truncate(info.buffer_size());
    Some((info.width, info.height, buf))
}

fn write_png(path: &Path, w: u32, h: u32, rgba: &[u8]) {
    pendubot_core::output::write_png(path, w, h, rgba).expect("png written");
}

#[track_caller]
pub fn check_snapshot(name: &str, [w, h]: [u32; 2], rgba: &[u8]) {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/snapshots");
    let reference = dir.join(format!("{name}.png"));
    let new = dir.join(format!("{name}.new.png"));
    let diff = dir.join(format!("{name}.diff.png"));
    let update = std::env::var("UPDATE_SNAPSHOTS").is_ok_and(|v| v == "1" || v == "true");
    if update {
        write_png(&reference, w, h, rgba);
        remove_stale(&new);
        remove_stale(&diff);
        return;
    }
    let Some((rw, rh, old)) = read_png(&reference) else {
        write_png(&new, w, h, rgba);
        panic!(
            "no reference {}: wrote {}; run UPDATE_SNAPSHOTS=1 cargo test to accept it",
            reference.display(),
            new.display()
        );
    };
    assert_eq!((rw, rh), (w, h), "{name}: size changed");
    let mut failed = 0usize;
    let mut diff_img = vec![0u8; rgba.len()];
    for (i, (a, b)) in rgba.chunks_exact(4).zip(old.chunks_exact(4)).enumerate() {
        let bad = a.iter().zip(b).any(|(x, y)| x.abs_diff(*y) > THRESHOLD);
        let px = &mut diff_img[4 * i..4 * i + 4];
        if bad {
            failed += 1;
            px.copy_from_slice(&[255, 0, 255, 255]);
        } else {
            px.copy_from_slice(&[a[0] / 4, a[1] / 4, a[2] / 4, 255]);
        }
    }
    let allowed = (MAX_FAILED_FRACTION * f64::from(w * h)) as usize;
    if failed > allowed {
        write_png(&new, w, h, rgba);
        write_png(&diff, w, h, &diff_img);
        panic!(
            "{name}: {failed} pixels differ (allowed {allowed}); see {} and {}",
            new.display(),
            diff.display()
        );
    }
    remove_stale(&new);
    remove_stale(&diff);
}

/// Removes a `.new.png` or `.diff.png` of an earlier failure, if there is one.
fn remove_stale(path: &Path) {
    match std::fs::remove_file(path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => panic!("cannot remove {}: {e}", path.display()),
        _ => {}
    }
}
