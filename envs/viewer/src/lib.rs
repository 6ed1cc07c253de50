//! An interactive window on a task, for a machine with a display.
//!
//! Frames come from dexforge's own offscreen EGL renderer ([`Env::render_from`]), so the
//! window shows exactly what `dexforge render` and the Python `rgb_array` mode show; the window
//! itself is an X11 window (minifb) that presents them and reports the keys and the mouse.
//! MuJoCo's own viewer is not used: it offers no hooks for a task's reset, actions and pause.
//!
//! Keys handled here: `C` cycles the cameras (the task's, then a free camera), left-drag
//! orbits the free camera and the wheel zooms it, `Esc`/`Q` close the window. The other keys
//! are reported as [`Control`]s for the caller's loop (`dexforge view`): space pause/run, `R`
//! reset, `Z`/`A` zero/random actions, `N` one step; for `dexforge teleop` also `S` start/stop
//! recording, `D` discard, `O` set the wrist origin. [`Viewer::set_status`] draws a status line
//! over the bottom of the frames shown (not over the frames returned).

#![warn(missing_docs)]

use dexforge_envs::{Env, EnvError, Image, Quality, RenderOptions};
use dexforge_mjcf::mujoco_rs::prelude::MjvCamera;
use minifb::{InputCallback, Key, MouseButton, MouseMode, Window, WindowOptions};
use std::cell::RefCell;
use std::rc::Rc;

/// The name under which the free camera is listed after the task's cameras.
pub const FREE_CAMERA: &str = "free";

/// Degrees the free camera turns per pixel dragged.
const ORBIT_DEG_PER_PIXEL: f64 = 0.3;

/// Why the viewer cannot go on.
#[derive(Debug, thiserror::Error)]
pub enum ViewerError {
    /// No X display to open a window on.
    #[error("no display: {0}")]
    NoDisplay(String),
    /// The window could not be made or updated.
    #[error("viewer window: {0}")]
    Window(String),
    /// Bad options (an unknown camera, an empty size).
    #[error("{0}")]
    Options(String),
    /// The environment failed (rendering, stepping).
    #[error(transparent)]
    Env(#[from] EnvError),
}

/// A request from the keyboard that the caller's loop acts on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Control {
    /// Space: pause, or run again.
    Pause,
    /// `R`: reset (with the next seed).
    Reset,
    /// `Z`: step with zero actions.
    ZeroActions,
    /// `A`: step with random actions.
    RandomActions,
    /// `N`: one step while paused.
    Step,
    /// `S`: start or stop recording an episode.
    Record,
    /// `D`: discard the episode being recorded.
    Discard,
    /// `O`: set the wrist origin (calibration).
    Origin,
}

/// How the window is made.
#[derive(Clone, Debug)]
pub struct ViewerOptions {
    /// Window (and frame) width in pixels.
    pub width: usize,
    /// Window (and frame) height in pixels.
    pub height: usize,
    /// The camera shown first: one of the task's, or [`FREE_CAMERA`]; `None` is the task's
    /// first camera.
    pub camera: Option<String>,
    /// Rendering preset of the frames.
    pub quality: Quality,
    /// The most frames presented per second (0: no limit); the window sleeps to keep to it.
    pub fps: usize,
}

/// An open viewer window on one environment's task.
pub struct Viewer {
    window: Window,
    width: usize,
    height: usize,
    cameras: Vec<String>,
    current: usize,
    free: MjvCamera,
    quality: Quality,
    drag: Option<(f32, f32)>,
    pixels: Vec<u32>,
    presses: Rc<RefCell<Vec<Key>>>,
    controls: Vec<Control>,
    closed: bool,
    moved: bool,
    status: Vec<String>,
    font: Option<ab_glyph::FontVec>,
}

/// Where the status line's font is looked for (Debian's `fonts-dejavu-core`, which
/// scripts/setup.sh installs).
const FONTS: [&str; 3] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSansMono.ttf",
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
];

/// The status line's text height, pixels.
const STATUS_PX: f32 = 13.0;

fn load_font() -> Option<ab_glyph::FontVec> {
    FONTS
        .iter()
        .find_map(|p| ab_glyph::FontVec::try_from_vec(std::fs::read(p).ok()?).ok())
}

/// Draws `lines` over a dark strip at the bottom of `pixels` (0RGB, `width` x `height`).
fn draw_status(
    pixels: &mut [u32],
    width: usize,
    height: usize,
    font: &ab_glyph::FontVec,
    lines: &[String],
) {
    use ab_glyph::{Font, ScaleFont};
    let line_h = (STATUS_PX + 3.0).ceil() as usize;
    let strip = (lines.len() * line_h + 2).min(height);
    for p in &mut pixels[(height - strip) * width..] {
        // Darkened to a third, so the scene still shows through.
        let (r, g, b) = ((*p >> 16) & 0xff, (*p >> 8) & 0xff, *p & 0xff);
        *p = (r / 3) << 16 | (g / 3) << 8 | (b / 3);
    }
    let scaled = font.as_scaled(STATUS_PX);
    for (i, line) in lines.iter().enumerate() {
        let baseline = (height - strip + 1 + i * line_h) as f32 + scaled.ascent();
        let mut x = 4.0f32;
        for c in line.chars() {
            let id = scaled.glyph_id(c);
            let glyph = id.with_scale_and_position(STATUS_PX, ab_glyph::point(x, baseline));
            x += scaled.h_advance(id);
            let Some(outline) = font.outline_glyph(glyph) else {
                continue;
            };
            let bounds = outline.px_bounds();
            outline.draw(|gx, gy, cov| {
                let (px, py) = (
                    bounds.min.x as i64 + gx as i64,
                    bounds.min.y as i64 + gy as i64,
                );
                if px < 0 || py < 0 || px as usize >= width || py as usize >= height {
                    return;
                }
                let p = &mut pixels[py as usize * width + px as usize];
                let blend = |c: u32| -> u32 {
                    let v = f32::from(c as u8) * (1.0 - cov) + 255.0 * cov;
                    v.round().clamp(0.0, 255.0) as u32
                };
                *p = blend(*p >> 16) << 16 | blend(*p >> 8) << 8 | blend(*p);
            });
        }
    }
}

impl Viewer {
    /// Opens a window titled `dexforge view: TASK` on `env`'s task. Fails with
    /// [`ViewerError::NoDisplay`] when `$DISPLAY` is unset or names a display that cannot be
    /// reached.
    pub fn open(env: &Env, options: &ViewerOptions) -> Result<Viewer, ViewerError> {
        let spec = env.spec();
        let (width, height) = (options.width, options.height);
        if width == 0 || height == 0 {
            return Err(ViewerError::Options(format!(
                "window size {width}x{height} is empty"
            )));
        }
        let mut cameras: Vec<String> = spec.cameras.iter().map(|c| c.to_string()).collect();
        cameras.push(FREE_CAMERA.to_string());
        let current = match &options.camera {
            None => 0,
            Some(name) => cameras.iter().position(|c| c == name).ok_or_else(|| {
                ViewerError::Options(format!(
                    "task {} has no camera '{name}' (known: {})",
                    spec.name,
                    cameras.join(", ")
                ))
            })?,
        };
        let display = check_display()?;
        let mut window = Window::new(&title(spec.name), width, height, WindowOptions::default())
            .map_err(|e| window_error(&display, e))?;
        window.set_target_fps(options.fps);
        let presses = Rc::new(RefCell::new(Vec::new()));
        window.set_input_callback(Box::new(KeyPresses {
            presses: presses.clone(),
            down: Vec::new(),
        }));
        Ok(Viewer {
            window,
            width,
            height,
            cameras,
            current,
            free: MjvCamera::new_free(env.model()),
            quality: options.quality,
            drag: None,
            pixels: vec![0; width * height],
            presses,
            controls: Vec::new(),
            closed: false,
            moved: false,
            status: Vec::new(),
            font: None,
        })
    }

    /// Sets the status line drawn over the bottom of the frames shown from the next
    /// [`show`](Self::show) on, one entry a line (none: no status line). Without a font
    /// installed (fonts-dejavu-core), nothing is drawn.
    pub fn set_status(&mut self, lines: Vec<String>) {
        if !lines.is_empty() && self.font.is_none() {
            self.font = load_font();
        }
        self.status = lines;
    }

    /// The camera now shown.
    pub fn camera(&self) -> &str {
        &self.cameras[self.current]
    }

    /// Is the window still open (not closed, no `Esc` or `Q` pressed)?
    pub fn is_open(&self) -> bool {
        !self.closed && self.window.is_open()
    }

    /// The controls pressed during the last [`show`](Self::show) or [`wait`](Self::wait).
    pub fn controls(&self) -> &[Control] {
        &self.controls
    }

    /// Renders `env`'s current state from the current camera, presents it and reads the input
    /// (the cameras, the mouse, the controls). Returns the frame shown.
    pub fn show(&mut self, env: &mut Env) -> Result<Image, ViewerError> {
        let options = RenderOptions {
            quality: self.quality,
            depth: false,
        };
        let frame = if self.current + 1 == self.cameras.len() {
            env.render_from(self.free.clone(), self.width, self.height, options)?
        } else {
            env.render(
                &self.cameras[self.current],
                self.width,
                self.height,
                options,
            )?
        };
        for (p, rgb) in self.pixels.iter_mut().zip(frame.rgb.chunks_exact(3)) {
            *p = u32::from(rgb[0]) << 16 | u32::from(rgb[1]) << 8 | u32::from(rgb[2]);
        }
        if let (Some(font), false) = (&self.font, self.status.is_empty()) {
            draw_status(
                &mut self.pixels,
                self.width,
                self.height,
                font,
                &self.status,
            );
        }
        self.present()?;
        Ok(frame)
    }

    /// Presents the last frame again and reads the input, without rendering (a paused loop
    /// waiting for keys). Returns whether the view changed, so that the caller renders anew.
    pub fn wait(&mut self) -> Result<bool, ViewerError> {
        self.present()?;
        Ok(std::mem::take(&mut self.moved))
    }

    fn present(&mut self) -> Result<(), ViewerError> {
        self.window
            .update_with_buffer(&self.pixels, self.width, self.height)
            .map_err(|e| ViewerError::Window(e.to_string()))?;
        self.read_input();
        Ok(())
    }

    fn read_input(&mut self) {
        self.controls.clear();
        let presses = std::mem::take(&mut *self.presses.borrow_mut());
        for key in presses {
            match key {
                Key::Escape | Key::Q => self.closed = true,
                Key::C => {
                    self.current = (self.current + 1) % self.cameras.len();
                    self.moved = true;
                }
                Key::Space => self.controls.push(Control::Pause),
                Key::R => self.controls.push(Control::Reset),
                Key::Z => self.controls.push(Control::ZeroActions),
                Key::A => self.controls.push(Control::RandomActions),
                Key::N => self.controls.push(Control::Step),
                Key::S => self.controls.push(Control::Record),
                Key::D => self.controls.push(Control::Discard),
                Key::O => self.controls.push(Control::Origin),
                _ => {}
            }
        }
        if self.current + 1 != self.cameras.len() {
            self.drag = None;
            return;
        }
        let pos = self.window.get_mouse_pos(MouseMode::Discard);
        match (self.window.get_mouse_down(MouseButton::Left), pos) {
            (true, Some((x, y))) => {
                if let Some((x0, y0)) = self.drag {
                    let (dx, dy) = (f64::from(x - x0), f64::from(y - y0));
                    if dx != 0.0 || dy != 0.0 {
                        self.free.azimuth -= dx * ORBIT_DEG_PER_PIXEL;
                        self.free.elevation =
                            (self.free.elevation - dy * ORBIT_DEG_PER_PIXEL).clamp(-89.0, 89.0);
                        self.moved = true;
                    }
                }
                self.drag = Some((x, y));
            }
            _ => self.drag = None,
        }
        if let Some((_, dy)) = self.window.get_scroll_wheel().filter(|&(_, dy)| dy != 0.0) {
            self.free.distance *= 0.9f64.powf(f64::from(dy));
            self.moved = true;
        }
    }
}

/// Records every key press as it arrives: polling the keys down once a frame misses a tap
/// pressed and released within one frame. A key held down (auto-repeat) counts once.
struct KeyPresses {
    presses: Rc<RefCell<Vec<Key>>>,
    down: Vec<Key>,
}

impl InputCallback for KeyPresses {
    fn add_char(&mut self, _: u32) {}

    fn set_key_state(&mut self, key: Key, pressed: bool) {
        if !pressed {
            self.down.retain(|&k| k != key);
        } else if !self.down.contains(&key) {
            self.down.push(key);
            self.presses.borrow_mut().push(key);
        }
    }
}

/// The window title of a task's viewer (what an X screenshot tool finds it by).
pub fn title(task: &str) -> String {
    format!("dexforge view: {task}")
}

/// `$DISPLAY`, or why there is none: minifb alone would report only "XOpenDisplay failed".
fn check_display() -> Result<String, ViewerError> {
    match std::env::var("DISPLAY") {
        Ok(d) if !d.is_empty() => Ok(d),
        _ => Err(ViewerError::NoDisplay(
            "$DISPLAY is not set; the viewer needs an X11 display (on a headless machine run it \
             under Xvfb, e.g. `xvfb-run dexforge view ...`, or write frames with `dexforge \
             render`)"
                .into(),
        )),
    }
}

fn window_error(display: &str, e: minifb::Error) -> ViewerError {
    let text = e.to_string();
    if text.contains("XOpenDisplay") {
        ViewerError::NoDisplay(format!(
            "cannot open the X display '{display}' named by $DISPLAY (is an X server running \
             there, and may this user connect to it?)"
        ))
    } else if text.contains("load Xlib") || text.contains("load XCursor") {
        ViewerError::Window(format!(
            "{text} (install libx11-6 and libxcursor1; scripts/setup.sh does)"
        ))
    } else {
        ViewerError::Window(text)
    }
}
