//! The deterministic writer: the same tree always gives the same bytes. Attributes keep
//! their order, reals are printed shortest-round-trip, and every element starts a new line,
//! so a line number in MuJoCo's messages identifies the element.

use crate::element::Element;
use crate::error::Location;
use std::fmt::Write;

/// Written XML plus, per output line, the element that starts on it.
pub(crate) struct Written {
    pub xml: String,
    pub lines: Vec<Option<Location>>,
}

impl Written {
    /// The element written on 1-based `line`.
    pub fn element_at(&self, line: usize) -> Option<&Location> {
        self.lines.get(line.checked_sub(1)?)?.as_ref()
    }
}

/// Writes `root` and its subtree as an MJCF document.
pub(crate) fn write(root: &Element) -> Written {
    let mut w = Written {
        xml: String::new(),
        lines: Vec::new(),
    };
    write_element(root, 0, &mut w);
    w
}

fn write_element(e: &Element, depth: usize, w: &mut Written) {
    for _ in 0..depth {
        w.xml.push_str("  ");
    }
    w.lines.push(Some(e.location()));
    w.xml.push('<');
    w.xml.push_str(e.kind().tag());
    for (name, value) in e.attrs() {
        w.xml.push(' ');
        w.xml.push_str(name);
        w.xml.push_str("=\"");
        escape_into(&value.to_string(), &mut w.xml);
        w.xml.push('"');
    }
    if e.children().is_empty() {
        w.xml.push_str("/>\n");
        return;
    }
    w.xml.push_str(">\n");
    for c in e.children() {
        write_element(c, depth + 1, w);
    }
    for _ in 0..depth {
        w.xml.push_str("  ");
    }
    w.lines.push(None);
    let _ = writeln!(w.xml, "</{}>", e.kind().tag());
}

fn escape_into(s: &str, out: &mut String) {
    for ch in s.chars() {
        match ch {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\n' => out.push_str("&#10;"),
            c => out.push(c),
        }
    }
}
