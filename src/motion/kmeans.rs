//! 2-means on the normalised flow residual (the paper's eq. 4), instead of a fixed
//! motion threshold `m_th`.
//!
//! In one dimension the 2-means optimum is a single split point, and minimising the
//! within-cluster sum of squares is the same as maximising the between-cluster variance
//! (Otsu's criterion). So we find the exact global optimum on a fine histogram rather
//! than iterating Lloyd's algorithm from an initialisation that could land in a poor
//! local optimum.

/// Histogram resolution over the normalised residual in [0, 1].
pub const HISTOGRAM_BINS: usize = 1024;

/// The two cluster centres and the split between them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwoMeans {
    pub static_centre: f32,
    pub moving_centre: f32,
    /// Values above this belong to the moving cluster (midpoint of the centres).
    pub threshold: f32,
}

/// Exact 2-means of values in [0, 1] (others are clamped); `None` with fewer than two
/// distinct values.
pub fn two_means(values: impl Iterator<Item = f32>) -> Option<TwoMeans> {
    let mut hist = [0u64; HISTOGRAM_BINS];
    let mut sum = [0f64; HISTOGRAM_BINS];
    let mut n = 0u64;
    for v in values {
        let v = v.clamp(0.0, 1.0);
        let b = ((v * HISTOGRAM_BINS as f32) as usize).min(HISTOGRAM_BINS - 1);
        hist[b] += 1;
        sum[b] += f64::from(v);
        n += 1;
    }
    if n < 2 {
        return None;
    }
    let total: f64 = sum.iter().sum();
    let (mut n_low, mut s_low) = (0u64, 0f64);
    let mut best: Option<(f64, usize, f64, f64)> = None;
    for b in 0..HISTOGRAM_BINS - 1 {
        n_low += hist[b];
        s_low += sum[b];
        let n_high = n - n_low;
        if n_low == 0 || n_high == 0 {
            continue;
        }
        let m_low = s_low / n_low as f64;
        let m_high = (total - s_low) / n_high as f64;
        // Between-class variance (times n^2); maximal at the 2-means optimum.
        let between = n_low as f64 * n_high as f64 * (m_high - m_low).powi(2);
        if best.is_none_or(|(bv, ..)| between > bv) {
            best = Some((between, b, m_low, m_high));
        }
    }
    let (_, _, m_low, m_high) = best?;
    Some(TwoMeans {
        static_centre: m_low as f32,
        moving_centre: m_high as f32,
        threshold: ((m_low + m_high) / 2.0) as f32,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn separates_two_clusters_at_their_gap() {
        let low = (0..900).map(|i| 0.02 + 0.05 * (i % 10) as f32 / 10.0);
        let high = (0..100).map(|i| 0.7 + 0.2 * (i % 10) as f32 / 10.0);
        let km = two_means(low.chain(high)).unwrap();
        assert!(km.threshold > 0.07 && km.threshold < 0.7, "{km:?}");
        assert!((km.static_centre - 0.0425).abs() < 0.01, "{km:?}");
        assert!((km.moving_centre - 0.79).abs() < 0.01, "{km:?}");
    }

    #[test]
    fn matches_brute_force_sse_minimum() {
        // Pseudo-random values: the split found must minimise the within-cluster SSE.
        let mut x = 12345u32;
        let vals: Vec<f32> = (0..500)
            .map(|_| {
                x = x.wrapping_mul(1_103_515_245).wrapping_add(12345);
                ((x >> 8) % 1000) as f32 / 1000.0
            })
            .collect();
        let km = two_means(vals.iter().copied()).unwrap();
        let sse = |t: f32| {
            let (a, b): (Vec<f32>, Vec<f32>) = vals.iter().partition(|&&v| v <= t);
            let m = |c: &[f32]| c.iter().sum::<f32>() / c.len().max(1) as f32;
            let (ma, mb) = (m(&a), m(&b));
            a.iter().map(|v| (v - ma).powi(2)).sum::<f32>()
                + b.iter().map(|v| (v - mb).powi(2)).sum::<f32>()
        };
        let best = (1..1000)
            .map(|i| sse(i as f32 / 1000.0))
            .fold(f32::MAX, f32::min);
        assert!(
            sse(km.threshold) <= best * 1.01,
            "{} vs {best}",
            sse(km.threshold)
        );
    }

    #[test]
    fn needs_two_values() {
        assert!(two_means([0.5f32].into_iter()).is_none());
        assert!(two_means([0.5f32, 0.5].into_iter()).is_none());
    }
}
