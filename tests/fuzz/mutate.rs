//! Seeded mutations of a file's bytes: what a careless user or a damaged disk makes of it.

use dexforge_envs::rng::Rng;

/// Values that readers most often let through or choke on, put in place of a number.
const NUMBERS: [&str; 18] = [
    "NaN",
    "nan",
    "inf",
    "-inf",
    "1e308",
    "-1e308",
    "1e19",
    "18446744073709551616",
    "-1",
    "0",
    "3.9",
    "1e-320",
    "99999999999",
    "-0",
    "2",
    "1e18",
    "1e300",
    "-0.01",
];

/// Format directives put in place of a quoted name (an MJCF `name` or `class`, a URDF link, a
/// JSON key): C's printf reads them as arguments that are not there.
const FORMATS: [&str; 5] = ["%n", "%s%s%s%s", "%lx.%lx.%lx", "%99999999d", "100%"];

/// The byte ranges inside double quotes (the values of attributes and JSON strings).
fn quoted(bytes: &[u8]) -> Vec<(usize, usize)> {
    let starts: Vec<usize> = bytes
        .iter()
        .enumerate()
        .filter(|(_, b)| **b == b'"')
        .map(|(i, _)| i)
        .collect();
    starts.chunks_exact(2).map(|q| (q[0] + 1, q[1])).collect()
}

/// No mutated file grows past this (a repeated slice stays a blow-up, not an out-of-memory).
const MAX_LEN: usize = 4 << 20;

fn below(rng: &mut Rng, n: usize) -> usize {
    if n == 0 {
        0
    } else {
        (rng.next_u64() % n as u64) as usize
    }
}

/// The byte ranges of the numbers written in `bytes` (runs of digits, '.', 'e', signs that
/// hold at least one digit).
fn numbers(bytes: &[u8]) -> Vec<(usize, usize)> {
    let part = |b: u8| b.is_ascii_digit() || matches!(b, b'.' | b'e' | b'E' | b'-' | b'+');
    let mut out = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        if part(bytes[i]) {
            let start = i;
            while i < bytes.len() && part(bytes[i]) {
                i += 1;
            }
            if bytes[start..i].iter().any(u8::is_ascii_digit) {
                out.push((start, i));
            }
        } else {
            i += 1;
        }
    }
    out
}

/// One to three mutations of `seed`, chosen by `rng`.
pub fn mutate(seed: &[u8], rng: &mut Rng) -> Vec<u8> {
    let mut b = seed.to_vec();
    for _ in 0..1 + below(rng, 3) {
        let n = b.len();
        match below(rng, 9) {
            // A number replaced by an awkward one (most of the silent acceptances).
            0..=2 => {
                let spans = numbers(&b);
                if let Some(&(s, e)) = spans.get(below(rng, spans.len())) {
                    let v = NUMBERS[below(rng, NUMBERS.len())];
                    b.splice(s..e, v.bytes());
                }
            }
            // A quoted name replaced by format directives.
            8 => {
                let spans = quoted(&b);
                if let Some(&(s, e)) = spans.get(below(rng, spans.len())) {
                    let f = FORMATS[below(rng, FORMATS.len())];
                    b.splice(s..e, f.bytes());
                }
            }
            3 => {
                if n > 0 {
                    let i = below(rng, n);
                    b[i] ^= 1 << below(rng, 8);
                }
            }
            4 => {
                let i = below(rng, n + 1);
                let len = below(rng, 64.min(n - i) + 1);
                b.drain(i..i + len);
            }
            5 => b.truncate(below(rng, n + 1)),
            // A slice repeated many times (nesting, counts and sizes far past the original).
            6 => {
                let i = below(rng, n + 1);
                let len = below(rng, 256.min(n - i) + 1);
                let copies = 1 + below(rng, 2000);
                let piece = b[i..i + len].to_vec();
                let room = MAX_LEN.saturating_sub(n) / piece.len().max(1);
                let at = i + len;
                let extra: Vec<u8> = piece
                    .iter()
                    .copied()
                    .cycle()
                    .take(piece.len() * copies.min(room))
                    .collect();
                b.splice(at..at, extra);
            }
            _ => {
                if n > 0 {
                    let i = below(rng, n);
                    b[i] = rng.next_u64() as u8;
                }
            }
        }
    }
    b
}
