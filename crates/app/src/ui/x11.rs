//! The connection to the X server. When it is lost (the server ended, or the window
//! was killed from outside) the app ends with one line of its own and exit 3,
//! whichever part of the stack notices first: Xlib calls its I/O error handler, and
//! winit's XCB requests panic on the broken connection (it unwraps their replies).
//! Nothing here is loaded on Wayland: every function then does nothing.

use std::ffi::{CStr, c_int, c_void};
use std::sync::atomic::{AtomicPtr, Ordering};

use winit::event_loop::EventLoop;
use winit::raw_window_handle::{HasDisplayHandle, RawDisplayHandle};

/// The exit code of a lost display connection: a failure of the machine, not of the
/// input (`cli::EXIT_MACHINE`, the README's 3).
pub const EXIT_DISPLAY_LOST: i32 = 3;

/// The line printed when the connection to the X server is lost.
const DISPLAY_LOST: &str = "error: the connection to the display was closed (the X server ended, or the window was killed from outside); the app ends\n";

/// winit's Xlib display, once the event loop has opened it (null on Wayland).
static DISPLAY: AtomicPtr<c_void> = AtomicPtr::new(std::ptr::null_mut());

/// One line and [`EXIT_DISPLAY_LOST`], the files being written removed first.
/// Xlib's own handler prints several lines and exits with 1, which is `simulate`'s
/// "diverged".
fn end_display_lost() -> ! {
    let _held = pendubot_core::cancel::remove_all_and_hold();
    #[expect(
        clippy::let_underscore_must_use,
        reason = "stderr is the last place left to report to, and the process ends next"
    )]
    let _ = std::io::Write::write_all(&mut std::io::stderr(), DISPLAY_LOST.as_bytes());
    // SAFETY: `_exit` ends the process at once; no Rust state is used after it.
    unsafe { libc::_exit(EXIT_DISPLAY_LOST) }
}

/// Xlib's handler of a lost connection, which must not return.
unsafe extern "C" fn display_lost(_display: *mut c_void) -> c_int {
    end_display_lost()
}

/// A symbol of a library this process has loaded already (winit opened the X
/// connection through it); `None` when the library is not loaded (Wayland).
fn loaded_symbol(library: &CStr, name: &CStr) -> Option<*mut c_void> {
    // SAFETY: `RTLD_NOLOAD` only looks up a library already in the process; the
    // handle stays open for the process's life (one more reference).
    unsafe {
        let lib = libc::dlopen(library.as_ptr(), libc::RTLD_LAZY | libc::RTLD_NOLOAD);
        if lib.is_null() {
            return None;
        }
        let symbol = libc::dlsym(lib, name.as_ptr());
        (!symbol.is_null()).then_some(symbol)
    }
}

/// Makes a lost connection end the app as [`end_display_lost`] says: through Xlib's
/// I/O error handler, and through a panic hook that looks at the connection first
/// when anything panics (winit's XCB calls unwrap their replies).
pub fn on_display_lost_exit(event_loop: &EventLoop<()>) {
    let display = match event_loop.display_handle().map(|h| h.as_raw()) {
        Ok(RawDisplayHandle::Xlib(xlib)) => xlib.display.map(|d| d.as_ptr()),
        _ => None,
    };
    let Some(display) = display else {
        return;
    };
    DISPLAY.store(display, Ordering::Release);
    type Handler = unsafe extern "C" fn(*mut c_void) -> c_int;
    type SetHandler = unsafe extern "C" fn(Option<Handler>) -> Option<Handler>;
    if let Some(set) = loaded_symbol(c"libX11.so.6", c"XSetIOErrorHandler") {
        // SAFETY: the symbol is Xlib's documented
        // `XIOErrorHandler XSetIOErrorHandler(XIOErrorHandler)`, whose C type
        // `SetHandler` is.
        unsafe {
            let set = std::mem::transmute::<*mut c_void, SetHandler>(set);
            set(Some(display_lost));
        }
    }
    let previous = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        if connection_broken() {
            end_display_lost();
        }
        previous(info);
    }));
}

/// Whether the connection is known broken. It reads XCB's error flag, which takes
/// no lock and sends nothing, so it is safe in a panic hook on any thread.
fn connection_broken() -> bool {
    let display = DISPLAY.load(Ordering::Acquire);
    if display.is_null() {
        return false;
    }
    type GetConnection = unsafe extern "C" fn(*mut c_void) -> *mut c_void;
    type HasError = unsafe extern "C" fn(*mut c_void) -> c_int;
    let (Some(get), Some(has_error)) = (
        loaded_symbol(c"libX11-xcb.so.1", c"XGetXCBConnection"),
        loaded_symbol(c"libxcb.so.1", c"xcb_connection_has_error"),
    ) else {
        return false;
    };
    // SAFETY: `xcb_connection_t *XGetXCBConnection(Display *)` and
    // `int xcb_connection_has_error(xcb_connection_t *)` are the libraries' documented
    // functions, whose C types these are; `display` is winit's open display, which
    // lives as long as the process's event loop.
    unsafe {
        let get = std::mem::transmute::<*mut c_void, GetConnection>(get);
        let has_error = std::mem::transmute::<*mut c_void, HasError>(has_error);
        let connection = get(display);
        !connection.is_null() && has_error(connection) != 0
    }
}

/// A round trip to the X server: on a lost connection Xlib calls [`display_lost`],
/// which ends the process.
pub fn check_display() {
    let display = DISPLAY.load(Ordering::Acquire);
    if display.is_null() {
        return;
    }
    if connection_broken() {
        end_display_lost();
    }
    type Sync = unsafe extern "C" fn(*mut c_void, c_int) -> c_int;
    if let Some(sync) = loaded_symbol(c"libX11.so.6", c"XSync") {
        // SAFETY: `int XSync(Display *, Bool)` is Xlib's, called with winit's open
        // display, which Xlib serializes (winit called `XInitThreads`).
        unsafe {
            let sync = std::mem::transmute::<*mut c_void, Sync>(sync);
            sync(display, 0);
        }
    }
}
