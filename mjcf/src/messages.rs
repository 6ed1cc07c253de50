//! MuJoCo's warnings and fatal errors, routed through dexforge instead of MuJoCo's default
//! handlers (which print warnings to standard output, where they mix into a command's
//! output, and end the process on an error without saying what was being done).
//!
//! Warnings are kept per thread, so that the operation that raised them (a compile, a render
//! context) can turn them into its error. A fatal error cannot be turned into a return value:
//! MuJoCo's C code must not continue after one, and unwinding through its frames is undefined.
//! Sizes that would raise one are checked before MuJoCo is called (see the envs crate's
//! render size checks); the handler names the operation when one still happens.

use mujoco_rs::mujoco_c::{mju_user_error, mju_user_warning};
use std::cell::RefCell;
use std::ffi::{CStr, c_char};

/// At most this many warnings are kept per thread until taken.
const KEPT: usize = 32;

thread_local! {
    static WARNINGS: RefCell<Vec<String>> = const { RefCell::new(Vec::new()) };
    static DOING: RefCell<Option<String>> = const { RefCell::new(None) };
}

/// Installs dexforge's MuJoCo message handlers (once per process).
pub fn install() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    // SAFETY: the handlers are plain functions valid for the whole program; the two globals
    // are written once, before this process's first compile.
    ONCE.call_once(|| unsafe {
        mju_user_warning = Some(on_warning);
        mju_user_error = Some(on_error);
    });
}

/// Takes the MuJoCo warnings raised on this thread since the last call.
pub fn take_warnings() -> Vec<String> {
    WARNINGS.with(|w| std::mem::take(&mut *w.borrow_mut()))
}

/// Runs `f`, naming `what` in the message of a fatal MuJoCo error raised inside it.
pub fn while_doing<T>(what: &str, f: impl FnOnce() -> T) -> T {
    let before = DOING.with(|d| d.borrow_mut().replace(what.to_string()));
    let out = f();
    DOING.with(|d| *d.borrow_mut() = before);
    out
}

fn text(msg: *const c_char) -> String {
    if msg.is_null() {
        return String::new();
    }
    // SAFETY: MuJoCo passes a NUL-terminated message that lives for the call.
    unsafe { CStr::from_ptr(msg) }
        .to_string_lossy()
        .trim()
        .to_string()
}

unsafe extern "C" fn on_warning(msg: *const c_char) {
    let m = text(msg);
    let _ = WARNINGS.try_with(|w| {
        if let Ok(mut w) = w.try_borrow_mut() {
            if w.len() < KEPT {
                w.push(m);
            }
        }
    });
}

unsafe extern "C" fn on_error(msg: *const c_char) {
    use std::io::Write;
    let doing = DOING
        .try_with(|d| d.try_borrow().ok().and_then(|d| d.clone()))
        .ok()
        .flatten();
    let doing = doing.map(|d| format!(" while {d}")).unwrap_or_default();
    let _ = writeln!(
        std::io::stderr(),
        "error: MuJoCo stopped{doing}: {}",
        text(msg)
    );
    // MuJoCo's state is broken past this point; returning would continue in it.
    std::process::exit(1);
}
