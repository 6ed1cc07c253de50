//! Rollout videos of stored episodes (`demos --video`, `record --video`): a camera's frames
//! from the dataset, in order, as one MP4 file.

use super::{CliError, s};

/// Writes camera `camera`'s frames of episodes `from..` of the dataset at `out`, one after
/// another, to the MP4 file `video` at the dataset's control rate, in `codec`; the frames
/// written.
pub fn episodes_video(
    out: &std::path::Path,
    camera: &str,
    from: usize,
    video: &std::path::Path,
    codec: dexforge::datasets::video::Codec,
) -> Result<usize, CliError> {
    use dexforge::datasets::{Column, Dataset, video::VideoWriter};
    let d = Dataset::open_existing(out).map_err(s)?;
    let fps = d.attrs().map_err(s)?["fps"]
        .as_f64()
        .map(|f| f.round() as u32)
        .ok_or_else(|| CliError::at(out.display(), "no recorded fps"))?;
    let key = format!("img_{camera}");
    let ends = d.episode_ends().to_vec();
    let mut writer: Option<VideoWriter> = None;
    for ep in from..d.episodes() {
        let a = if ep == 0 { 0 } else { ends[ep - 1] as usize };
        let Column::U8 { tail, data } = d.read_steps(&key, a, ends[ep] as usize).map_err(s)? else {
            return Err(CliError::at(
                out.display(),
                format!("data/{key} is not frames"),
            ));
        };
        if writer.is_none() {
            let w = VideoWriter::create(video, tail[1], tail[0], fps, codec)
                .map_err(|e| CliError::at(video.display(), e))?;
            writer = Some(w);
        }
        let w = writer.as_mut().expect("created above");
        w.write(&data)
            .map_err(|e| CliError::at(video.display(), e))?;
    }
    match writer {
        Some(w) => w.finish().map_err(|e| CliError::at(video.display(), e)),
        None => Ok(0),
    }
}
