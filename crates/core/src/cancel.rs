//! Interruption: a flag that the long loops poll, and the registry of what this run is
//! writing (temporary files, the frames of a clip, folders it made, the encoder
//! processes writing them), all removed (or killed) when the run is interrupted or
//! fails, so nothing half-written is left behind.
//!
//! The signal handlers themselves live at the edge (`cli`); this module only keeps the
//! state, so the library's loops can stop without knowing about signals.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicI32, Ordering};
use std::sync::{Mutex, MutexGuard};

use thiserror::Error;

/// SIGINT's number: Ctrl+C.
pub const SIGINT: i32 = 2;
/// SIGTERM's number: `kill`'s default.
pub const SIGTERM: i32 = 15;

/// The signal that asked this run to stop; 0 while none has.
static SIGNAL: AtomicI32 = AtomicI32::new(0);

/// What this process is writing.
static IN_PROGRESS: Registry = Registry::new();

/// The run was stopped by a signal; its exit code is 128 + the signal's number.
#[derive(Debug, Clone, Copy, Error, PartialEq, Eq)]
#[error("interrupted by {}; no partial output left", signal_name(*signal))]
pub struct Interrupted {
    /// The signal's number ([`SIGINT`] or [`SIGTERM`]).
    pub signal: i32,
}

impl Interrupted {
    /// The shell's convention: 130 for SIGINT, 143 for SIGTERM.
    pub fn exit_code(&self) -> i32 {
        128 + self.signal
    }
}

fn signal_name(signal: i32) -> String {
    match signal {
        SIGINT => "SIGINT (Ctrl+C)".to_string(),
        SIGTERM => "SIGTERM".to_string(),
        n => format!("signal {n}"),
    }
}

/// Records that `signal` asked the run to stop; the first signal is the one kept.
/// Returns true if this was the first.
pub fn request(signal: i32) -> bool {
    SIGNAL
        .compare_exchange(0, signal, Ordering::SeqCst, Ordering::SeqCst)
        .is_ok()
}

/// `Err` once a stop was requested: the long loops call this between chunks of work.
pub fn check() -> Result<(), Interrupted> {
    match SIGNAL.load(Ordering::SeqCst) {
        0 => Ok(()),
        signal => Err(Interrupted { signal }),
    }
}

/// The process's registry of paths being written.
pub fn in_progress() -> &'static Registry {
    &IN_PROGRESS
}

#[derive(Debug, Clone, PartialEq, Eq)]
enum Entry {
    File(PathBuf),
    /// A folder this run created: removed only if it is empty by then.
    Folder(PathBuf),
    /// A child process writing one of the files (ffmpeg): killed before the files go,
    /// so that it cannot create its output again after the clean-up.
    Process(u32),
}

/// Paths being written, in the order begun, to remove if the run does not finish.
#[derive(Debug, Default)]
pub struct Registry(Mutex<Vec<Entry>>);

/// The registry's lock, held: nothing is begun or renamed into place meanwhile.
pub struct Held {
    _lock: MutexGuard<'static, Vec<Entry>>,
    /// What the clean-up could not remove.
    pub left_behind: Vec<LeftBehind>,
}

/// A path being written that the clean-up could not remove: the user has to.
#[derive(Debug, Error)]
#[error("could not remove the partial output {}: {error}; delete it by hand", path.display())]
pub struct LeftBehind {
    /// The file or folder left behind.
    pub path: PathBuf,
    /// Why it could not be removed.
    pub error: std::io::Error,
}

impl Registry {
    /// An empty registry.
    pub const fn new() -> Self {
        Self(Mutex::new(Vec::new()))
    }

    fn list(&self) -> MutexGuard<'_, Vec<Entry>> {
        // A panic while holding the lock leaves a list that is still valid.
        self.0.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    /// A file being written: removed by [`Self::remove_all`] unless forgotten first.
    pub fn track(&self, path: &Path) {
        self.list().push(Entry::File(path.to_path_buf()));
    }

    /// A folder this run created: removed by [`Self::remove_all`] when empty.
    pub fn track_folder(&self, path: &Path) {
        self.list().push(Entry::Folder(path.to_path_buf()));
    }

    /// Starts a child process writing this run's output, tracked from its start (under
    /// the lock, so a signal's clean-up comes before it or kills it): killed by
    /// [`Self::remove_all`] unless it was reaped through [`Self::reap`] first.
    pub fn spawn_tracked(&self, command: &mut std::process::Command) -> std::io::Result<std::process::Child> {
        let mut list = self.list();
        let child = command.spawn()?;
        list.push(Entry::Process(child.id()));
        Ok(child)
    }

    /// Runs `try_wait` under the lock and, once it returns the process's exit (which
    /// reaps it), forgets the process. Under the lock, a signal's clean-up never kills
    /// a process id that was reaped, and perhaps reused, already.
    pub fn reap<T>(&self, pid: u32, try_wait: impl FnOnce() -> Option<T>) -> Option<T> {
        let mut list = self.list();
        let exited = try_wait();
        if exited.is_some() {
            list.retain(|e| *e != Entry::Process(pid));
        }
        exited
    }

    /// The path is finished, or already removed: no longer this run's to clean up.
    pub fn forget(&self, path: &Path) {
        self.list()
            .retain(|e| !matches!(e, Entry::File(p) | Entry::Folder(p) if p == path));
    }

    /// Runs `rename` under the lock, then forgets `from` and, with `keep_tracked`,
    /// tracks `to` as part of a larger output (a clip's frame). Under the lock, a
    /// signal's clean-up sees the file on one side of the rename only.
    pub fn commit(
        &self,
        from: &Path,
        to: &Path,
        keep_tracked: bool,
        rename: impl FnOnce() -> std::io::Result<()>,
    ) -> std::io::Result<()> {
        let mut list = self.list();
        let result = rename();
        if result.is_ok() {
            list.retain(|e| !matches!(e, Entry::File(p) if p == from));
            if keep_tracked {
                list.push(Entry::File(to.to_path_buf()));
            }
        }
        result
    }

    /// Renames each temporary onto its target, all under the lock, and forgets them:
    /// a signal's clean-up comes before all of them or after. A stop asked for
    /// already renames none ([`Interrupted`]); a failed rename stops at it, the
    /// earlier ones done.
    pub fn commit_all(&self, renames: &[(PathBuf, PathBuf)]) -> anyhow::Result<()> {
        let mut list = self.list();
        check()?;
        for (from, to) in renames {
            std::fs::rename(from, to)
                .map_err(|e| anyhow::anyhow!("cannot move {} onto {}: {e}", from.display(), to.display()))?;
            list.retain(|e| !matches!(e, Entry::File(p) if p == from));
        }
        Ok(())
    }

    /// Everything tracked is finished output (a clip that completed): keep it.
    pub fn keep_all(&self) {
        self.list().clear();
    }

    /// Kills the processes still tracked, then removes every path being written,
    /// newest first. A file gone already is removed; a folder that holds the user's own
    /// files stays, as it should; any other failure is returned, for the user to hear.
    #[must_use = "a partial output left behind is the user's to delete: say so"]
    pub fn remove_all(&self) -> Vec<LeftBehind> {
        use std::io::ErrorKind::{DirectoryNotEmpty, NotFound};
        let mut list = self.list();
        for entry in list.iter() {
            if let Entry::Process(pid) = *entry {
                kill_and_reap(pid);
            }
        }
        let mut left_behind = Vec::new();
        for entry in list.drain(..).rev() {
            let (path, removed) = match entry {
                Entry::Process(_) => continue,
                Entry::File(p) => {
                    let removed = std::fs::remove_file(&p);
                    (p, removed)
                }
                Entry::Folder(p) => {
                    let removed = std::fs::remove_dir(&p);
                    (p, removed)
                }
            };
            match removed {
                Err(e) if !matches!(e.kind(), NotFound | DirectoryNotEmpty) => {
                    left_behind.push(LeftBehind { path, error: e });
                }
                _ => {}
            }
        }
        left_behind
    }
}

/// Kills the child `pid` and waits for it to end, so that it writes nothing more.
fn kill_and_reap(pid: u32) {
    let Ok(pid) = libc::pid_t::try_from(pid) else {
        return;
    };
    // SAFETY: plain system calls on a child of this process that has not been reaped
    // (the registry forgets a process under its lock when it is reaped); a null status
    // pointer is allowed.
    unsafe {
        libc::kill(pid, libc::SIGKILL);
        libc::waitpid(pid, std::ptr::null_mut(), 0);
    }
}

/// Removes everything this process was writing and keeps the lock, so that the caller
/// can exit before anything new is begun or renamed into place.
pub fn remove_all_and_hold() -> Held {
    let left_behind = IN_PROGRESS.remove_all();
    Held {
        _lock: IN_PROGRESS.list(),
        left_behind,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn remove_all_deletes_tracked_files_and_empty_folders_only() {
        let registry = Registry::new();
        let dir = tempfile::tempdir().expect("temp dir");
        let made = dir.path().join("made");
        std::fs::create_dir(&made).expect("mkdir");
        let partial = made.join("frame_00000.png");
        std::fs::write(&partial, b"x").expect("write");
        let kept = dir.path().join("kept");
        std::fs::create_dir(&kept).expect("mkdir");
        std::fs::write(kept.join("user.txt"), b"mine").expect("write");
        let done = dir.path().join("done.csv");
        std::fs::write(&done, b"x").expect("write");
        registry.track_folder(&made);
        registry.track(&partial);
        registry.track_folder(&kept);
        registry.track(&done);
        registry.forget(&done);
        assert!(registry.remove_all().is_empty(), "nothing left behind");
        assert!(!made.exists() && !partial.exists());
        assert!(kept.join("user.txt").exists(), "a folder with other files stays");
        assert!(done.exists(), "a forgotten file is finished output");
    }

    #[test]
    fn a_committed_frame_stays_tracked_and_its_temporary_is_forgotten() {
        let registry = Registry::new();
        let dir = tempfile::tempdir().expect("temp dir");
        let (tmp, frame) = (dir.path().join(".f.tmp"), dir.path().join("f.png"));
        std::fs::write(&tmp, b"x").expect("write");
        registry.track(&tmp);
        registry
            .commit(&tmp, &frame, true, || std::fs::rename(&tmp, &frame))
            .expect("rename");
        assert!(registry.remove_all().is_empty(), "nothing left behind");
        assert!(!frame.exists(), "a frame of an unfinished clip is removed");
    }

    #[test]
    fn a_tracked_process_is_killed_and_a_reaped_one_is_forgotten() {
        let registry = Registry::new();
        let mut running = registry
            .spawn_tracked(std::process::Command::new("sleep").arg("60"))
            .expect("sleep");
        let mut done = registry
            .spawn_tracked(&mut std::process::Command::new("true"))
            .expect("true");
        let status = loop {
            if let Some(s) = registry.reap(done.id(), || done.try_wait().ok().flatten()) {
                break s;
            }
            std::thread::sleep(std::time::Duration::from_millis(5));
        };
        assert!(status.success());
        assert_eq!(*registry.list(), [Entry::Process(running.id())]);
        assert!(registry.remove_all().is_empty(), "a process leaves no path behind");
        assert!(registry.list().is_empty());
        // Killed and reaped by the clean-up: gone, long before its 60 s are up.
        assert!(!std::path::Path::new(&format!("/proc/{}", running.id())).exists());
        assert!(running.wait().is_err(), "already reaped: no child left to wait for");
    }

    #[test]
    fn a_path_that_cannot_be_removed_is_left_behind_and_named() {
        let registry = Registry::new();
        let dir = tempfile::tempdir().expect("temp dir");
        // A folder where a file was expected: remove_file refuses it, whoever runs this.
        let folder = dir.path().join("frame_00000.png");
        std::fs::create_dir(&folder).expect("mkdir");
        registry.track(&folder);
        registry.track(&dir.path().join("gone.png"));
        let left = registry.remove_all();
        assert_eq!(left.len(), 1, "{left:?}");
        assert_eq!(left[0].path, folder);
        let text = left[0].to_string();
        assert!(
            text.starts_with(&format!("could not remove the partial output {}: ", folder.display())),
            "{text}"
        );
        assert!(text.ends_with("; delete it by hand"), "{text}");
        assert!(registry.list().is_empty());
    }

    #[test]
    fn interrupted_exit_codes_follow_the_shell() {
        assert_eq!(Interrupted { signal: SIGINT }.exit_code(), 130);
        assert_eq!(Interrupted { signal: SIGTERM }.exit_code(), 143);
    }
}
