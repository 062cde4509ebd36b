//! Running statistics of the per-step counts, streamed: a log-linear histogram (median to
//! within one bucket, [`RELATIVE_RESOLUTION`]) with the exact first, maximum and count, in
//! 1.2 KiB per series instead of a sample buffer.

/// Buckets per power of two: the median is known to within 1/`SUB_BUCKETS` of its value.
const SUB_BUCKETS: u32 = 32;
/// log2 of [`SUB_BUCKETS`].
const SUB_BITS: u32 = 5;
/// Powers of two covered above the exact range: counts up to 2^(SUB_BITS + OCTAVES).
const OCTAVES: u32 = 18;
/// Number of buckets: the exact range `0..SUB_BUCKETS` and `SUB_BUCKETS` per octave above it.
const BUCKETS: usize = ((OCTAVES + 1) * SUB_BUCKETS) as usize;
/// Relative width of a bucket, for the report.
pub const RELATIVE_RESOLUTION: &str = "1/32";

/// The running statistics of one series of counts.
pub struct Series {
    buckets: [u16; BUCKETS],
    count: u32,
    first: Option<u32>,
    max: u32,
    max_after_first: u32,
    over: u32,
}

/// Summary of one series.
#[derive(Clone, Copy)]
pub struct Summary {
    /// Median, as the upper edge of the bucket that holds it (exact below 32).
    pub median: u32,
    /// Maximum.
    pub max: u32,
    /// Maximum over all but the first sample (the first step runs the warm-start SQP).
    pub max_after_first: u32,
    /// The first sample.
    pub first: u32,
    /// Samples above the limit given to [`Series::add`].
    pub over: u32,
}

/// The bucket of `v`: exact below [`SUB_BUCKETS`], then `SUB_BUCKETS` per power of two (the
/// last bucket takes everything above the range).
const fn bucket(v: u32) -> usize {
    if v < SUB_BUCKETS {
        return v as usize;
    }
    let octave = (31 - v.leading_zeros()) - SUB_BITS + 1;
    if octave > OCTAVES {
        return BUCKETS - 1;
    }
    let sub = (v >> (octave - 1)) - SUB_BUCKETS;
    (octave * SUB_BUCKETS + sub) as usize
}

/// The largest value in bucket `i`.
const fn upper_edge(i: usize) -> u32 {
    let i = i as u32;
    if i < SUB_BUCKETS {
        return i;
    }
    let octave = i / SUB_BUCKETS;
    let sub = i % SUB_BUCKETS;
    ((SUB_BUCKETS + sub + 1) << (octave - 1)) - 1
}

impl Series {
    /// Empty.
    pub const fn new() -> Self {
        Self {
            buckets: [0; BUCKETS],
            count: 0,
            first: None,
            max: 0,
            max_after_first: 0,
            over: 0,
        }
    }

    /// Empties it, in place.
    pub fn clear(&mut self) {
        self.buckets.fill(0);
        self.count = 0;
        self.first = None;
        self.max = 0;
        self.max_after_first = 0;
        self.over = 0;
    }

    /// Adds a sample; counts it as over if it exceeds `limit`.
    pub fn add(&mut self, v: u32, limit: u32) {
        let b = &mut self.buckets[bucket(v)];
        *b = b.saturating_add(1);
        self.count += 1;
        self.max = self.max.max(v);
        match self.first {
            None => self.first = Some(v),
            Some(_) => self.max_after_first = self.max_after_first.max(v),
        }
        if v > limit {
            self.over += 1;
        }
    }

    /// The summary so far.
    pub fn summary(&self) -> Summary {
        let half = self.count.div_ceil(2);
        let mut seen = 0;
        let mut median = 0;
        for (i, n) in self.buckets.iter().enumerate() {
            seen += u32::from(*n);
            if seen >= half && self.count > 0 {
                median = upper_edge(i).min(self.max);
                break;
            }
        }
        Summary {
            median,
            max: self.max,
            max_after_first: self.max_after_first,
            first: self.first.unwrap_or(0),
            over: self.over,
        }
    }
}

/// Checks the bucket edges at compile time: every value lies at or below its bucket's upper
/// edge and above the previous bucket's.
const _: () = {
    let probes = [
        0u32,
        1,
        31,
        32,
        33,
        63,
        64,
        65,
        1000,
        36_571,
        299_285,
        2_274_282,
        (1 << 23) - 1,
    ];
    let mut i = 0;
    while i < probes.len() {
        let v = probes[i];
        let b = bucket(v);
        assert!(v <= upper_edge(b));
        assert!(b == 0 || v > upper_edge(b - 1));
        i += 1;
    }
    assert!(bucket(u32::MAX) == BUCKETS - 1);
};
