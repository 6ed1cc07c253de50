//! Export of a [`Dataset`] to LeRobot's v3.0 layout, as LeRobot itself writes it:
//!
//! ```text
//! meta/info.json                                  codebase_version "v3.0", integer fps, features
//! meta/stats.json                                 per feature: min, max, mean, std, count, q01..q99
//! meta/tasks.parquet                              task (the pandas index), task_index
//! meta/episodes/chunk-000/file-000.parquet        one row per episode: length, where its rows
//!                                                 and video frames are, its stats/<feature>/<stat>
//! data/chunk-000/file-000.parquet                 one row per step, many episodes per file
//! videos/<key>/chunk-000/file-000.mp4             with videos: every episode's frames, in order
//! ```
//!
//! Keys are renamed to LeRobot's conventions: `proprio` becomes `observation.state` (what a
//! policy sees), `state` becomes `observation.environment_state` (the full simulator state),
//! `img_<camera>` becomes `observation.images.<camera>`, `reward` becomes `next.reward` and
//! `success` `next.success` (both describe the step's outcome, after its action), and
//! `next.done` marks each episode's last step; other keys keep their names. Component names
//! kept in the dataset's schema (the actuators of `action`, the joints of the states) become the
//! features' `names`. Reals are written as float32, the dtype LeRobot's policies train on.
//! Images are PNG bytes in the data files (an `image` feature) or, with
//! [`LeRobotOptions::video`], AV1 MP4 files (a `video` feature; see [`crate::video`]), one per
//! camera.
//!
//! The export streams: one episode is read, its statistics computed and its rows written
//! before the next is read. Each data file takes whole episodes until it passes 100 MB; files
//! are grouped 1,000 to a chunk folder. The dataset statistics are aggregated from the
//! episodes' ([`crate::stats`]), so they equal what LeRobot recomputes from the episode table
//! (after `delete_episodes`, for example).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use parquet::basic::Compression;
use parquet::data_type::{BoolType, ByteArray, ByteArrayType, DoubleType, FloatType, Int64Type};
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
use parquet::file::writer::{SerializedFileWriter, SerializedRowGroupWriter};
use parquet::schema::parser::parse_message_type;

use crate::error::{DatasetError, ExportError, err};
use crate::schema::Column;
use crate::schema::Dtype;
use crate::stats::{NAMES, Stats};
use crate::store::Dataset;
use crate::video::{self, VideoWriter};

/// What the dataset itself does not record.
#[derive(Clone, Debug)]
pub struct LeRobotOptions {
    /// Frames per second (the task's control rate); LeRobot keeps a whole number.
    pub fps: u32,
    /// The task's instruction, shared by every episode.
    pub task: String,
    /// The robot, as LeRobot's `robot_type` (e.g. "adroit").
    pub robot_type: String,
    /// Camera frames as MP4 video features instead of PNG images in the data files.
    pub video: bool,
    /// Feature names chosen by dataset key, over the default mapping (`proprio` to
    /// `observation.state`, `img_<camera>` to `observation.images.<camera>`, ...): a
    /// Diffusion Policy store's `img` or `state`, say, to LeRobot's names.
    pub rename: Vec<(String, String)>,
}

/// What an export wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct ExportSummary {
    /// Episodes written.
    pub episodes: usize,
    /// Steps (rows) written.
    pub frames: usize,
    /// Data files written.
    pub data_files: usize,
    /// Video files written.
    pub video_files: usize,
    /// Feature names, as in `meta/info.json`.
    pub features: Vec<String>,
}

/// Data file size at which a new file is started (LeRobot's default).
const FILE_MB: usize = 100;
/// The decoder LeRobot records in `video.video_backend` (its default, PyAV).
pub const VIDEO_BACKEND: &str = "pyav";

/// Video file size LeRobot 0.7 starts a new video file at (info.json records it; an export
/// writes one file per camera).
const VIDEO_MB: usize = 200;
/// Files per chunk folder (LeRobot's default).
const CHUNK_FILES: usize = 1000;

/// What a feature's values are.
#[derive(Clone, Debug, PartialEq)]
enum Kind {
    /// float32, per-step shape `tail` (a scalar when empty).
    Real(Vec<usize>),
    /// Booleans (0/1 in the dataset).
    Bool,
    /// PNG bytes in the data file.
    Image(usize, usize),
    /// Frames of an MP4 file.
    Video(usize, usize),
}

struct Feature {
    name: String,
    /// The dataset key it comes from.
    key: String,
    kind: Kind,
    names: Option<Vec<String>>,
}

fn lerobot_name(key: &str) -> String {
    match key {
        "proprio" => "observation.state".into(),
        "state" => "observation.environment_state".into(),
        "reward" => "next.reward".into(),
        "success" => "next.success".into(),
        k => match k.strip_prefix("img_") {
            Some(cam) => format!("observation.images.{cam}"),
            None => k.to_string(),
        },
    }
}

/// `(chunk, file)` of file number `i`.
fn file_index(i: usize) -> (usize, usize) {
    (i / CHUNK_FILES, i % CHUNK_FILES)
}

fn rel_path(kind: &str, i: usize, ext: &str) -> String {
    let (c, f) = file_index(i);
    format!("{kind}/chunk-{c:03}/file-{f:03}.{ext}")
}

/// Bookkeeping columns every LeRobot data file ends with (after `next.done`).
const INDEX_COLUMNS: [&str; 5] = [
    "timestamp",
    "frame_index",
    "episode_index",
    "index",
    "task_index",
];

/// One episode's values of one feature.
enum Values {
    Reals(Vec<f64>),
    Bytes(Vec<u8>),
}

/// The episode table, filled one episode at a time.
#[derive(Default)]
struct EpisodeRows {
    ints: Vec<(String, Vec<i64>)>,
    floats: Vec<(String, Vec<f64>)>,
    stats: Vec<(String, Vec<Stats>, bool)>,
}

impl EpisodeRows {
    fn int(&mut self, name: &str, v: i64) {
        match self.ints.iter_mut().find(|(n, _)| n == name) {
            Some((_, col)) => col.push(v),
            None => self.ints.push((name.to_string(), vec![v])),
        }
    }
    fn float(&mut self, name: &str, v: f64) {
        match self.floats.iter_mut().find(|(n, _)| n == name) {
            Some((_, col)) => col.push(v),
            None => self.floats.push((name.to_string(), vec![v])),
        }
    }
    fn stat(&mut self, name: &str, s: Stats, image: bool) {
        match self.stats.iter_mut().find(|(n, _, _)| n == name) {
            Some((_, col, _)) => col.push(s),
            None => self.stats.push((name.to_string(), vec![s], image)),
        }
    }
}

/// Writes the LeRobot v3.0 dataset for `ds` under `out` (created; must not hold one already);
/// `progress(steps)` is told the steps of each episode written.
///
/// A failed export removes what it wrote: the folders it created, or, in a folder that was
/// there before, every file and folder that was not.
pub fn export(
    ds: &Dataset,
    out: &Path,
    opts: &LeRobotOptions,
    progress: &mut dyn FnMut(usize),
) -> Result<ExportSummary, DatasetError> {
    // The outermost folder the export creates, if `out` is not there yet.
    let created = out
        .ancestors()
        .take_while(|p| !p.as_os_str().is_empty() && std::fs::symlink_metadata(p).is_err())
        .last()
        .map(Path::to_path_buf);
    let before = match created {
        Some(_) => std::collections::BTreeSet::new(),
        None => tree(out),
    };
    let r = export_into(ds, out, opts, progress);
    if r.is_err() {
        match &created {
            Some(dir) => {
                let _ = std::fs::remove_dir_all(dir);
            }
            None => remove_new(out, &before),
        }
    }
    r
}

/// Every path under `dir` (links are not followed).
fn tree(dir: &Path) -> std::collections::BTreeSet<PathBuf> {
    let mut all = std::collections::BTreeSet::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
            if e.file_type().is_ok_and(|t| t.is_dir()) {
                todo.push(e.path());
            }
            all.insert(e.path());
        }
    }
    all
}

/// Removes what is under `dir` but not in `before`.
fn remove_new(dir: &Path, before: &std::collections::BTreeSet<PathBuf>) {
    for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let (p, is_dir) = (e.path(), e.file_type().is_ok_and(|t| t.is_dir()));
        match (before.contains(&p), is_dir) {
            (true, true) => remove_new(&p, before),
            (true, false) => {}
            (false, true) => {
                let _ = std::fs::remove_dir_all(&p);
            }
            (false, false) => {
                let _ = std::fs::remove_file(&p);
            }
        }
    }
}

fn export_into(
    ds: &Dataset,
    out: &Path,
    opts: &LeRobotOptions,
    progress: &mut dyn FnMut(usize),
) -> Result<ExportSummary, DatasetError> {
    if ds.is_empty() {
        return Err(err(out, ExportError::NoEpisode));
    }
    if opts.fps == 0 {
        return Err(err(out, ExportError::Fps));
    }
    if out.join("meta").join("info.json").exists() {
        return Err(err(out, ExportError::Exists));
    }
    let features = features_of(ds, out, opts.video, &opts.rename)?;
    let ends: Vec<usize> = ds.episode_ends().iter().map(|&e| e as usize).collect();
    let starts: Vec<usize> = std::iter::once(0).chain(ends.iter().copied()).collect();

    let schema = Arc::new(parse_message_type(&data_schema(&features)).map_err(|e| err(out, e))?);
    let props = Arc::new(
        WriterProperties::builder()
            .set_compression(Compression::SNAPPY)
            .build(),
    );
    let mut videos: Vec<(String, VideoWriter)> = Vec::new();
    for f in &features {
        if let Kind::Video(h, w) = f.kind {
            let path = out.join(rel_path(&format!("videos/{}", f.name), 0, "mp4"));
            let v = VideoWriter::create(&path, w, h, opts.fps, video::Codec::Av1)
                .map_err(|e| err(&path, e))?;
            videos.push((f.name.clone(), v));
        }
    }
    let mut rows = EpisodeRows::default();
    let mut file_no = 0;
    let mut writer: Option<(SerializedFileWriter<std::fs::File>, usize)> = None;
    for (ep, (&a, &b)) in starts.iter().zip(&ends).enumerate() {
        if writer
            .as_ref()
            .is_some_and(|(_, bytes)| *bytes > FILE_MB << 20)
        {
            let (w, _) = writer.take().expect("open");
            w.close().map_err(|e| err(out, e))?;
            file_no += 1;
        }
        let path = out.join(rel_path("data", file_no, "parquet"));
        if writer.is_none() {
            std::fs::create_dir_all(path.parent().expect("has parent"))
                .map_err(|e| err(&path, e))?;
            let f = std::fs::File::create(&path).map_err(|e| err(&path, e))?;
            let w = SerializedFileWriter::new(f, schema.clone(), props.clone())
                .map_err(|e| err(&path, e))?;
            writer = Some((w, 0));
        }
        // This episode's values only.
        let mut values = Vec::with_capacity(features.len());
        for f in &features {
            values.push(match ds.read_steps(&f.key, a, b)? {
                Column::F64 { data, .. } => Values::Reals(data),
                Column::U8 { data, .. } => Values::Bytes(data),
            });
        }
        let index = index_values(ep, a, b, opts.fps);
        let (w, bytes) = writer.as_mut().expect("open");
        let mut rg = w.next_row_group().map_err(|e| err(&path, e))?;
        *bytes +=
            write_episode(&mut rg, &features, &values, &index, b - a).map_err(|e| err(&path, e))?;
        rg.close().map_err(|e| err(&path, e))?;
        for (name, v) in videos.iter_mut() {
            let k = features
                .iter()
                .position(|f| &f.name == name)
                .expect("listed");
            let Values::Bytes(px) = &values[k] else {
                unreachable!("video features are bytes")
            };
            let from = v.frames;
            let vpath = out.join(format!("videos/{name}"));
            v.write(px).map_err(|e| err(&vpath, e))?;
            let fps = opts.fps as f64;
            rows.int(&format!("videos/{name}/chunk_index"), 0);
            rows.int(&format!("videos/{name}/file_index"), 0);
            rows.float(&format!("videos/{name}/from_timestamp"), from as f64 / fps);
            rows.float(
                &format!("videos/{name}/to_timestamp"),
                v.frames as f64 / fps,
            );
        }
        rows.int("episode_index", ep as i64);
        rows.int("length", (b - a) as i64);
        rows.int("data/chunk_index", file_index(file_no).0 as i64);
        rows.int("data/file_index", file_index(file_no).1 as i64);
        rows.int("dataset_from_index", a as i64);
        rows.int("dataset_to_index", b as i64);
        for (f, v) in features.iter().zip(&values) {
            let s = match (v, &f.kind) {
                (Values::Bytes(px), _) => Stats::of_frames(px, b - a),
                (Values::Reals(x), Kind::Bool) => Stats::of_rows(x, 1),
                (Values::Reals(x), Kind::Real(tail)) => {
                    let stored: Vec<f64> = x.iter().map(|&v| v as f32 as f64).collect();
                    Stats::of_rows(&stored, tail.iter().product::<usize>().max(1))
                }
                (Values::Reals(_), _) => unreachable!("images are bytes"),
            };
            rows.stat(
                &f.name,
                s,
                matches!(f.kind, Kind::Image(..) | Kind::Video(..)),
            );
        }
        for (name, v) in &index {
            let stored: Vec<f64> = if *name == "timestamp" {
                v.iter().map(|&x| x as f32 as f64).collect()
            } else {
                v.clone()
            };
            rows.stat(name, Stats::of_rows(&stored, 1), false);
        }
        rows.int("meta/episodes/chunk_index", 0);
        rows.int("meta/episodes/file_index", 0);
        progress(b - a);
    }
    if let Some((w, _)) = writer {
        w.close().map_err(|e| err(out, e))?;
    }
    let video_files = videos.len();
    for (name, v) in videos {
        let vpath = out.join(format!("videos/{name}"));
        v.finish().map_err(|e| err(&vpath, e))?;
    }

    write_episodes(out, &rows, ends.len(), &opts.task)?;
    write_tasks(out, &opts.task)?;
    let meta = out.join("meta");
    let stats = stats_json(&rows);
    let info = info_json(&features, ds, opts);
    for (name, v) in [("info.json", info.clone()), ("stats.json", stats)] {
        let p = meta.join(name);
        let text = serde_json::to_string_pretty(&v).map_err(|e| err(&p, e))?;
        std::fs::write(&p, text).map_err(|e| err(&p, e))?;
    }
    Ok(ExportSummary {
        episodes: ends.len(),
        frames: ds.len(),
        data_files: file_no + 1,
        video_files,
        features: info["features"]
            .as_object()
            .expect("object")
            .keys()
            .cloned()
            .collect(),
    })
}

/// The exported features of `ds`, in the data files' column order (video features last; they
/// have no column).
fn features_of(
    ds: &Dataset,
    out: &Path,
    video: bool,
    rename: &[(String, String)],
) -> Result<Vec<Feature>, DatasetError> {
    for (key, _) in rename {
        if !ds.schema().features().any(|f| &f.key == key) {
            return Err(err(out, ExportError::NoSuchKey { key: key.clone() }));
        }
    }
    let mut features = Vec::new();
    for f in ds.schema().features() {
        let kind = if f.dtype == Dtype::Uint8 {
            if f.shape.len() != 3 || f.shape[2] != 3 {
                return Err(err(
                    out,
                    ExportError::NotAnImage {
                        key: f.key.clone(),
                        shape: f.shape.clone(),
                    },
                ));
            }
            if video {
                Kind::Video(f.shape[0], f.shape[1])
            } else {
                Kind::Image(f.shape[0], f.shape[1])
            }
        } else if f.key == "success" || f.dtype == Dtype::Bool {
            if f.step_len() != 1 {
                return Err(err(out, ExportError::NotAFlag { key: f.key.clone() }));
            }
            Kind::Bool
        } else {
            Kind::Real(f.shape.clone())
        };
        let name = match rename.iter().rev().find(|(k, _)| *k == f.key) {
            Some((_, n)) => n.clone(),
            None => lerobot_name(&f.key),
        };
        if INDEX_COLUMNS.contains(&name.as_str()) || name == "next.done" {
            return Err(err(
                out,
                ExportError::Reserved {
                    key: f.key.clone(),
                    name,
                },
            ));
        }
        if let Some(other) = features.iter().find(|o: &&Feature| o.name == name) {
            return Err(err(
                out,
                ExportError::Collision {
                    first: other.key.clone(),
                    second: f.key.clone(),
                    name,
                },
            ));
        }
        features.push(Feature {
            name,
            key: f.key.clone(),
            kind,
            names: f.names.clone(),
        });
    }
    features.sort_by_key(|f| matches!(f.kind, Kind::Video(..)));
    Ok(features)
}

/// The bookkeeping columns of episode `ep` (dataset rows `a..b`): `next.done`, then
/// [`INDEX_COLUMNS`].
fn index_values(ep: usize, a: usize, b: usize, fps: u32) -> Vec<(&'static str, Vec<f64>)> {
    let n = b - a;
    vec![
        (
            "next.done",
            (0..n).map(|i| (i + 1 == n) as u8 as f64).collect(),
        ),
        ("timestamp", (0..n).map(|i| i as f64 / fps as f64).collect()),
        ("frame_index", (0..n).map(|i| i as f64).collect()),
        ("episode_index", vec![ep as f64; n]),
        ("index", (a..b).map(|i| i as f64).collect()),
        ("task_index", vec![0.0; n]),
    ]
}

fn data_schema(features: &[Feature]) -> String {
    let mut s = String::from("message lerobot {\n");
    for f in features {
        match &f.kind {
            Kind::Real(tail) if tail.is_empty() => {
                s += &format!("  required float {};\n", f.name);
            }
            Kind::Real(_) => {
                s += &format!(
                    "  required group {} (LIST) {{ repeated group list {{ required float element; }} }}\n",
                    f.name
                );
            }
            Kind::Bool => s += &format!("  required boolean {};\n", f.name),
            Kind::Image(..) => {
                s += &format!(
                    "  required group {} {{ required binary bytes; optional binary path (STRING); }}\n",
                    f.name
                );
            }
            Kind::Video(..) => {}
        }
    }
    s += "  required boolean next.done;\n  required float timestamp;\n";
    for c in &INDEX_COLUMNS[1..] {
        s += &format!("  required int64 {c};\n");
    }
    s + "}\n"
}

/// Writes one episode's `n` rows into a row group; returns the bytes of values written.
fn write_episode(
    rg: &mut SerializedRowGroupWriter<'_, std::fs::File>,
    features: &[Feature],
    values: &[Values],
    index: &[(&'static str, Vec<f64>)],
    n: usize,
) -> parquet::errors::Result<usize> {
    let mut bytes = 0;
    for (f, v) in features.iter().zip(values) {
        match (&f.kind, v) {
            (Kind::Real(tail), Values::Reals(data)) => {
                let mut col = rg.next_column()?.expect("schema column");
                let w = tail.iter().product::<usize>().max(1);
                let vals: Vec<f32> = data.iter().map(|&x| x as f32).collect();
                if tail.is_empty() {
                    col.typed::<FloatType>().write_batch(&vals, None, None)?;
                } else {
                    let def = vec![1i16; vals.len()];
                    let rep: Vec<i16> = (0..vals.len()).map(|i| (i % w != 0) as i16).collect();
                    col.typed::<FloatType>()
                        .write_batch(&vals, Some(&def), Some(&rep))?;
                }
                bytes += vals.len() * 4;
                col.close()?;
            }
            (Kind::Bool, Values::Reals(data)) => {
                let mut col = rg.next_column()?.expect("schema column");
                let vals: Vec<bool> = data.iter().map(|&x| x != 0.0).collect();
                col.typed::<BoolType>().write_batch(&vals, None, None)?;
                bytes += vals.len();
                col.close()?;
            }
            (Kind::Image(h, w), Values::Bytes(data)) => {
                let mut col = rg.next_column()?.expect("schema column");
                let step = h * w * 3;
                let pngs: Vec<ByteArray> = (0..n)
                    .map(|i| png_bytes(&data[i * step..(i + 1) * step], *w as u32, *h as u32))
                    .collect::<Result<_, _>>()?;
                bytes += pngs.iter().map(|p| p.len()).sum::<usize>();
                col.typed::<ByteArrayType>()
                    .write_batch(&pngs, None, None)?;
                col.close()?;
                // The image's path: absent (the bytes are inline).
                let mut col = rg.next_column()?.expect("schema column");
                col.typed::<ByteArrayType>()
                    .write_batch(&[], Some(&vec![0; n]), None)?;
                col.close()?;
            }
            (Kind::Video(..), _) => {}
            _ => unreachable!("a feature's values match its kind"),
        }
    }
    let mut col = rg.next_column()?.expect("next.done");
    let done: Vec<bool> = index[0].1.iter().map(|&x| x != 0.0).collect();
    col.typed::<BoolType>().write_batch(&done, None, None)?;
    col.close()?;
    let mut col = rg.next_column()?.expect("timestamp");
    let t: Vec<f32> = index[1].1.iter().map(|&x| x as f32).collect();
    col.typed::<FloatType>().write_batch(&t, None, None)?;
    col.close()?;
    for (_, v) in &index[2..] {
        let v: Vec<i64> = v.iter().map(|&x| x as i64).collect();
        let mut col = rg.next_column()?.expect("index column");
        col.typed::<Int64Type>().write_batch(&v, None, None)?;
        col.close()?;
    }
    Ok(bytes + n * 37)
}

fn png_bytes(rgb: &[u8], w: u32, h: u32) -> parquet::errors::Result<ByteArray> {
    let mut buf = Vec::new();
    let to_err = |e: png::EncodingError| parquet::errors::ParquetError::General(e.to_string());
    {
        let mut enc = png::Encoder::new(&mut buf, w, h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut wr = enc.write_header().map_err(to_err)?;
        wr.write_image_data(rgb).map_err(to_err)?;
    }
    Ok(ByteArray::from(buf))
}

/// Parquet schema line of a list of doubles nested `depth` deep (1: a vector; 3: LeRobot's
/// per-channel image statistics, shape (3, 1, 1)), or of int64 (`count`).
fn list_schema(name: &str, depth: usize, leaf: &str) -> String {
    let mut s = format!("  required group {name} (LIST) {{ repeated group list {{ ");
    for _ in 1..depth {
        s += "required group element (LIST) { repeated group list { ";
    }
    s += &format!("required {leaf} element; ");
    for _ in 1..depth {
        s += "} } ";
    }
    s + "} }\n"
}

fn write_episodes(
    out: &Path,
    rows: &EpisodeRows,
    n: usize,
    task: &str,
) -> Result<(), DatasetError> {
    let path = out.join(rel_path("meta/episodes", 0, "parquet"));
    std::fs::create_dir_all(path.parent().expect("has parent")).map_err(|e| err(&path, e))?;
    let int = |name: &str| {
        rows.ints
            .iter()
            .find(|(k, _)| k == name)
            .map(|(_, v)| v.clone())
            .expect("filled per episode")
    };
    // LeRobot's column order: references first, statistics, then the table's own place.
    let head = [
        "episode_index",
        "length",
        "data/chunk_index",
        "data/file_index",
        "dataset_from_index",
        "dataset_to_index",
    ];
    let tail = ["meta/episodes/chunk_index", "meta/episodes/file_index"];
    let videos: Vec<&String> = rows
        .ints
        .iter()
        .map(|(k, _)| k)
        .filter(|k| k.starts_with("videos/"))
        .collect();
    let mut schema = String::from("message episodes {\n");
    schema += "  required int64 episode_index;\n";
    schema += "  required group tasks (LIST) { repeated group list { required binary element (STRING); } }\n";
    for k in &head[1..] {
        schema += &format!("  required int64 {k};\n");
    }
    for k in &videos {
        schema += &format!("  required int64 {k};\n");
    }
    for (k, _) in &rows.floats {
        schema += &format!("  required double {k};\n");
    }
    for (name, _, image) in &rows.stats {
        for s in NAMES {
            let col = format!("stats/{name}/{s}");
            schema += &if s == "count" {
                list_schema(&col, 1, "int64")
            } else {
                list_schema(&col, if *image { 3 } else { 1 }, "double")
            };
        }
    }
    for k in tail {
        schema += &format!("  required int64 {k};\n");
    }
    schema += "}";
    write_table(&path, &schema, None, |rg| {
        let ints = |rg: &mut SerializedRowGroupWriter<'_, std::fs::File>, v: &[i64]| {
            let mut col = rg.next_column()?.expect("int column");
            col.typed::<Int64Type>().write_batch(v, None, None)?;
            col.close()
        };
        ints(rg, &int("episode_index"))?;
        let mut col = rg.next_column()?.expect("tasks");
        let names = vec![ByteArray::from(task); n];
        col.typed::<ByteArrayType>()
            .write_batch(&names, Some(&vec![1; n]), Some(&vec![0; n]))?;
        col.close()?;
        for k in &head[1..] {
            ints(rg, &int(k))?;
        }
        for k in &videos {
            ints(rg, &int(k))?;
        }
        for (_, v) in &rows.floats {
            let mut col = rg.next_column()?.expect("float column");
            col.typed::<DoubleType>().write_batch(v, None, None)?;
            col.close()?;
        }
        for (_, per_episode, image) in &rows.stats {
            for s in NAMES {
                let mut col = rg.next_column()?.expect("stats column");
                let vals: Vec<Vec<f64>> = per_episode.iter().map(|st| st.get(s)).collect();
                let flat: Vec<f64> = vals.iter().flatten().copied().collect();
                let depth = if *image && s != "count" { 3 } else { 1 };
                let def = vec![depth as i16; flat.len()];
                // A new row starts at level 0; each channel of an image starts a new outer
                // element (level 1); the inner lists hold one value each.
                let rep: Vec<i16> = vals
                    .iter()
                    .flat_map(|v| (0..v.len()).map(|i| (i != 0) as i16))
                    .collect();
                if s == "count" {
                    let c: Vec<i64> = flat.iter().map(|&x| x as i64).collect();
                    col.typed::<Int64Type>()
                        .write_batch(&c, Some(&def), Some(&rep))?;
                } else {
                    col.typed::<DoubleType>()
                        .write_batch(&flat, Some(&def), Some(&rep))?;
                }
                col.close()?;
            }
        }
        for k in tail {
            ints(rg, &int(k))?;
        }
        Ok(())
    })
}

fn write_tasks(out: &Path, task: &str) -> Result<(), DatasetError> {
    let path = out.join("meta").join("tasks.parquet");
    let schema = "message tasks { required int64 task_index; required binary task (STRING); }";
    // The task string is the table's index when read with pandas, as LeRobot expects.
    let pandas = serde_json::json!({
        "index_columns": ["task"],
        "column_indexes": [],
        "columns": [
            {"name": "task_index", "field_name": "task_index", "pandas_type": "int64", "numpy_type": "int64", "metadata": null},
            {"name": "task", "field_name": "task", "pandas_type": "unicode", "numpy_type": "object", "metadata": null}
        ],
        "creator": {"library": "dexforge", "version": env!("CARGO_PKG_VERSION")},
        "pandas_version": "2.2.0"
    });
    write_table(&path, schema, Some(("pandas", pandas.to_string())), |rg| {
        let mut col = rg.next_column()?.expect("task_index");
        col.typed::<Int64Type>().write_batch(&[0], None, None)?;
        col.close()?;
        let mut col = rg.next_column()?.expect("task");
        col.typed::<ByteArrayType>()
            .write_batch(&[ByteArray::from(task)], None, None)?;
        col.close()
    })
}

/// Writes a one-row-group parquet file.
fn write_table(
    path: &Path,
    schema: &str,
    meta: Option<(&str, String)>,
    fill: impl FnOnce(&mut SerializedRowGroupWriter<'_, std::fs::File>) -> parquet::errors::Result<()>,
) -> Result<(), DatasetError> {
    let schema = Arc::new(parse_message_type(schema).map_err(|e| err(path, e))?);
    let mut props = WriterProperties::builder().set_compression(Compression::SNAPPY);
    if let Some((k, v)) = meta {
        props = props.set_key_value_metadata(Some(vec![KeyValue::new(k.to_string(), v)]));
    }
    let f = std::fs::File::create(path).map_err(|e| err(path, e))?;
    let mut w =
        SerializedFileWriter::new(f, schema, Arc::new(props.build())).map_err(|e| err(path, e))?;
    let mut rg = w.next_row_group().map_err(|e| err(path, e))?;
    fill(&mut rg).map_err(|e| err(path, e))?;
    rg.close().map_err(|e| err(path, e))?;
    w.close().map_err(|e| err(path, e))?;
    Ok(())
}

fn feature_json(f: &Feature, fps: u32) -> serde_json::Value {
    match &f.kind {
        Kind::Real(tail) => serde_json::json!({
            "dtype": "float32",
            "shape": if tail.is_empty() { vec![1] } else { tail.clone() },
            "names": f.names,
        }),
        Kind::Bool => serde_json::json!({"dtype": "bool", "shape": [1], "names": null}),
        Kind::Image(h, w) => serde_json::json!({
            "dtype": "image",
            "shape": [h, w, 3],
            "names": ["height", "width", "channels"],
        }),
        Kind::Video(h, w) => {
            // What LeRobot 0.7 records of a video: the stream's properties, the encoder
            // settings it would re-encode with (`video.<setting>`) and `is_depth_map`.
            let mut info = serde_json::json!({
                "video.height": h,
                "video.width": w,
                "video.codec": video::CODEC_NAME,
                "video.pix_fmt": video::PIX_FMT,
                "video.fps": fps,
                "video.channels": 3,
                "has_audio": false,
                "video.g": video::GOP,
                "video.crf": video::CRF,
                "video.fast_decode": 0,
                "video.video_backend": VIDEO_BACKEND,
                "video.extra_options": {},
                "is_depth_map": false,
            });
            if !video::uses_small_codec(*w, *h) {
                info["video.preset"] = video::PRESET.into();
            }
            serde_json::json!({
                "dtype": "video",
                "shape": [h, w, 3],
                "names": ["height", "width", "channels"],
                "info": info,
            })
        }
    }
}

fn info_json(features: &[Feature], ds: &Dataset, opts: &LeRobotOptions) -> serde_json::Value {
    let mut feats = serde_json::Map::new();
    for f in features {
        feats.insert(f.name.clone(), feature_json(f, opts.fps));
    }
    feats.insert(
        "next.done".into(),
        serde_json::json!({"dtype": "bool", "shape": [1], "names": null}),
    );
    feats.insert(
        "timestamp".into(),
        serde_json::json!({"dtype": "float32", "shape": [1], "names": null}),
    );
    for c in &INDEX_COLUMNS[1..] {
        feats.insert(
            c.to_string(),
            serde_json::json!({"dtype": "int64", "shape": [1], "names": null}),
        );
    }
    let video = features.iter().any(|f| matches!(f.kind, Kind::Video(..)));
    serde_json::json!({
        "codebase_version": "v3.0",
        "robot_type": opts.robot_type,
        "total_episodes": ds.episodes(),
        "total_frames": ds.len(),
        "total_tasks": 1,
        "chunks_size": CHUNK_FILES,
        "data_files_size_in_mb": FILE_MB,
        "video_files_size_in_mb": VIDEO_MB,
        "fps": opts.fps,
        "splits": {"train": format!("0:{}", ds.episodes())},
        "data_path": "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet",
        "video_path": video.then_some("videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"),
        "features": feats,
    })
}

/// The dataset's statistics, aggregated from the episodes'; image statistics with shape
/// (3, 1, 1) as LeRobot keeps them.
fn stats_json(rows: &EpisodeRows) -> serde_json::Value {
    let mut all = serde_json::Map::new();
    for (name, per_episode, image) in &rows.stats {
        let s = Stats::aggregate(per_episode);
        let mut m = serde_json::Map::new();
        for k in NAMES {
            let v = s.get(k);
            let v = if k == "count" {
                serde_json::json!([s.count])
            } else if *image {
                serde_json::json!(v.iter().map(|x| [[x]]).collect::<Vec<_>>())
            } else {
                serde_json::json!(v)
            };
            m.insert(k.to_string(), v);
        }
        all.insert(name.clone(), serde_json::Value::Object(m));
    }
    serde_json::Value::Object(all)
}
