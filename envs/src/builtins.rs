//! The list of built-in tasks, above the task families and below the registry that holds
//! them.

use crate::task::TaskEntry;
use crate::{dapg, taskfile, twin};

/// The built-in tasks, in the order they are listed. The tool tasks are the shipped task
/// files (pan, brush, drill, iron), compiled as a user's file is.
pub(crate) fn builtins() -> Vec<TaskEntry> {
    let mut all = vec![
        dapg::door::entry(),
        dapg::hammer::entry(),
        dapg::pen::entry(),
        dapg::relocate::entry(),
    ];
    all.extend(taskfile::shipped());
    all.extend([
        twin::bottle::entry(),
        twin::pan::entry(),
        twin::pan::distractor_entry(),
        twin::sponge::entry(),
        twin::sponge::unseen_entry(),
    ]);
    all
}
