//! Median and maximum of the per-step counts.

/// Summary of one series of counts.
#[derive(Clone, Copy)]
pub struct Summary {
    /// Median (the mean of the two middle values for an even count).
    pub median: u32,
    /// Maximum.
    pub max: u32,
    /// Maximum over all but the first sample (the first step runs the warm-start SQP).
    pub max_after_first: u32,
}

/// Summarises `values`, sorting them in place.
pub fn summarize(values: &mut [u32]) -> Summary {
    let max_after_first = values.iter().skip(1).copied().max().unwrap_or(0);
    values.sort_unstable();
    let n = values.len();
    let median = match n {
        0 => 0,
        _ if n % 2 == 1 => values[n / 2],
        _ => ((u64::from(values[n / 2 - 1]) + u64::from(values[n / 2])) / 2) as u32,
    };
    Summary {
        median,
        max: values.last().copied().unwrap_or(0),
        max_after_first,
    }
}
