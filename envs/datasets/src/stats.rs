//! Feature statistics as LeRobot keeps them: per component `min`, `max`, `mean`, `std`
//! (population), `count` (frames) and the quantiles `q01` .. `q99`, per episode and for the
//! whole dataset, the dataset's aggregated from the episodes' the way LeRobot aggregates them
//! (count-weighted means, variances pooled about the overall mean, count-weighted quantiles),
//! so that the statistics LeRobot recomputes after deleting episodes agree with ours.
//!
//! Images: per channel over every pixel, scaled to [0, 1]. Quantiles are exact (numpy's
//! linear interpolation between order statistics; LeRobot estimates them from histograms).

/// The quantiles kept, with their names.
pub const QUANTILES: [(f64, &str); 5] = [
    (0.01, "q01"),
    (0.10, "q10"),
    (0.50, "q50"),
    (0.90, "q90"),
    (0.99, "q99"),
];

/// Names of the statistics, in the order they are written.
pub const NAMES: [&str; 10] = [
    "min", "max", "mean", "std", "count", "q01", "q10", "q50", "q90", "q99",
];

/// Statistics of one feature.
#[derive(Clone, Debug, PartialEq)]
pub struct Stats {
    /// Per component minimum.
    pub min: Vec<f64>,
    /// Per component maximum.
    pub max: Vec<f64>,
    /// Per component mean.
    pub mean: Vec<f64>,
    /// Per component population standard deviation.
    pub std: Vec<f64>,
    /// Frames counted.
    pub count: usize,
    /// Per [`QUANTILES`] entry, per component.
    pub quantiles: Vec<Vec<f64>>,
}

/// numpy's default (linear) quantile of `n` sorted values given by `at(i)`.
fn quantile(n: usize, q: f64, at: impl Fn(usize) -> f64) -> f64 {
    let pos = q * (n - 1) as f64;
    let lo = pos.floor() as usize;
    let hi = (lo + 1).min(n - 1);
    at(lo) + (pos - lo as f64) * (at(hi) - at(lo))
}

impl Stats {
    /// Of `frames` rows of `dim` values each, row-major.
    pub fn of_rows(data: &[f64], dim: usize) -> Stats {
        let n = data.len() / dim.max(1);
        let mut s = Stats::empty(dim, n);
        for d in 0..dim {
            let mut v: Vec<f64> = data.iter().skip(d).step_by(dim).copied().collect();
            v.sort_by(f64::total_cmp);
            s.fill(d, &v, |i| v[i]);
        }
        s
    }

    /// Per channel of `frames` RGB frames (bytes, `... x 3`), scaled to [0, 1].
    pub fn of_frames(data: &[u8], frames: usize) -> Stats {
        let mut s = Stats::empty(3, frames);
        for c in 0..3 {
            let mut hist = [0usize; 256];
            for &x in data.iter().skip(c).step_by(3) {
                hist[x as usize] += 1;
            }
            // The i-th smallest value is the first byte whose cumulative count passes i.
            let mut cum = [0usize; 256];
            let mut total = 0;
            for (b, &h) in hist.iter().enumerate() {
                total += h;
                cum[b] = total;
            }
            let at = |i: usize| cum.partition_point(|&k| k <= i) as f64 / 255.0;
            s.fill_hist(c, total, &hist, at);
        }
        s
    }

    fn empty(dim: usize, count: usize) -> Stats {
        Stats {
            min: vec![0.0; dim],
            max: vec![0.0; dim],
            mean: vec![0.0; dim],
            std: vec![0.0; dim],
            count,
            quantiles: vec![vec![0.0; dim]; QUANTILES.len()],
        }
    }

    /// Component `d` from its sorted values.
    fn fill(&mut self, d: usize, sorted: &[f64], at: impl Fn(usize) -> f64) {
        let n = sorted.len();
        if n == 0 {
            return;
        }
        let mean = sorted.iter().sum::<f64>() / n as f64;
        let var = sorted.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        self.min[d] = sorted[0];
        self.max[d] = sorted[n - 1];
        self.mean[d] = mean;
        self.std[d] = var.sqrt();
        for (k, (q, _)) in QUANTILES.iter().enumerate() {
            self.quantiles[k][d] = quantile(n, *q, &at);
        }
    }

    /// Component `c` from its byte histogram; `at(i)` is the i-th smallest value, scaled.
    fn fill_hist(&mut self, c: usize, n: usize, hist: &[usize; 256], at: impl Fn(usize) -> f64) {
        if n == 0 {
            return;
        }
        let scaled = |b: usize| b as f64 / 255.0;
        let mean = hist
            .iter()
            .enumerate()
            .map(|(b, &h)| scaled(b) * h as f64)
            .sum::<f64>()
            / n as f64;
        let var = hist
            .iter()
            .enumerate()
            .map(|(b, &h)| (scaled(b) - mean).powi(2) * h as f64)
            .sum::<f64>()
            / n as f64;
        self.min[c] = at(0);
        self.max[c] = at(n - 1);
        self.mean[c] = mean;
        self.std[c] = var.sqrt();
        for (k, (q, _)) in QUANTILES.iter().enumerate() {
            self.quantiles[k][c] = quantile(n, *q, &at);
        }
    }

    /// The dataset's statistics from its episodes', as LeRobot's `aggregate_stats` combines
    /// them.
    pub fn aggregate(all: &[Stats]) -> Stats {
        let dim = all.first().map(|s| s.mean.len()).unwrap_or(0);
        let total: usize = all.iter().map(|s| s.count).sum();
        let mut out = Stats::empty(dim, total);
        let w = |s: &Stats| s.count as f64 / total.max(1) as f64;
        for d in 0..dim {
            out.min[d] = all.iter().map(|s| s.min[d]).fold(f64::INFINITY, f64::min);
            out.max[d] = all
                .iter()
                .map(|s| s.max[d])
                .fold(f64::NEG_INFINITY, f64::max);
            let mean: f64 = all.iter().map(|s| s.mean[d] * w(s)).sum();
            let var: f64 = all
                .iter()
                .map(|s| (s.std[d].powi(2) + (s.mean[d] - mean).powi(2)) * w(s))
                .sum();
            out.mean[d] = mean;
            out.std[d] = var.sqrt();
            for k in 0..QUANTILES.len() {
                out.quantiles[k][d] = all.iter().map(|s| s.quantiles[k][d] * w(s)).sum();
            }
        }
        out
    }

    /// The statistic named `name` (one of [`NAMES`]) per component; `count` as one value.
    pub fn get(&self, name: &str) -> Vec<f64> {
        match name {
            "min" => self.min.clone(),
            "max" => self.max.clone(),
            "mean" => self.mean.clone(),
            "std" => self.std.clone(),
            "count" => vec![self.count as f64],
            q => {
                let k = QUANTILES
                    .iter()
                    .position(|(_, n)| *n == q)
                    .expect("a known statistic");
                self.quantiles[k].clone()
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_and_rows_give_the_same_statistics_and_aggregation_is_exact() {
        // Two "episodes" of 2-pixel RGB frames.
        let a: Vec<u8> = vec![0, 10, 255, 3, 3, 3, 200, 100, 50, 7, 8, 9];
        let b: Vec<u8> = vec![1, 2, 3, 250, 251, 252];
        let rows = |px: &[u8]| px.iter().map(|&x| x as f64 / 255.0).collect::<Vec<f64>>();
        for px in [&a, &b] {
            let f = Stats::of_frames(px, px.len() / 6);
            let r = Stats::of_rows(&rows(px), 3);
            for name in NAMES.iter().filter(|n| **n != "count") {
                let (x, y) = (f.get(name), r.get(name));
                assert!(
                    x.iter().zip(&y).all(|(x, y)| (x - y).abs() < 1e-12),
                    "{name}"
                );
            }
        }
        // Pooled mean and std equal those of all values at once.
        let agg = Stats::aggregate(&[Stats::of_frames(&a, 2), Stats::of_frames(&b, 1)]);
        let all = Stats::of_rows(&rows(&[a.clone(), b.clone()].concat()), 3);
        assert_eq!(agg.count, 3);
        for (name, x, y) in [
            ("mean", &agg.mean, &all.mean),
            ("std", &agg.std, &all.std),
            ("min", &agg.min, &all.min),
        ] {
            assert!(
                x.iter().zip(y).all(|(x, y)| (x - y).abs() < 1e-12),
                "{name}"
            );
        }
        // numpy's linear quantile: of 0, 1, 2, 3 the 0.9 quantile is 2.7.
        let q = Stats::of_rows(&[3.0, 0.0, 2.0, 1.0], 1);
        assert!((q.get("q90")[0] - 2.7).abs() < 1e-12 && q.get("q50")[0] == 1.5);
    }
}
