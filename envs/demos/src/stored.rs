//! Stored episodes read back and replayed: the actions as applied, from the stored initial
//! state, with the action noise off, reproduce the stored outcome.

use std::path::Path;

use dexforge_datasets::{Column, Dataset};
use dexforge_envs::Env;
use dexforge_envs::replay::{Demo, ReplayResult, replay};

use crate::Error;
use crate::frames::{EpisodeMeta, episode_meta};

/// One episode of a dataset.
#[derive(Clone, Debug)]
pub struct StoredEpisode {
    /// Its index in the dataset.
    pub index: usize,
    /// The actions as applied, one per step.
    pub actions: Vec<Vec<f64>>,
    /// Its per-episode entry.
    pub meta: EpisodeMeta,
}

/// Reads episode `k` of the dataset at `path`, which must hold episodes of `task`.
pub fn read_episode(path: &Path, task: &str, k: usize) -> Result<StoredEpisode, Error> {
    let (d, meta, actions) = open(path, task)?;
    if k >= d.episodes() {
        return Err(Error::Invalid(format!(
            "{}: no episode {k}; it holds {} (0 to {})",
            path.display(),
            d.episodes(),
            d.episodes().saturating_sub(1)
        )));
    }
    episode(&d, path, &meta, &actions, k)
}

/// Reads every episode of the dataset at `path`, which must hold episodes of `task`.
pub fn read_episodes(path: &Path, task: &str) -> Result<Vec<StoredEpisode>, Error> {
    let (d, meta, actions) = open(path, task)?;
    (0..d.episodes())
        .map(|k| episode(&d, path, &meta, &actions, k))
        .collect()
}

/// The dataset, its per-episode entries and its actions (width, values), checked to hold
/// episodes of `task`.
fn open(
    path: &Path,
    task: &str,
) -> Result<(Dataset, Vec<Option<EpisodeMeta>>, (usize, Vec<f64>)), Error> {
    let d = Dataset::open_existing(path)?;
    let attrs = d.attrs()?;
    match attrs["task"].as_str() {
        Some(t) if t == task => {}
        t => {
            return Err(Error::Invalid(format!(
                "{}: holds episodes of task {}, not '{task}'",
                path.display(),
                t.map_or("(none recorded)".into(), |t| format!("'{t}'"))
            )));
        }
    }
    let meta = episode_meta(&d, path)?;
    let Column::F64 { tail, data } = d.read("action")? else {
        return Err(Error::Invalid(format!(
            "{}: data/action does not hold reals",
            path.display()
        )));
    };
    let width = tail.iter().product::<usize>().max(1);
    Ok((d, meta, (width, data)))
}

/// Episode `k` (which the dataset holds).
fn episode(
    d: &Dataset,
    path: &Path,
    meta: &[Option<EpisodeMeta>],
    (width, data): &(usize, Vec<f64>),
    k: usize,
) -> Result<StoredEpisode, Error> {
    let meta = meta.get(k).cloned().flatten().ok_or_else(|| {
        Error::Invalid(format!(
            "{}: episode {k} has no stored initial state (recorded before episodes kept one)",
            path.display()
        ))
    })?;
    let ends = d.episode_ends();
    let (a, b) = (
        if k == 0 { 0 } else { ends[k - 1] as usize },
        ends[k] as usize,
    );
    Ok(StoredEpisode {
        index: k,
        actions: data[a * width..b * width]
            .chunks(*width)
            .map(<[f64]>::to_vec)
            .collect(),
        meta,
    })
}

/// Replays a stored episode in `env` (noise off) from its initial state.
pub fn replay_episode(env: &mut Env, episode: &StoredEpisode) -> Result<ReplayResult, Error> {
    let demo = Demo {
        init_state: episode.meta.init_state.clone(),
        actions: episode.actions.clone(),
    };
    Ok(replay(env, &demo)?)
}
