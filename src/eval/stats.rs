//! Summary statistics of an error array, with numpy's definitions (as evo prints them):
//! the median averages the two middle values of an even count, std is the population
//! standard deviation (`np.std`, ddof = 0), rmse is sqrt(mean of squares).

use serde::Serialize;

use super::EvalError;

/// The statistics evo reports, plus the number of errors. Field names are the JSON keys
/// of `sfgslam eval ape|rpe --json`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Stats {
    pub rmse: f64,
    pub mean: f64,
    pub median: f64,
    pub std: f64,
    pub min: f64,
    pub max: f64,
    pub sse: f64,
    pub n: usize,
}

impl Stats {
    /// Summarises `errors`; fails on an empty slice (nothing was compared).
    pub fn from_errors(errors: &[f64]) -> Result<Stats, EvalError> {
        if errors.is_empty() {
            return Err(EvalError::Empty);
        }
        let n = errors.len();
        let nf = n as f64;
        let sse: f64 = errors.iter().map(|e| e * e).sum();
        let mean = errors.iter().sum::<f64>() / nf;
        let var = errors.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / nf;
        let mut sorted = errors.to_vec();
        sorted.sort_by(f64::total_cmp);
        let median = if n % 2 == 1 {
            sorted[n / 2]
        } else {
            0.5 * (sorted[n / 2 - 1] + sorted[n / 2])
        };
        Ok(Stats {
            rmse: (sse / nf).sqrt(),
            mean,
            median,
            std: var.sqrt(),
            min: sorted[0],
            max: sorted[n - 1],
            sse,
            n,
        })
    }

    /// The same statistics with every value multiplied by `factor` (a unit change:
    /// sse scales with the square).
    pub fn scaled(&self, factor: f64) -> Stats {
        Stats {
            rmse: self.rmse * factor,
            mean: self.mean * factor,
            median: self.median * factor,
            std: self.std * factor,
            min: self.min * factor,
            max: self.max * factor,
            sse: self.sse * factor * factor,
            n: self.n,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numpy_definitions() {
        let s = Stats::from_errors(&[1.0, 2.0, 4.0, 3.0]).unwrap();
        assert_eq!(s.median, 2.5);
        assert_eq!(s.mean, 2.5);
        assert!((s.std - 1.25f64.sqrt()).abs() < 1e-15);
        assert_eq!(s.sse, 30.0);
        assert!((s.rmse - 7.5f64.sqrt()).abs() < 1e-15);
        assert_eq!((s.min, s.max, s.n), (1.0, 4.0, 4));
        assert_eq!(Stats::from_errors(&[5.0, 1.0, 3.0]).unwrap().median, 3.0);
        assert!(Stats::from_errors(&[]).is_err());
    }
}
