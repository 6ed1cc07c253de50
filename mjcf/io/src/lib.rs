//! dexforge's file input and output, shared by every crate that reads or writes a user's files.
//!
//! - **Reads are bounded.** Each format has a [`Limit`] (an MJCF file [`MJCF`], a mesh
//!   [`MESH`], a task file [`TASK_FILE`], ...). [`read`] and [`read_to_string`] refuse a file
//!   past its limit before holding it: a regular file by its size, anything else (a pipe, a
//!   `/proc` file) by reading at most the limit and one byte more through [`std::io::Read::take`].
//!   A character or block device (a link to `/dev/zero` or `/dev/urandom`) is no file of any
//!   format and is refused before a byte is read. The error says which limit was hit; the
//!   caller names the file.
//! - **Writes are whole or absent.** An [`Output`] stages every file as a temporary file in its
//!   final folder (written, flushed and synced, so a full disk is seen as an error there), and
//!   [`Output::commit`] renames them into place only once all are written. Dropped before
//!   that, or on any error, it removes its temporary files and every folder it created, so a
//!   failed command leaves what was there before and nothing else. [`write`] is the one-file
//!   case.

mod limit;
mod output;

pub use limit::{
    CHECKPOINT, CHUNK, DEMO, EVAL_SPEC, KEYPOINTS, Limit, MESH, METADATA, MJCF, RETARGET_CONFIG,
    TASK_FILE, URDF, open, read, read_from, read_to_string, reader,
};
pub use output::{Output, WriteError, write};

#[cfg(test)]
mod tests;
