//! Interruption: the stop tokens that the long loops poll, and the registry of what this
//! run is writing (temporary files, the frames of a clip, folders it made, the encoder
//! processes writing them), all removed (or killed) when the run is interrupted or
//! fails, so nothing half-written is left behind.
//!
//! One mechanism stops every long computation. A [`Stop`] token is handed to the work
//! (a map, a protocol's runs, a clip), which polls it between chunks and ends through
//! its normal error path with [`Interrupted`]. The process has one token of its own,
//! [`Stop::process`], which the signal handlers set; work given no token polls that
//! one. A background job makes a fresh token ([`Stop::new`]), stopped when its owner
//! cancels it and also when the process's token is set, so that Ctrl+C reaches every
//! job.
//!
//! The signal handlers themselves live at the edge (`cli`); this module only keeps the
//! state, so the library's loops can stop without knowing about signals.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicI32, Ordering};
use std::sync::{Arc, LazyLock, Mutex, MutexGuard};

use thiserror::Error;

/// SIGINT's number: Ctrl+C.
pub const SIGINT: i32 = 2;
/// SIGTERM's number: `kill`'s default.
pub const SIGTERM: i32 = 15;

/// A token's reason while nothing asked it to stop.
const RUNNING: i32 = 0;
/// A token's reason once its owner cancelled it (signals are positive).
const CANCELLED: i32 = -1;

/// The process's own token: the signal handlers set it.
static PROCESS: LazyLock<Stop> = LazyLock::new(|| Stop(Arc::new(Flag::new(None))));

/// What this process is writing.
static IN_PROGRESS: Registry = Registry::new();

/// Why a piece of work stopped before its end.
#[derive(Debug, Clone, Copy, Error, PartialEq, Eq)]
pub enum Interrupted {
    /// A signal asked the process to stop: its number.
    #[error("interrupted by {}; no partial output left", signal_name(*.0))]
    Signal(i32),
    /// The token's owner stopped the work: a newer job replaces it, or nobody waits
    /// for its result any more.
    #[error("stopped before the end")]
    Cancelled,
}

impl Interrupted {
    /// The exit code of a process stopped by a signal, by the shell's convention: 128 +
    /// the signal's number (130 for SIGINT, 143 for SIGTERM). A cancelled job ends no
    /// process: none.
    pub fn exit_code(&self) -> Option<i32> {
        match self {
            Interrupted::Signal(signal) => Some(128 + signal),
            Interrupted::Cancelled => None,
        }
    }

    fn of(reason: i32) -> Option<Interrupted> {
        match reason {
            RUNNING => None,
            CANCELLED => Some(Interrupted::Cancelled),
            signal => Some(Interrupted::Signal(signal)),
        }
    }
}

fn signal_name(signal: i32) -> String {
    match signal {
        SIGINT => "SIGINT (Ctrl+C)".to_string(),
        SIGTERM => "SIGTERM".to_string(),
        n => format!("signal {n}"),
    }
}

/// A stop request that long loops poll; cloning it gives another handle on the same
/// request. The first reason given is the one kept.
#[derive(Debug, Clone)]
pub struct Stop(Arc<Flag>);

#[derive(Debug)]
struct Flag {
    /// [`RUNNING`], [`CANCELLED`] or the number of the signal that asked.
    reason: AtomicI32,
    /// A token whose stop stops this one too (the process's, for a job's token).
    parent: Option<Stop>,
}

impl Flag {
    fn new(parent: Option<Stop>) -> Self {
        Self {
            reason: AtomicI32::new(RUNNING),
            parent,
        }
    }
}

impl Stop {
    /// The process's token: set by the signal handlers, polled by work given no token
    /// of its own.
    pub fn process() -> &'static Stop {
        &PROCESS
    }

    /// A fresh token for one piece of work: stopped by [`Self::cancel`], or when the
    /// process's token is.
    pub fn new() -> Stop {
        Stop(Arc::new(Flag::new(Some(Stop::process().clone()))))
    }

    /// Records that `signal` asked the work to stop. Returns true if this was the first
    /// request.
    pub fn request(&self, signal: i32) -> bool {
        self.set(signal)
    }

    /// Stops the work without a signal (a job replaced or dropped). Returns true if this
    /// was the first request.
    pub fn cancel(&self) -> bool {
        self.set(CANCELLED)
    }

    fn set(&self, reason: i32) -> bool {
        self.0
            .reason
            .compare_exchange(RUNNING, reason, Ordering::SeqCst, Ordering::SeqCst)
            .is_ok()
    }

    /// `Err` once a stop was requested, of this token or of its parent: the long loops
    /// call this between chunks of work.
    pub fn check(&self) -> Result<(), Interrupted> {
        match Interrupted::of(self.0.reason.load(Ordering::SeqCst)) {
            Some(stopped) => Err(stopped),
            None => self.0.parent.as_ref().map_or(Ok(()), Stop::check),
        }
    }

    /// Whether a stop was requested (see [`Self::check`]).
    pub fn is_stopped(&self) -> bool {
        self.check().is_err()
    }
}

impl Default for Stop {
    /// A fresh token, as [`Stop::new`].
    fn default() -> Self {
        Stop::new()
    }
}

/// The process's token checked ([`Stop::process`]): for the loops that are given no
/// token of their own.
pub fn check() -> Result<(), Interrupted> {
    Stop::process().check()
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
        assert_eq!(Interrupted::Signal(SIGINT).exit_code(), Some(130));
        assert_eq!(Interrupted::Signal(SIGTERM).exit_code(), Some(143));
        assert_eq!(Interrupted::Cancelled.exit_code(), None);
        assert_eq!(
            Interrupted::Signal(SIGINT).to_string(),
            "interrupted by SIGINT (Ctrl+C); no partial output left"
        );
    }

    #[test]
    fn a_token_keeps_its_first_reason_and_its_clones_share_it() {
        let stop = Stop::new();
        let clone = stop.clone();
        assert_eq!(clone.check(), Ok(()));
        assert!(stop.cancel());
        assert!(!clone.request(SIGTERM), "the first reason is kept");
        assert_eq!(clone.check(), Err(Interrupted::Cancelled));
        assert!(clone.is_stopped());
        // Another fresh token is not stopped, nor is the process.
        assert!(!Stop::new().is_stopped());
        assert_eq!(check(), Ok(()));
    }

    #[test]
    fn a_fresh_token_sees_its_parents_stop() {
        let parent = Stop(Arc::new(Flag::new(None)));
        let child = Stop(Arc::new(Flag::new(Some(parent.clone()))));
        assert!(parent.request(SIGINT));
        assert_eq!(child.check(), Err(Interrupted::Signal(SIGINT)));
        // A child's own stop does not reach its parent.
        let other = Stop(Arc::new(Flag::new(Some(Stop(Arc::new(Flag::new(None)))))));
        other.cancel();
        assert_eq!(other.0.parent.as_ref().map(Stop::is_stopped), Some(false));
    }
}
