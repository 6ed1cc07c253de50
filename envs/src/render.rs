//! Offscreen rendering through EGL (headless; Mesa's software device works on machines
//! without a GPU).
//!
//! Two quality presets:
//! - [`Quality::Fast`] (default): no shadows, no multisampling, and an offscreen buffer sized to
//!   the image. On llvmpipe these three dominate the cost of a frame.
//! - [`Quality::Reference`]: the scene's own `<visual>` settings (for the Adroit scenes a 4096
//!   shadow map, 8x MSAA and a 3024x1680 offscreen buffer), the look of the reference renders.

use crate::EnvError;
use crate::error::{GlProbeError, RenderError};
use dexforge_mjcf::messages;
use dexforge_mjcf::mujoco_rs::prelude::{MjModel, MjvCamera};
use dexforge_mjcf::mujoco_rs::renderer::MjRenderer;
use std::path::Path;

/// Rendering quality preset.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Quality {
    /// No shadows, no MSAA, offscreen buffer of the image's size.
    #[default]
    Fast,
    /// The scene's own visual settings.
    Reference,
}

/// What to render.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RenderOptions {
    /// Quality preset.
    pub quality: Quality,
    /// Also render depth (metres from the camera).
    pub depth: bool,
}

/// A rendered frame: row-major, top row first.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// RGB, 3 bytes per pixel.
    pub rgb: Vec<u8>,
    /// Depth in metres, when requested.
    pub depth: Option<Vec<f32>>,
}

impl Image {
    /// The RGB image encoded as PNG.
    pub fn png(&self) -> Result<Vec<u8>, EnvError> {
        let mut bytes = Vec::new();
        let mut enc = png::Encoder::new(&mut bytes, self.width as u32, self.height as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let png_err = EnvError::Png;
        let mut w = enc.write_header().map_err(png_err)?;
        w.write_image_data(&self.rgb).map_err(png_err)?;
        w.finish().map_err(png_err)?;
        Ok(bytes)
    }

    /// Writes the RGB image as PNG, whole or not at all: a failed write (a full disk) is an
    /// error naming the file and leaves no file, nor the folders it would have created.
    pub fn save_png(&self, path: impl AsRef<Path>) -> Result<(), EnvError> {
        let path = path.as_ref();
        dexforge_io::write(path, self.png()?).map_err(|e| EnvError::io(e.path, e.source))
    }

    /// Mean of all RGB bytes (a quick check that a frame is not blank).
    pub fn mean(&self) -> f64 {
        self.rgb.iter().map(|&b| b as f64).sum::<f64>() / self.rgb.len().max(1) as f64
    }
}

/// A named camera of the task, or an error listing the task's cameras.
pub(crate) fn named_camera(
    shared: &crate::episode::Shared,
    camera: &str,
) -> Result<MjvCamera, EnvError> {
    let spec = shared.spec();
    crate::task::id(
        &shared.model,
        dexforge_mjcf::mujoco_rs::prelude::MjtObjBase::mjOBJ_CAMERA,
        camera,
    )
    .map(MjvCamera::new_fixed)
    .map_err(|_| EnvError::UnknownCamera {
        camera: camera.to_string(),
        task: spec.name.to_string(),
        known: spec.cameras.join(", "),
    })
}

/// Renders `data` of a task from a named camera with `renderer`, which is created, or
/// replaced, to fit the size and preset (a renderer holds a GL context: it is reused across
/// frames and released before a new one is made).
pub(crate) fn render_with(
    renderer: &mut Option<Renderer>,
    shared: &crate::episode::Shared,
    data: &mut crate::task::Data,
    camera: &str,
    width: usize,
    height: usize,
    options: RenderOptions,
) -> Result<Image, EnvError> {
    render_from(
        renderer,
        shared,
        data,
        named_camera(shared, camera)?,
        width,
        height,
        options,
    )
}

/// Renders `data` from any MuJoCo camera (a fixed, tracking or free one) with `renderer`, as
/// [`render_with`] does.
pub(crate) fn render_from(
    renderer: &mut Option<Renderer>,
    shared: &crate::episode::Shared,
    data: &mut crate::task::Data,
    camera: MjvCamera,
    width: usize,
    height: usize,
    options: RenderOptions,
) -> Result<Image, EnvError> {
    if !renderer
        .as_ref()
        .is_some_and(|r| r.fits(width, height, options))
    {
        *renderer = None;
        *renderer = Some(Renderer::new(&shared.model, width, height, options)?);
    }
    renderer
        .as_mut()
        .expect("created above")
        .render_camera(data, camera)
}

/// An offscreen renderer for one image size and preset. It owns a GL context, which is bound
/// to the thread that made it, so it is not `Send`.
pub struct Renderer {
    inner: MjRenderer,
    width: usize,
    height: usize,
    options: RenderOptions,
    /// The model whose visual settings created the context (kept alive with it).
    _visual: MjModel,
}

impl Renderer {
    /// A renderer of `width` x `height` images of `model`'s scenes.
    pub fn new(
        model: &MjModel,
        width: usize,
        height: usize,
        options: RenderOptions,
    ) -> Result<Self, EnvError> {
        if width == 0 || height == 0 {
            return Err(RenderError::EmptySize { width, height }.into());
        }
        let mut visual = model.clone();
        check_size(&visual, width, height, options)?;
        {
            // SAFETY: `visual` is a private copy; nothing else references it.
            let vis = unsafe { &mut visual.ffi_mut().vis };
            match options.quality {
                Quality::Fast => {
                    vis.global.offwidth = width as i32;
                    vis.global.offheight = height as i32;
                    vis.quality.offsamples = 0;
                    vis.quality.shadowsize = 0;
                }
                Quality::Reference => {
                    vis.global.offwidth = vis.global.offwidth.max(width as i32);
                    vis.global.offheight = vis.global.offheight.max(height as i32);
                }
            }
        }
        messages::install();
        messages::take_warnings();
        let inner = messages::while_doing(
            &format!("creating a {width}x{height} render context"),
            || {
                MjRenderer::builder()
                    .width(width as u32)
                    .height(height as u32)
                    .rgb(true)
                    .depth(options.depth)
                    .build(&visual)
            },
        )
        .map_err(|source| RenderError::Context {
            width,
            height,
            source,
        })?;
        let warnings = messages::take_warnings();
        if !warnings.is_empty() {
            return Err(RenderError::Warnings {
                width,
                height,
                warnings,
            }
            .into());
        }
        Ok(Renderer {
            inner,
            width,
            height,
            options,
            _visual: visual,
        })
    }

    /// Does this renderer make images of this size and preset?
    pub fn fits(&self, width: usize, height: usize, options: RenderOptions) -> bool {
        self.width == width && self.height == height && self.options == options
    }

    /// Renders `data` from camera id `camera`.
    pub fn render(
        &mut self,
        data: &mut crate::task::Data,
        camera: usize,
    ) -> Result<Image, EnvError> {
        self.render_camera(data, MjvCamera::new_fixed(camera))
    }

    /// Renders `data` from any MuJoCo camera: a model camera (fixed or tracking) or a free one
    /// placed by its look-at point, distance, azimuth and elevation.
    pub fn render_camera(
        &mut self,
        data: &mut crate::task::Data,
        camera: MjvCamera,
    ) -> Result<Image, EnvError> {
        self.inner.set_camera(camera);
        self.inner.sync_data(data).map_err(RenderError::Frame)?;
        self.inner.render().map_err(RenderError::Frame)?;
        Ok(Image {
            width: self.width,
            height: self.height,
            rgb: self
                .inner
                .rgb_flat()
                .map(<[u8]>::to_vec)
                .unwrap_or_default(),
            depth: self.inner.depth_flat().map(<[f32]>::to_vec),
        })
    }
}

/// The GL limits that decide whether MuJoCo can make an offscreen buffer; past them it stops
/// the process ("Offscreen framebuffer is not complete"), so they are checked first.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct GlLimits {
    /// `GL_MAX_RENDERBUFFER_SIZE`: the largest side of an offscreen buffer.
    pub renderbuffer: u32,
    /// `GL_MAX_TEXTURE_SIZE`: the largest shadow map.
    pub texture: u32,
    /// `GL_MAX_VIEWPORT_DIMS`: the largest viewport.
    pub viewport: [u32; 2],
    /// `GL_MAX_SAMPLES`: the most multisamples (MuJoCo uses fewer when it must).
    pub samples: u32,
}

/// The EGL device rendering uses, as its OpenGL driver names it (`GL_VENDOR`, `GL_RENDERER`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GlDevice {
    /// `GL_VENDOR`: "NVIDIA Corporation" on an NVIDIA GPU, "Mesa" for Mesa's devices.
    pub vendor: String,
    /// `GL_RENDERER`: the GPU's name, or "llvmpipe (...)" for Mesa's software device.
    pub renderer: String,
}

impl GlDevice {
    /// Whether frames are rasterised by a GPU rather than by Mesa's software devices.
    pub fn is_gpu(&self) -> bool {
        let r = self.renderer.to_ascii_lowercase();
        !(r.contains("llvmpipe") || r.contains("softpipe") || r.contains("swrast"))
    }
}

type GlQuery = Result<(GlLimits, GlDevice), GlProbeError>;

fn gl_query() -> Result<&'static (GlLimits, GlDevice), EnvError> {
    static QUERY: std::sync::OnceLock<GlQuery> = std::sync::OnceLock::new();
    QUERY
        .get_or_init(query_gl_limits)
        .as_ref()
        .map_err(|e| RenderError::Probe(e.clone()).into())
}

/// The limits of the EGL device rendering uses, read once per process from a 1 x 1 context.
pub fn gl_limits() -> Result<GlLimits, EnvError> {
    gl_query().map(|q| q.0)
}

/// The EGL device rendering uses (the first that opens a context, as the renderer picks it),
/// read with [`gl_limits`].
pub fn gl_device() -> Result<GlDevice, EnvError> {
    gl_query().map(|q| q.1.clone())
}

fn query_gl_limits() -> GlQuery {
    use glutin::api::egl::{device::Device, display::Display};
    use glutin::config::{ConfigSurfaceTypes, ConfigTemplateBuilder};
    use glutin::context::{ContextApi, ContextAttributesBuilder, Version};
    use glutin::prelude::{GlDisplay, NotCurrentGlContext, PossiblyCurrentGlContext};
    use glutin::surface::{PbufferSurface, SurfaceAttributesBuilder};
    use std::num::NonZero;
    let one = NonZero::new(1).expect("1 is not zero");
    let egl = |what| move |source| GlProbeError::Egl { what, source };
    let mut last = GlProbeError::NoDevice;
    for device in Device::query_devices().map_err(egl("listing EGL devices"))? {
        // SAFETY: as the renderer does: a device from query_devices, a config and a context of
        // that display, a 1 x 1 pbuffer; GetIntegerv is GL 1.0's, called with the context
        // current and arrays large enough for each query; GetString is GL 1.0's too and returns
        // a static NUL-terminated string (or null).
        let limits = unsafe {
            (|| -> GlQuery {
                let display =
                    Display::with_device(&device, None).map_err(egl("opening a display"))?;
                let template = ConfigTemplateBuilder::new()
                    .with_surface_type(ConfigSurfaceTypes::PBUFFER)
                    .build();
                let config = display
                    .find_configs(template)
                    .map_err(egl("listing configs"))?
                    .next()
                    .ok_or(GlProbeError::NoPbufferConfig)?;
                let attrs = ContextAttributesBuilder::new()
                    .with_context_api(ContextApi::OpenGl(Some(Version::new(2, 0))))
                    .build(None);
                let context = display
                    .create_context(&config, &attrs)
                    .map_err(egl("creating a context"))?;
                let surface = display
                    .create_pbuffer_surface(
                        &config,
                        &SurfaceAttributesBuilder::<PbufferSurface>::new().build(one, one),
                    )
                    .map_err(egl("creating a pbuffer"))?;
                let context = context
                    .make_current(&surface)
                    .map_err(egl("making the context current"))?;
                let get = display.get_proc_address(c"glGetIntegerv");
                if get.is_null() {
                    return Err(GlProbeError::NoFunction("glGetIntegerv"));
                }
                let get: unsafe extern "C" fn(u32, *mut i32) = std::mem::transmute(get);
                let query = |name: u32| {
                    let mut v = [0i32; 2];
                    get(name, v.as_mut_ptr());
                    v.map(|x| x.max(0) as u32)
                };
                let limits = GlLimits {
                    renderbuffer: query(0x84E8)[0],
                    texture: query(0x0D33)[0],
                    viewport: query(0x0D3A),
                    samples: query(0x8D57)[0],
                };
                let get_string = display.get_proc_address(c"glGetString");
                let name = |id: u32| {
                    if get_string.is_null() {
                        return String::new();
                    }
                    let get_string: unsafe extern "C" fn(u32) -> *const std::ffi::c_char =
                        std::mem::transmute(get_string);
                    let p = get_string(id);
                    if p.is_null() {
                        String::new()
                    } else {
                        std::ffi::CStr::from_ptr(p).to_string_lossy().into_owned()
                    }
                };
                let device = GlDevice {
                    vendor: name(0x1F00),
                    renderer: name(0x1F01),
                };
                let _ = context.make_not_current();
                Ok((limits, device))
            })()
        };
        match limits {
            Ok(l) => return Ok(l),
            Err(e) => last = e,
        }
    }
    Err(last)
}

/// Refuses an image size (and the preset's offscreen buffer and shadow map) that the
/// GL device or the free memory cannot hold, before MuJoCo is asked to allocate it.
fn check_size(
    model: &MjModel,
    width: usize,
    height: usize,
    options: RenderOptions,
) -> Result<(), EnvError> {
    let too_large = |what, got, limit| {
        Err(EnvError::PastGlLimit {
            width,
            height,
            what,
            got,
            limit,
        })
    };
    // MuJoCo's own quality settings apply only to the reference preset.
    let vis = &model.ffi().vis;
    let (off, shadow, samples) = match options.quality {
        Quality::Fast => ([width, height], 0, 0),
        Quality::Reference => (
            [
                width.max(vis.global.offwidth.max(0) as usize),
                height.max(vis.global.offheight.max(0) as usize),
            ],
            vis.quality.shadowsize.max(0) as usize,
            vis.quality.offsamples.max(0) as usize,
        ),
    };
    // RGB and depth read back, and the buffer's colour and depth renderbuffers (per sample).
    let bytes = (width as u64 * height as u64).saturating_mul(7)
        + (off[0] as u64 * off[1] as u64).saturating_mul(8 * (samples as u64 + 1));
    crate::memory::check(&format!("a {width}x{height} render"), bytes)?;
    let gl = gl_limits()?;
    let side = gl.renderbuffer.min(gl.viewport[0]).min(gl.viewport[1]);
    if off[0].max(off[1]) > side as usize {
        return too_large("offscreen buffer's side", off[0].max(off[1]), side);
    }
    if shadow > gl.texture as usize {
        return too_large("shadow map", shadow, gl.texture);
    }
    Ok(())
}
