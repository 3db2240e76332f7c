//! Video clips through `ffmpeg` (found on `PATH`; Debian's package `ffmpeg`): the raw
//! RGBA frames are piped to its standard input and encoded as H.264 in MP4 or VP9 in
//! WebM, yuv420p, at the clip's frame rate.
//!
//! ffmpeg writes the file that [`pendubot_core::output::write_through`] hands it (a temporary beside
//! the destination, or a device or FIFO opened here), so the output policy of every
//! other file holds for video too. The process is registered with the cancellation
//! registry, which kills it on Ctrl+C before the files are removed.

use std::ffi::OsString;
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, ExitStatus, Stdio};

use thiserror::Error;

use pendubot_core::cancel::{self, Interrupted};
use pendubot_core::output::Sink;

/// The container and codec of a clip, from the file name's extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VideoFormat {
    /// H.264 (libx264) in MP4.
    Mp4,
    /// VP9 (libvpx-vp9) in WebM.
    WebM,
}

impl VideoFormat {
    /// `.mp4` or `.webm`, in any case; `None` for any other name.
    pub fn of(path: &Path) -> Option<Self> {
        let ext = path.extension()?.to_str()?;
        if ext.eq_ignore_ascii_case("mp4") {
            Some(Self::Mp4)
        } else if ext.eq_ignore_ascii_case("webm") {
            Some(Self::WebM)
        } else {
            None
        }
    }

    pub(crate) fn name(self) -> &'static str {
        match self {
            Self::Mp4 => "MP4",
            Self::WebM => "WebM",
        }
    }

    /// ffmpeg's name of the encoder.
    pub fn encoder(self) -> &'static str {
        match self {
            Self::Mp4 => "libx264",
            Self::WebM => "libvpx-vp9",
        }
    }

    /// ffmpeg's name of the muxer (given explicitly: the temporary's name ends in
    /// `.tmp-PID`, from which ffmpeg could not guess it).
    fn muxer(self) -> &'static str {
        match self {
            Self::Mp4 => "mp4",
            Self::WebM => "webm",
        }
    }

    /// The encoder's settings, chosen for the app's frames: flat colours, thin lines and
    /// text, little motion outside the arm and the traces' heads.
    fn codec_args(self) -> &'static [&'static str] {
        match self {
            // CRF 20 keeps the text and 1-pixel lines sharp at about 1 Mbit/s for
            // 1280x720; `animation` suits flat areas; `veryfast` makes the same size
            // as `medium` here, faster: the encoder shares two cores with the
            // software rasterizer.
            Self::Mp4 => &[
                "-c:v",
                "libx264",
                "-preset",
                "veryfast",
                "-tune",
                "animation",
                "-crf",
                "20",
            ],
            // Constant quality (`-b:v 0` with a CRF). libvpx's `realtime` at speed 6
            // encodes these frames ten times faster than `good` at speed 5 (1.7 s
            // against 19 s for 121 frames of 1280x720 on the development machine), for
            // a file a quarter larger and no difference to be seen.
            Self::WebM => &[
                "-c:v",
                "libvpx-vp9",
                "-b:v",
                "0",
                "-crf",
                "32",
                "-deadline",
                "realtime",
                "-cpu-used",
                "6",
                "-row-mt",
                "1",
            ],
        }
    }
}

/// A video that cannot be made, or whose making failed.
#[derive(Debug, Error)]
pub enum VideoError {
    #[error(
        "ffmpeg is not on PATH; install it (Debian's package ffmpeg: apt-get install ffmpeg) or put the folder that holds ffmpeg on PATH"
    )]
    Missing,
    #[error("cannot run ffmpeg from PATH: {0}")]
    Start(#[source] std::io::Error),
    #[error(
        "the ffmpeg on PATH has no {encoder} encoder, which {format} needs; install Debian's package ffmpeg (apt-get install ffmpeg), which has it"
    )]
    NoEncoder {
        encoder: &'static str,
        format: &'static str,
    },
    #[error(
        "--size {w}x{h}: an MP4 or WebM clip needs an even width and height (yuv420p keeps colour at half the resolution in both directions); give e.g. --size {}x{}",
        w + w % 2,
        h + h % 2
    )]
    OddSize { w: u32, h: u32 },
    #[error(
        "--size {w}x{h}: ffmpeg's encoders take at most {MAX_SIDE} pixels a side, and a picture whose (w + 128) (h + 128) is at most {MAX_PADDED_PIXELS} (about 16000x16000); give a smaller --size, e.g. 7680x4320"
    )]
    TooLarge { w: u32, h: u32 },
    /// The clip's output could not take the bytes (a full disk, `/dev/full`, a
    /// read-only or foreign file system): the user's to fix.
    #[error("ffmpeg could not write the clip: {tail}; free some space or give another --out")]
    Write { tail: String },
    /// ffmpeg said nothing and exited with 0, yet its file is not a whole clip.
    #[error("ffmpeg ended without an error, but the clip it wrote is incomplete ({reason})")]
    Incomplete { reason: String },
    #[error("ffmpeg failed ({status}){}", if tail.is_empty() { String::new() } else { format!(": {tail}") })]
    Failed { status: String, tail: String },
    #[error("ffmpeg stopped reading the frames before the clip was complete")]
    InputClosed,
    #[error("cannot hand a frame to ffmpeg: {0}")]
    Pipe(#[source] std::io::Error),
    #[error("waiting for ffmpeg: {0}")]
    Wait(#[source] std::io::Error),
    /// Ctrl+C while ffmpeg was finishing the file: it was killed.
    #[error("{0}")]
    Interrupted(#[source] Interrupted),
}

impl VideoError {
    /// A failure of the machine (the encoder failed or crashed), not of the input:
    /// the user cannot fix it by changing the command.
    pub fn is_machine(&self) -> bool {
        matches!(
            self,
            Self::Failed { .. } | Self::Incomplete { .. } | Self::InputClosed | Self::Pipe(_) | Self::Wait(_)
        )
    }
}

/// The program run: `ffmpeg` as found on `PATH`.
const FFMPEG: &str = "ffmpeg";

/// The last bytes of ffmpeg's standard error kept for a failure's message.
const TAIL_BYTES: usize = 2000;

/// The largest side libx264 and libvpx-vp9 encode (both refuse 16386).
pub const MAX_SIDE: u32 = 16384;
/// ffmpeg's bound on any picture it handles (`av_image_check_size`): eight bytes a
/// pixel of the picture with 128 pixels of margin each way must stay under 2^31 - 1.
pub const MAX_PADDED_PIXELS: u64 = (i32::MAX as u64) / 8;

/// The operating system's words for an output that cannot take the bytes, as ffmpeg
/// prints them: the user's output to change, not a failure of the machine.
const WRITE_ERRORS: [&str; 5] = [
    "No space left on device",
    "Disk quota exceeded",
    "File too large",
    "Read-only file system",
    "Permission denied",
];

/// Refuses a frame size yuv420p cannot hold (odd sides), and checks that ffmpeg is on
/// `PATH` with the encoder `format` needs: before any work, so that a clip is never
/// rendered for nothing.
pub fn check(format: VideoFormat, size: [u32; 2]) -> Result<(), VideoError> {
    let [w, h] = size;
    if w % 2 == 1 || h % 2 == 1 {
        return Err(VideoError::OddSize { w, h });
    }
    if w > MAX_SIDE || h > MAX_SIDE || (u64::from(w) + 128) * (u64::from(h) + 128) > MAX_PADDED_PIXELS {
        return Err(VideoError::TooLarge { w, h });
    }
    let output = Command::new(FFMPEG)
        .args(["-hide_banner", "-encoders"])
        .stdin(Stdio::null())
        .stderr(Stdio::piped())
        .stdout(Stdio::piped())
        .output()
        .map_err(start_error)?;
    if !output.status.success() {
        return Err(VideoError::Failed {
            status: output.status.to_string(),
            tail: tail(&output.stderr),
        });
    }
    // Each encoder's line reads " V....D libx264  description".
    let listed = String::from_utf8_lossy(&output.stdout)
        .lines()
        .any(|line| line.split_whitespace().nth(1) == Some(format.encoder()));
    if !listed {
        return Err(VideoError::NoEncoder {
            encoder: format.encoder(),
            format: format.name(),
        });
    }
    Ok(())
}

fn start_error(e: std::io::Error) -> VideoError {
    if e.kind() == std::io::ErrorKind::NotFound {
        VideoError::Missing
    } else {
        VideoError::Start(e)
    }
}

/// The last [`TAIL_BYTES`] of `stderr`, from a line's start, its lines joined by "; ".
fn tail(stderr: &[u8]) -> String {
    let text = String::from_utf8_lossy(stderr);
    let text = text.trim();
    let mut start = text.len().saturating_sub(TAIL_BYTES);
    while !text.is_char_boundary(start) {
        start += 1;
    }
    let cut = &text[start..];
    let cut = match (start > 0, cut.find('\n')) {
        (true, Some(nl)) => &cut[nl + 1..],
        _ => cut,
    };
    cut.lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join("; ")
}

/// What a clip is: its container, frame size and rate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VideoSettings {
    pub format: VideoFormat,
    pub size: [u32; 2],
    pub fps: f64,
}

impl VideoSettings {
    /// ffmpeg's command line: raw RGBA frames of `size` at `fps` on standard input,
    /// the clip written to `output` (a file name, or `pipe:1`).
    fn args(&self, output: OsString, seekable: bool) -> Vec<OsString> {
        let [w, h] = self.size;
        let mut args: Vec<OsString> = [
            "-hide_banner",
            "-nostdin",
            "-loglevel",
            "error",
            "-f",
            "rawvideo",
            "-pix_fmt",
            "rgba",
            "-video_size",
        ]
        .iter()
        .map(OsString::from)
        .collect();
        args.push(format!("{w}x{h}").into());
        // The shortest decimal that reads back as the same f64: ffmpeg makes the
        // rational rate from it (30 stays 30/1).
        args.push("-framerate".into());
        args.push(format!("{}", self.fps).into());
        args.extend(["-i", "pipe:0", "-an"].map(OsString::from));
        args.extend(self.format.codec_args().iter().map(OsString::from));
        // The frames are sRGB: converted with the BT.709 matrix to limited range and
        // tagged so, which is what players assume of HD video (ffmpeg would use
        // BT.601 untagged, shifting the colours slightly).
        args.extend(
            [
                "-vf",
                "scale=out_color_matrix=bt709:out_range=tv,format=yuv420p",
                "-colorspace",
                "bt709",
                "-color_primaries",
                "bt709",
                "-color_trc",
                "bt709",
                "-color_range",
                "tv",
            ]
            .map(OsString::from),
        );
        if self.format == VideoFormat::Mp4 {
            args.push("-movflags".into());
            // A file: the index moved to the front, so a browser plays it while it
            // loads. A FIFO or device cannot seek: fragments with the index up front.
            args.push(
                if seekable {
                    "+faststart"
                } else {
                    "+frag_keyframe+empty_moov+default_base_moof"
                }
                .into(),
            );
        }
        // No random segment id or version strings: the same frames give the same bytes.
        args.extend(["-fflags", "+bitexact", "-f", self.format.muxer(), "-y"].map(OsString::from));
        args.push(output);
        args
    }

    /// Bytes in one frame: RGBA8, rows packed.
    pub(crate) fn frame_bytes(&self) -> usize {
        self.size[0] as usize * self.size[1] as usize * 4
    }
}

/// A running ffmpeg encoding one clip. Dropped before [`Self::finish`], it is killed.
pub struct Ffmpeg {
    child: Child,
    stderr: Option<std::thread::JoinHandle<Vec<u8>>>,
    reaped: bool,
    format: VideoFormat,
    /// The file it writes by name (a temporary), checked to be whole when it ends.
    file: Option<PathBuf>,
}

/// Where the frames go: ffmpeg's standard input, for a thread of its own.
pub struct FrameInput {
    stdin: ChildStdin,
    frame_bytes: usize,
}

impl Ffmpeg {
    /// Starts ffmpeg writing the clip into `sink`.
    pub fn start(settings: &VideoSettings, sink: Sink) -> Result<(Self, FrameInput), VideoError> {
        let mut command = Command::new(FFMPEG);
        let file = match &sink {
            Sink::Named(tmp) => Some(tmp.clone()),
            Sink::Open(_) => None,
        };
        match sink {
            Sink::Named(tmp) => {
                // `file:` so that a name with a colon is not taken for a protocol.
                let mut name = OsString::from("file:");
                name.push(tmp.as_os_str());
                command.args(settings.args(name, true)).stdout(Stdio::null());
            }
            Sink::Open(file) => {
                command.args(settings.args("pipe:1".into(), false)).stdout(file);
            }
        }
        // A group of its own: a Ctrl+C at the terminal reaches this process only, which
        // then kills ffmpeg (ffmpeg would otherwise finish the file by itself).
        std::os::unix::process::CommandExt::process_group(&mut command, 0);
        command.stdin(Stdio::piped()).stderr(Stdio::piped());
        let child = cancel::in_progress().spawn_tracked(&mut command).map_err(start_error)?;
        let mut ffmpeg = Self {
            child,
            stderr: None,
            reaped: false,
            format: settings.format,
            file,
        };
        ffmpeg.stderr = ffmpeg.child.stderr.take().map(|mut err| {
            std::thread::spawn(move || {
                // Only the tail is kept, however much it writes; what could be read is
                // what there is to show.
                let (mut kept, mut chunk) = (Vec::new(), [0u8; 4096]);
                loop {
                    match err.read(&mut chunk) {
                        Ok(0) => break kept,
                        Ok(n) => kept.extend_from_slice(&chunk[..n]),
                        Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                        Err(_) => break kept,
                    }
                    if kept.len() > 4 * TAIL_BYTES {
                        kept.drain(..kept.len() - 2 * TAIL_BYTES);
                    }
                }
            })
        });
        // Piped above, so always there; dropping `ffmpeg` kills it otherwise.
        let stdin = ffmpeg.child.stdin.take().ok_or(VideoError::InputClosed)?;
        let input = FrameInput {
            stdin,
            frame_bytes: settings.frame_bytes(),
        };
        Ok((ffmpeg, input))
    }

    /// Waits for ffmpeg to end (its [`FrameInput`] must be dropped first, which ends
    /// the input), polling the stop flag: Ctrl+C meanwhile kills it. `Ok` only when it
    /// exited with 0, printed no error (it exits with 0 when it cannot write the
    /// index at the end: "Error writing trailer ... No space left on device"), and
    /// the file it wrote by name is a whole clip.
    pub fn finish(mut self) -> Result<(), VideoError> {
        let status = loop {
            if let Err(stop) = cancel::check() {
                self.kill();
                return Err(VideoError::Interrupted(stop));
            }
            if let Some(status) = self.try_reap().map_err(VideoError::Wait)? {
                break status;
            }
            std::thread::sleep(std::time::Duration::from_millis(5));
        };
        let stderr = self.stderr.take().and_then(|h| h.join().ok()).unwrap_or_default();
        let tail = tail(&stderr);
        // At `-loglevel error` ffmpeg prints only errors: any line is one.
        if !status.success() || !tail.is_empty() {
            return Err(if WRITE_ERRORS.iter().any(|w| tail.contains(w)) {
                VideoError::Write { tail }
            } else {
                VideoError::Failed {
                    status: status.to_string(),
                    tail,
                }
            });
        }
        match &self.file {
            Some(path) => whole_clip(self.format, path).map_err(|reason| VideoError::Incomplete { reason }),
            None => Ok(()),
        }
    }

    /// The exit status once ffmpeg has ended (reaped, and forgotten by the registry).
    fn try_reap(&mut self) -> std::io::Result<Option<ExitStatus>> {
        let pid = self.child.id();
        let child = &mut self.child;
        let reaped = cancel::in_progress().reap(pid, || match child.try_wait() {
            Ok(None) => None,
            done => Some(done),
        });
        match reaped {
            None => Ok(None),
            // An error means it cannot be waited for: nothing left to kill either.
            Some(done) => {
                self.reaped = true;
                done
            }
        }
    }

    /// Kills ffmpeg and reaps it.
    fn kill(&mut self) {
        if self.reaped {
            return;
        }
        #[expect(
            clippy::let_underscore_must_use,
            reason = "a kill fails only for a child that has ended already, which the loop below reaps"
        )]
        let _ = self.child.kill();
        while !self.reaped {
            match self.try_reap() {
                Ok(Some(_)) | Err(_) => break,
                Ok(None) => std::thread::sleep(std::time::Duration::from_millis(2)),
            }
        }
    }
}

/// Whether the file at `path` is a whole clip of `format`: its top-level MP4 boxes
/// tile it exactly with the index (`moov`) and the frames (`mdat`), or its WebM
/// segment has the size written at the end and ends where the file does.
pub fn whole_clip(format: VideoFormat, path: &Path) -> Result<(), String> {
    let mut file = std::fs::File::open(path).map_err(|e| format!("cannot read it back: {e}"))?;
    let len = file.metadata().map_err(|e| format!("cannot read it back: {e}"))?.len();
    let mut read_at = |at: u64, buf: &mut [u8]| -> Result<(), String> {
        file.seek(SeekFrom::Start(at))
            .and_then(|_| file.read_exact(buf))
            .map_err(|e| format!("cannot read byte {at}: {e}"))
    };
    match format {
        VideoFormat::Mp4 => {
            let (mut at, mut kinds) = (0u64, Vec::new());
            while at < len {
                if len - at < 8 {
                    return Err(format!("{} stray bytes at its end", len - at));
                }
                let mut head = [0u8; 8];
                read_at(at, &mut head)?;
                let kind = [head[4], head[5], head[6], head[7]];
                let size = match u32::from_be_bytes([head[0], head[1], head[2], head[3]]) {
                    0 => len - at,
                    1 => {
                        let mut large = [0u8; 8];
                        read_at(at + 8, &mut large)?;
                        u64::from_be_bytes(large)
                    }
                    n => u64::from(n),
                };
                if size < 8 || size > len - at {
                    return Err(format!(
                        "its box '{}' at byte {at} claims {size} bytes, {} are left",
                        String::from_utf8_lossy(&kind),
                        len - at
                    ));
                }
                kinds.push(kind);
                at += size;
            }
            for (kind, what) in [
                (b"ftyp", "no file type"),
                (b"moov", "no index (moov)"),
                (b"mdat", "no frames (mdat)"),
            ] {
                if !kinds.contains(kind) {
                    return Err(what.to_string());
                }
            }
            Ok(())
        }
        VideoFormat::WebM => {
            // EBML: an element is its ID (1 to 4 bytes, marker kept) and its size (1 to
            // 8 bytes, marker dropped; all ones: unknown).
            let mut element = |at: u64, id: u32, name: &str| -> Result<(u64, u64), String> {
                let mut head = [0u8; 12];
                let n = head.len().min(usize::try_from(len.saturating_sub(at)).unwrap_or(0));
                if n < 5 {
                    return Err(format!("no {name} at byte {at}"));
                }
                read_at(at, &mut head[..n])?;
                if u32::from_be_bytes([head[0], head[1], head[2], head[3]]) != id {
                    return Err(format!("no {name} at byte {at}"));
                }
                let first = head[4];
                let width = first.leading_zeros() as usize + 1;
                if width > 8 || 4 + width > n {
                    return Err(format!("the {name}'s size is malformed"));
                }
                let mut size = u64::from(first) & (0xff >> width);
                for b in &head[5..4 + width] {
                    size = (size << 8) | u64::from(*b);
                }
                if size == (1u64 << (7 * width)) - 1 {
                    return Err(format!("the {name}'s size was never written"));
                }
                Ok((at + 4 + width as u64, size))
            };
            let (body, size) = element(0, 0x1A45_DFA3, "EBML header")?;
            let (body, segment) = element(body + size, 0x1853_8067, "segment")?;
            if body + segment != len {
                return Err(format!(
                    "its segment claims {segment} bytes from byte {body}, the file has {len}"
                ));
            }
            Ok(())
        }
    }
}

impl Drop for Ffmpeg {
    fn drop(&mut self) {
        self.kill();
    }
}

impl FrameInput {
    /// Hands one frame (RGBA8, rows packed) to ffmpeg. A closed pipe (ffmpeg ended)
    /// is [`VideoError::InputClosed`]; [`Ffmpeg::finish`] then says why it ended.
    pub fn frame(&mut self, rgba: &[u8]) -> Result<(), VideoError> {
        if rgba.len() != self.frame_bytes {
            return Err(VideoError::Pipe(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!(
                    "a frame of {} bytes where {} were expected",
                    rgba.len(),
                    self.frame_bytes
                ),
            )));
        }
        self.stdin.write_all(rgba).map_err(|e| {
            if e.kind() == std::io::ErrorKind::BrokenPipe {
                VideoError::InputClosed
            } else {
                VideoError::Pipe(e)
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_format_is_the_extension_in_any_case() {
        assert_eq!(VideoFormat::of(Path::new("a/clip.mp4")), Some(VideoFormat::Mp4));
        assert_eq!(VideoFormat::of(Path::new("CLIP.WebM")), Some(VideoFormat::WebM));
        assert_eq!(VideoFormat::of(Path::new("clip.gif")), None);
        assert_eq!(VideoFormat::of(Path::new("mp4")), None);
    }

    #[test]
    fn odd_sizes_are_refused_with_the_next_even_size() {
        let e = check(VideoFormat::Mp4, [65, 48]).expect_err("odd width");
        assert!(matches!(e, VideoError::OddSize { w: 65, h: 48 }));
        assert!(e.to_string().contains("give e.g. --size 66x48"), "{e}");
        assert!(!e.is_machine());
    }

    #[test]
    fn the_tail_keeps_whole_last_lines() {
        let mut long = "x".repeat(3 * TAIL_BYTES);
        long.push_str("\nfirst kept\n  last line  \n");
        assert_eq!(tail(long.as_bytes()), "first kept; last line");
        assert_eq!(tail(b"one\ntwo"), "one; two");
    }

    #[test]
    fn the_command_line_names_the_size_rate_codec_and_output() {
        let settings = VideoSettings {
            format: VideoFormat::Mp4,
            size: [64, 48],
            fps: 29.97,
        };
        let args: Vec<String> = settings
            .args("file:x".into(), true)
            .into_iter()
            .map(|a| a.to_string_lossy().into_owned())
            .collect();
        let after = |flag: &str| {
            let i = args.iter().position(|a| a == flag).expect(flag);
            args[i + 1].clone()
        };
        assert_eq!(after("-video_size"), "64x48");
        assert_eq!(after("-framerate"), "29.97");
        assert_eq!(after("-c:v"), "libx264");
        assert_eq!(after("-movflags"), "+faststart");
        assert_eq!(after("-f"), "rawvideo");
        assert_eq!(args.last().map(String::as_str), Some("file:x"));
        let webm = VideoSettings {
            format: VideoFormat::WebM,
            ..settings
        };
        let args: Vec<String> = webm
            .args("pipe:1".into(), false)
            .into_iter()
            .map(|a| a.to_string_lossy().into_owned())
            .collect();
        assert!(args.windows(2).any(|w| w == ["-f", "webm"]), "{args:?}");
        assert!(!args.iter().any(|a| a == "-movflags"), "{args:?}");
    }
}
