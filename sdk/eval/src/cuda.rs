//! Whether this machine can run a CUDA spec, asked before anything is built for it.
//!
//! A build with the `cuda` feature loads the CUDA driver (`libcuda`) and the libraries candle
//! uses (cuBLAS, cuBLASLt, cuRAND, NVRTC) when the first device is opened; a library that is
//! not there would stop the process there. [`probe`] opens each of them first, then asks the
//! driver how many GPUs it sees, so that a spec naming `cuda:N` is refused up front with the
//! reason (no driver, no GPU, no GPU N, a missing library) instead.

use crate::error::{CudaError, LibraryNotLoaded};
use std::ffi::{CStr, c_char, c_int, c_uint};
use std::sync::OnceLock;

/// What the driver reported: its CUDA version (`major * 1000 + minor * 10`) and GPU count.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CudaDriver {
    /// `cuDriverGetVersion`: 13000 for CUDA 13.0.
    pub version: i32,
    /// `cuDeviceGetCount`.
    pub devices: usize,
}

impl CudaDriver {
    /// The driver's CUDA version as `major.minor`.
    pub fn version_string(&self) -> String {
        format!("{}.{}", self.version / 1000, (self.version % 1000) / 10)
    }
}

/// The shared libraries candle's CUDA backend opens, each with the names tried (newest first),
/// as cudarc looks them up.
const LIBRARIES: [(&str, &str); 4] = [
    ("cuBLAS", "cublas"),
    ("cuBLASLt", "cublasLt"),
    ("cuRAND", "curand"),
    ("NVRTC", "nvrtc"),
];

fn candidates(stem: &str) -> Vec<String> {
    let mut names = vec![format!("lib{stem}.so")];
    names.extend(["13", "12", "11", "10", "1"].map(|v| format!("lib{stem}.so.{v}")));
    names
}

/// Opens the first of `names` that loads, kept loaded for the process (the driver must never
/// be unloaded under a live context). The error lists what was tried and the last reason.
fn open(names: &[String]) -> Result<&'static libloading::Library, LibraryNotLoaded> {
    let mut last = String::new();
    for name in names {
        // SAFETY: loading a CUDA library runs its initialisers, which have no preconditions.
        match unsafe { libloading::Library::new(name) } {
            Ok(lib) => return Ok(Box::leak(Box::new(lib))),
            Err(e) => last = e.to_string(),
        }
    }
    Err(LibraryNotLoaded {
        tried: names.to_vec(),
        last,
    })
}

type CuInit = unsafe extern "C" fn(c_uint) -> c_int;
type CuCount = unsafe extern "C" fn(*mut c_int) -> c_int;
type CuErrorName = unsafe extern "C" fn(c_int, *mut *const c_char) -> c_int;

fn driver() -> Result<CudaDriver, CudaError> {
    let lib = open(&candidates("cuda")).map_err(CudaError::NoDriver)?;
    // SAFETY: the symbols are the driver API's, with these C signatures since CUDA 2.
    unsafe {
        let sym = |name| move |_| CudaError::MissingSymbol(name);
        let init = lib.get::<CuInit>(b"cuInit\0").map_err(sym("cuInit"))?;
        let version = lib
            .get::<CuCount>(b"cuDriverGetVersion\0")
            .map_err(sym("cuDriverGetVersion"))?;
        let count = lib
            .get::<CuCount>(b"cuDeviceGetCount\0")
            .map_err(sym("cuDeviceGetCount"))?;
        let name_of = lib.get::<CuErrorName>(b"cuGetErrorName\0").ok();
        let describe = |code: c_int| {
            let mut p: *const c_char = std::ptr::null();
            match &name_of {
                Some(f) if f(code, &mut p) == 0 && !p.is_null() => {
                    CStr::from_ptr(p).to_string_lossy().into_owned()
                }
                _ => format!("error {code}"),
            }
        };
        let mut v: c_int = 0;
        let code = version(&mut v);
        if code != 0 {
            return Err(CudaError::NoVersion {
                why: describe(code),
            });
        }
        let code = init(0);
        if code != 0 {
            return Err(CudaError::Init {
                why: describe(code),
                version: v,
            });
        }
        let mut n: c_int = 0;
        let code = count(&mut n);
        if code != 0 {
            return Err(CudaError::Count {
                why: describe(code),
            });
        }
        Ok(CudaDriver {
            version: v,
            devices: n.max(0) as usize,
        })
    }
}

/// Checks that GPU `ordinal` can be opened: the driver and candle's CUDA libraries load and the
/// driver sees that GPU. Cheap after the first call (the driver's answer is kept).
pub fn probe(ordinal: usize) -> Result<CudaDriver, CudaError> {
    static DRIVER: OnceLock<Result<CudaDriver, CudaError>> = OnceLock::new();
    let d = DRIVER.get_or_init(driver).clone()?;
    if ordinal >= d.devices {
        return Err(match d.devices {
            0 => CudaError::NoGpu { version: d.version },
            devices => CudaError::NoSuchGpu {
                ordinal,
                devices,
                version: d.version,
            },
        });
    }
    static LIBS: OnceLock<Result<(), CudaError>> = OnceLock::new();
    LIBS.get_or_init(|| {
        for (what, stem) in LIBRARIES {
            open(&candidates(stem)).map_err(|source| CudaError::Library { what, source })?;
        }
        Ok(())
    })
    .clone()?;
    Ok(d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn library_names_are_tried_unversioned_first() {
        let c = candidates("curand");
        assert_eq!(c[0], "libcurand.so");
        assert!(c.contains(&"libcurand.so.10".to_string()));
        assert!(c.contains(&"libcurand.so.13".to_string()));
    }

    #[test]
    fn a_missing_library_says_what_was_tried() {
        let e = open(&candidates("dexforge-no-such-library")).unwrap_err();
        assert!(
            e.tried
                .contains(&"libdexforge-no-such-library.so.13".to_string()),
            "{e}"
        );
        assert!(
            e.to_string().contains("libdexforge-no-such-library.so.13"),
            "{e}"
        );
    }

    #[test]
    fn the_probe_answers_without_panicking() {
        // On a machine without a GPU it says why, and says it again from its cache; with
        // one, GPU 0 is there and a number past the last is refused naming the count.
        match probe(0) {
            Ok(d) => {
                assert!(d.devices >= 1 && d.version >= 1000, "{d:?}");
                let e = probe(usize::MAX).unwrap_err();
                assert!(
                    matches!(e, CudaError::NoSuchGpu { devices, .. } if devices == d.devices),
                    "{e}"
                );
            }
            Err(e) => {
                assert!(!e.to_string().is_empty());
                assert_eq!(probe(usize::MAX).unwrap_err(), e);
            }
        }
    }
}
