//! Medians and percentiles of timing samples, and the line each is printed as.

/// The value at fraction `p` of the sorted samples (nearest rank).
pub fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

/// Timing samples of one stage, in microseconds.
#[derive(Debug, Default, Clone)]
pub struct Samples {
    us: Vec<f64>,
}

/// What a stage's samples come to.
#[derive(Debug, Clone, Copy)]
pub struct Summary {
    pub n: usize,
    pub median_us: f64,
    pub p99_us: f64,
    pub mean_us: f64,
    pub max_us: f64,
}

impl Samples {
    pub fn push(&mut self, us: f64) {
        self.us.push(us);
    }

    pub fn len(&self) -> usize {
        self.us.len()
    }

    pub fn summary(&self) -> Summary {
        let mut sorted = self.us.clone();
        sorted.sort_by(f64::total_cmp);
        let n = sorted.len();
        Summary {
            n,
            median_us: percentile(&sorted, 0.5),
            p99_us: percentile(&sorted, 0.99),
            mean_us: if n == 0 { f64::NAN } else { sorted.iter().sum::<f64>() / n as f64 },
            max_us: sorted.last().copied().unwrap_or(f64::NAN),
        }
    }
}

/// One aligned line: `name n= median p99 mean max` in microseconds.
pub fn line(name: &str, s: &Summary) -> String {
    format!(
        "{name:<40} n={:<7} median {:>8.1} us   p99 {:>8.1} us   mean {:>8.1} us   max {:>8.1} us",
        s.n, s.median_us, s.p99_us, s.mean_us, s.max_us
    )
}
