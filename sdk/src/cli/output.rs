//! Lines to standard output and error (the `say!` and `note!` macros write through it).

/// Writes formatted text and a newline.
pub fn write_line(out: &mut impl std::io::Write, args: std::fmt::Arguments) -> std::io::Result<()> {
    out.write_fmt(args)?;
    out.write_all(b"\n")
}
