//! Export of a [`Dataset`] to LeRobot's v3.0 layout:
//!
//! ```text
//! meta/info.json                                  codebase_version "v3.0", fps, features, paths
//! meta/stats.json                                 min, max, mean, std, count per feature
//! meta/tasks.parquet                              task (the pandas index), task_index
//! meta/episodes/chunk-000/file-000.parquet        one row per episode: length, where its rows are
//! data/chunk-000/file-000.parquet                 one row per step, many episodes per file
//! ```
//!
//! Keys are renamed to LeRobot's conventions: `proprio` becomes `observation.state` (what a
//! policy sees), `state` becomes `observation.environment_state` (the full simulator state),
//! `img_<camera>` becomes `observation.images.<camera>` (an `image` feature: PNG bytes in the
//! data file, as LeRobot stores image datasets without videos); other keys keep their names.
//! Reals are written as float32, the dtype LeRobot's policies train on. Each data file takes
//! whole episodes until it passes 100 MB; files are grouped 1,000 to a chunk folder.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

use parquet::basic::Compression;
use parquet::data_type::{ByteArray, ByteArrayType, FloatType, Int64Type};
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
use parquet::file::writer::{SerializedFileWriter, SerializedRowGroupWriter};
use parquet::schema::parser::parse_message_type;

use crate::schema::Dtype;
use crate::store::{Column, Dataset, DatasetError};

/// What the dataset itself does not record.
#[derive(Clone, Debug)]
pub struct LeRobotOptions {
    /// Steps per second (the task's control rate).
    pub fps: f64,
    /// The task's instruction, shared by every episode.
    pub task: String,
    /// The robot, as LeRobot's `robot_type` (e.g. "adroit").
    pub robot_type: String,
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
    /// Feature names, in the data files' column order.
    pub features: Vec<String>,
}

/// Data file size at which a new file is started (LeRobot's default).
const FILE_MB: usize = 100;
/// Files per chunk folder (LeRobot's default).
const CHUNK_FILES: usize = 1000;

struct Feature {
    name: String,
    /// Component names from the dataset's schema.
    names: Option<Vec<String>>,
    source: Column,
}

fn lerobot_name(key: &str) -> String {
    match key {
        "proprio" => "observation.state".into(),
        "state" => "observation.environment_state".into(),
        k => match k.strip_prefix("img_") {
            Some(cam) => format!("observation.images.{cam}"),
            None => k.to_string(),
        },
    }
}

fn perr(path: &Path, e: impl std::fmt::Display) -> DatasetError {
    DatasetError {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

/// `(chunk, file)` of data file number `i`.
fn file_index(i: usize) -> (usize, usize) {
    (i / CHUNK_FILES, i % CHUNK_FILES)
}

fn rel_path(kind: &str, i: usize) -> String {
    let (c, f) = file_index(i);
    format!("{kind}/chunk-{c:03}/file-{f:03}.parquet")
}

/// Writes the LeRobot v3.0 dataset for `ds` under `out` (created; must not hold one already).
pub fn export(
    ds: &Dataset,
    out: &Path,
    opts: &LeRobotOptions,
) -> Result<ExportSummary, DatasetError> {
    if ds.is_empty() {
        return Err(perr(out, "the dataset holds no episode"));
    }
    if !(opts.fps.is_finite() && opts.fps > 0.0) {
        return Err(perr(out, format!("fps must be positive, got {}", opts.fps)));
    }
    if out.join("meta").join("info.json").exists() {
        return Err(perr(
            out,
            "already holds a LeRobot dataset; choose a new folder",
        ));
    }
    // The dataset's schema says what each column is.
    let mut features = Vec::new();
    for f in ds.schema().features() {
        if f.dtype == Dtype::Uint8 && (f.shape.len() != 3 || f.shape[2] != 3) {
            return Err(perr(
                out,
                format!("'{}': images must be H x W x 3, got {:?}", f.key, f.shape),
            ));
        }
        features.push(Feature {
            name: lerobot_name(&f.key),
            names: f.names.clone(),
            source: ds.read(&f.key)?,
        });
    }
    let ends: Vec<usize> = ds.episode_ends().iter().map(|&e| e as usize).collect();
    let starts: Vec<usize> = std::iter::once(0).chain(ends.iter().copied()).collect();
    let index = index_values(&starts, opts.fps);

    // Data files: whole episodes, one row group each.
    let schema = Arc::new(parse_message_type(&data_schema(&features)).map_err(|e| perr(out, e))?);
    let props = Arc::new(
        WriterProperties::builder()
            .set_compression(Compression::UNCOMPRESSED)
            .build(),
    );
    let mut episode_file = Vec::new();
    let mut file_no = 0;
    let mut writer: Option<(SerializedFileWriter<std::fs::File>, usize)> = None;
    for (&a, &b) in starts.iter().zip(&ends) {
        if writer
            .as_ref()
            .is_some_and(|(_, bytes)| *bytes > FILE_MB << 20)
        {
            let (w, _) = writer.take().expect("open");
            w.close().map_err(|e| perr(out, e))?;
            file_no += 1;
        }
        if writer.is_none() {
            let path = out.join(rel_path("data", file_no));
            std::fs::create_dir_all(path.parent().expect("has parent"))
                .map_err(|e| perr(&path, e))?;
            let f = std::fs::File::create(&path).map_err(|e| perr(&path, e))?;
            let w = SerializedFileWriter::new(f, schema.clone(), props.clone())
                .map_err(|e| perr(&path, e))?;
            writer = Some((w, 0));
        }
        let (w, bytes) = writer.as_mut().expect("open");
        let path = out.join(rel_path("data", file_no));
        let mut rg = w.next_row_group().map_err(|e| perr(&path, e))?;
        *bytes += write_episode(&mut rg, &features, &index, a, b).map_err(|e| perr(&path, e))?;
        rg.close().map_err(|e| perr(&path, e))?;
        episode_file.push(file_no);
    }
    if let Some((w, _)) = writer {
        w.close().map_err(|e| perr(out, e))?;
    }

    write_episodes(out, &starts, &ends, &episode_file, &opts.task)?;
    write_tasks(out, &opts.task)?;
    let meta = out.join("meta");
    let stats = stats_json(&features, &index, ds.len());
    let info = info_json(&features, ds, opts, file_no + 1);
    for (name, v) in [("info.json", info), ("stats.json", stats)] {
        let p = meta.join(name);
        let text = serde_json::to_string_pretty(&v).map_err(|e| perr(&p, e))?;
        std::fs::write(&p, text).map_err(|e| perr(&p, e))?;
    }
    Ok(ExportSummary {
        episodes: ends.len(),
        frames: ds.len(),
        data_files: file_no + 1,
        features: features
            .iter()
            .map(|f| f.name.clone())
            .chain(INDEX_COLUMNS.iter().map(|s| s.to_string()))
            .collect(),
    })
}

/// The bookkeeping columns' values over the whole dataset (`bounds`: episode starts, then the end).
fn index_values(bounds: &[usize], fps: f64) -> Vec<(&'static str, Vec<f64>)> {
    let mut cols: Vec<(&'static str, Vec<f64>)> =
        INDEX_COLUMNS.iter().map(|c| (*c, Vec::new())).collect();
    for (ep, w) in bounds.windows(2).enumerate() {
        for (i, row) in (w[0]..w[1]).enumerate() {
            let vals = [i as f64 / fps, i as f64, ep as f64, row as f64, 0.0];
            for (c, v) in cols.iter_mut().zip(vals) {
                c.1.push(v);
            }
        }
    }
    cols
}

/// Bookkeeping columns every LeRobot data file ends with.
const INDEX_COLUMNS: [&str; 5] = [
    "timestamp",
    "frame_index",
    "episode_index",
    "index",
    "task_index",
];

fn data_schema(features: &[Feature]) -> String {
    let mut s = String::from("message lerobot {\n");
    for f in features {
        match &f.source {
            Column::F64 { tail, .. } if tail.is_empty() => {
                s += &format!("  required float {};\n", f.name);
            }
            Column::F64 { .. } => {
                s += &format!(
                    "  required group {} (LIST) {{ repeated group list {{ required float element; }} }}\n",
                    f.name
                );
            }
            Column::U8 { .. } => {
                s += &format!(
                    "  required group {} {{ required binary bytes; optional binary path (STRING); }}\n",
                    f.name
                );
            }
        }
    }
    s += "  required float timestamp;\n";
    for c in &INDEX_COLUMNS[1..] {
        s += &format!("  required int64 {c};\n");
    }
    s + "}\n"
}

/// Writes rows `a..b` (episode `ep`) into a row group; returns the bytes of values written.
fn write_episode(
    rg: &mut SerializedRowGroupWriter<'_, std::fs::File>,
    features: &[Feature],
    index: &[(&'static str, Vec<f64>)],
    a: usize,
    b: usize,
) -> parquet::errors::Result<usize> {
    let n = b - a;
    let mut bytes = 0;
    for f in features {
        let mut col = rg.next_column()?.expect("schema column");
        match &f.source {
            Column::F64 { tail, data } => {
                let w = tail.iter().product::<usize>().max(1);
                let vals: Vec<f32> = data[a * w..b * w].iter().map(|&x| x as f32).collect();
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
            Column::U8 { tail, data } => {
                let (h, wd) = (tail[0], tail[1]);
                let step = h * wd * 3;
                let pngs: Vec<ByteArray> = (a..b)
                    .map(|i| png_bytes(&data[i * step..(i + 1) * step], wd as u32, h as u32))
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
        }
    }
    let (timestamp, ints) = index.split_first().expect("index columns");
    let mut col = rg.next_column()?.expect("timestamp");
    let t: Vec<f32> = timestamp.1[a..b].iter().map(|&x| x as f32).collect();
    col.typed::<FloatType>().write_batch(&t, None, None)?;
    col.close()?;
    for (_, v) in ints {
        let v: Vec<i64> = v[a..b].iter().map(|&x| x as i64).collect();
        let mut col = rg.next_column()?.expect("index column");
        col.typed::<Int64Type>().write_batch(&v, None, None)?;
        col.close()?;
    }
    Ok(bytes + n * 36)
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

fn write_episodes(
    out: &Path,
    starts: &[usize],
    ends: &[usize],
    files: &[usize],
    task: &str,
) -> Result<(), DatasetError> {
    let path = out.join(rel_path("meta/episodes", 0));
    std::fs::create_dir_all(path.parent().expect("has parent")).map_err(|e| perr(&path, e))?;
    let schema = "message episodes {
  required int64 episode_index;
  required group tasks (LIST) { repeated group list { required binary element (STRING); } }
  required int64 length;
  required int64 data/chunk_index;
  required int64 data/file_index;
  required int64 dataset_from_index;
  required int64 dataset_to_index;
  required int64 meta/episodes/chunk_index;
  required int64 meta/episodes/file_index;
}";
    let n = ends.len();
    let ints: Vec<Vec<i64>> = vec![
        (0..n as i64).collect(),
        ends.iter()
            .zip(starts)
            .map(|(b, a)| (b - a) as i64)
            .collect(),
        files.iter().map(|&f| file_index(f).0 as i64).collect(),
        files.iter().map(|&f| file_index(f).1 as i64).collect(),
        starts[..n].iter().map(|&a| a as i64).collect(),
        ends.iter().map(|&b| b as i64).collect(),
        vec![0; n],
        vec![0; n],
    ];
    write_table(&path, schema, None, |rg| {
        let mut col = rg.next_column()?.expect("episode_index");
        col.typed::<Int64Type>().write_batch(&ints[0], None, None)?;
        col.close()?;
        let mut col = rg.next_column()?.expect("tasks");
        let names = vec![ByteArray::from(task); n];
        col.typed::<ByteArrayType>()
            .write_batch(&names, Some(&vec![1; n]), Some(&vec![0; n]))?;
        col.close()?;
        for v in &ints[1..] {
            let mut col = rg.next_column()?.expect("int column");
            col.typed::<Int64Type>().write_batch(v, None, None)?;
            col.close()?;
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
    let schema = Arc::new(parse_message_type(schema).map_err(|e| perr(path, e))?);
    let mut props = WriterProperties::builder();
    if let Some((k, v)) = meta {
        props = props.set_key_value_metadata(Some(vec![KeyValue::new(k.to_string(), v)]));
    }
    let f = std::fs::File::create(path).map_err(|e| perr(path, e))?;
    let mut w =
        SerializedFileWriter::new(f, schema, Arc::new(props.build())).map_err(|e| perr(path, e))?;
    let mut rg = w.next_row_group().map_err(|e| perr(path, e))?;
    fill(&mut rg).map_err(|e| perr(path, e))?;
    rg.close().map_err(|e| perr(path, e))?;
    w.close().map_err(|e| perr(path, e))?;
    Ok(())
}

fn feature_json(f: &Feature) -> serde_json::Value {
    match &f.source {
        Column::F64 { tail, .. } => serde_json::json!({
            "dtype": "float32",
            "shape": if tail.is_empty() { vec![1] } else { tail.clone() },
            "names": f.names,
        }),
        Column::U8 { tail, .. } => serde_json::json!({
            "dtype": "image",
            "shape": tail,
            "names": ["height", "width", "channels"],
        }),
    }
}

fn info_json(
    features: &[Feature],
    ds: &Dataset,
    opts: &LeRobotOptions,
    files: usize,
) -> serde_json::Value {
    let mut feats = serde_json::Map::new();
    for f in features {
        feats.insert(f.name.clone(), feature_json(f));
    }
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
    serde_json::json!({
        "codebase_version": "v3.0",
        "robot_type": opts.robot_type,
        "total_episodes": ds.episodes(),
        "total_frames": ds.len(),
        "total_tasks": 1,
        "total_data_files": files,
        "chunks_size": CHUNK_FILES,
        "data_files_size_in_mb": FILE_MB,
        "video_files_size_in_mb": 500,
        "fps": opts.fps,
        "splits": {"train": format!("0:{}", ds.episodes())},
        "data_path": "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet",
        "video_path": null,
        "features": feats,
    })
}

/// Per-dimension min, max, mean, std and count; images per channel, scaled to [0, 1].
fn stats_json(
    features: &[Feature],
    index: &[(&'static str, Vec<f64>)],
    frames: usize,
) -> serde_json::Value {
    let summary = |cols: Vec<Vec<f64>>, count: usize| {
        let mut m = BTreeMap::new();
        let (mut lo, mut hi, mut mean, mut std) = (vec![], vec![], vec![], vec![]);
        for v in &cols {
            let n = v.len().max(1) as f64;
            let mu = v.iter().sum::<f64>() / n;
            lo.push(v.iter().copied().fold(f64::INFINITY, f64::min));
            hi.push(v.iter().copied().fold(f64::NEG_INFINITY, f64::max));
            std.push((v.iter().map(|x| (x - mu).powi(2)).sum::<f64>() / n).sqrt());
            mean.push(mu);
        }
        m.insert("min", serde_json::json!(lo));
        m.insert("max", serde_json::json!(hi));
        m.insert("mean", serde_json::json!(mean));
        m.insert("std", serde_json::json!(std));
        m.insert("count", serde_json::json!([count]));
        m
    };
    let mut all = serde_json::Map::new();
    for f in features {
        let v = match &f.source {
            Column::F64 { tail, data } => {
                let w = tail.iter().product::<usize>().max(1);
                let cols = (0..w)
                    .map(|d| data.iter().skip(d).step_by(w).copied().collect())
                    .collect();
                serde_json::json!(summary(cols, frames))
            }
            Column::U8 { data, .. } => {
                let cols = (0..3)
                    .map(|c| {
                        data.iter()
                            .skip(c)
                            .step_by(3)
                            .map(|&x| x as f64 / 255.0)
                            .collect()
                    })
                    .collect();
                // LeRobot keeps image statistics with shape (3, 1, 1).
                let s = summary(cols, frames);
                let nest = |v: &serde_json::Value| {
                    serde_json::json!(
                        v.as_array()
                            .expect("list")
                            .iter()
                            .map(|x| [[x]])
                            .collect::<Vec<_>>()
                    )
                };
                serde_json::json!({
                    "min": nest(&s["min"]), "max": nest(&s["max"]),
                    "mean": nest(&s["mean"]), "std": nest(&s["std"]), "count": s["count"],
                })
            }
        };
        all.insert(f.name.clone(), v);
    }
    for (name, v) in index {
        all.insert(
            name.to_string(),
            serde_json::json!(summary(vec![v.clone()], frames)),
        );
    }
    serde_json::Value::Object(all)
}
