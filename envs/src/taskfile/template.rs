//! The commented starting file `dexforge task new` writes.

/// The starting file of a task named `name`: a cup to put on a saucer-sized target, every
/// section present and commented.
pub fn starting_file(name: &str) -> String {
    TEMPLATE.replace("{name}", name)
}

const TEMPLATE: &str = include_str!("../../tasks/template.toml");
