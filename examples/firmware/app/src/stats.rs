//! Running statistics of the per-step counts, streamed: a log-linear histogram (median to
//! within one bucket, [`RELATIVE_RESOLUTION`]) with the exact first, maximum and count, in
//! 0.7 KiB per series instead of a sample buffer; and [`Exact`], a few samples kept as they are.

/// Buckets per power of two: the median is known to within 1/`SUB_BUCKETS` of its value.
const SUB_BUCKETS: u32 = 32;
/// log2 of [`SUB_BUCKETS`].
const SUB_BITS: u32 = 5;
/// Counts below 2^`LOW_BITS` share the first bucket (no phase measured takes fewer than 4 096
/// instructions or cycles: the smallest, the held feedback, takes about 20 000).
const LOW_BITS: u32 = 12;
/// Counts from 2^`TOP_BITS` on share the last bucket (8.4 million: 50 ms at 168 MHz).
const TOP_BITS: u32 = 23;
/// Number of buckets: one below the range, `SUB_BUCKETS` per power of two in it, one above.
const BUCKETS: usize = ((TOP_BITS - LOW_BITS) * SUB_BUCKETS + 2) as usize;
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
    /// Maximum over all but the first sample (the first step runs the warm start).
    pub max_after_first: u32,
    /// The first sample.
    pub first: u32,
    /// Samples above the limit given to [`Series::add`].
    pub over: u32,
}

/// The bucket of `v`: the first below 2^[`LOW_BITS`], then `SUB_BUCKETS` per power of two,
/// the last from 2^[`TOP_BITS`] on.
const fn bucket(v: u32) -> usize {
    if v < 1 << LOW_BITS {
        return 0;
    }
    let e = 31 - v.leading_zeros();
    if e >= TOP_BITS {
        return BUCKETS - 1;
    }
    let sub = (v >> (e - SUB_BITS)) - SUB_BUCKETS;
    (1 + (e - LOW_BITS) * SUB_BUCKETS + sub) as usize
}

/// The largest value in bucket `i`.
const fn upper_edge(i: usize) -> u32 {
    if i == 0 {
        return (1 << LOW_BITS) - 1;
    }
    if i >= BUCKETS - 1 {
        return u32::MAX;
    }
    let j = i as u32 - 1;
    let e = LOW_BITS + j / SUB_BUCKETS;
    let sub = j % SUB_BUCKETS;
    ((SUB_BUCKETS + sub + 1) << (e - SUB_BITS)) - 1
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

/// Up to `K` samples kept exactly (the first calls after the jumps: one per jump).
pub struct Exact<const K: usize> {
    samples: [u32; K],
    len: usize,
    over: u32,
}

impl<const K: usize> Exact<K> {
    /// Empty.
    pub const fn new() -> Self {
        Self {
            samples: [0; K],
            len: 0,
            over: 0,
        }
    }

    /// Empties it, in place.
    pub fn clear(&mut self) {
        self.len = 0;
        self.over = 0;
    }

    /// Adds a sample (beyond `K`, only its count over `limit`); counts it as over if it
    /// exceeds `limit`.
    pub fn add(&mut self, v: u32, limit: u32) {
        if self.len < K {
            self.samples[self.len] = v;
            self.len += 1;
        }
        if v > limit {
            self.over += 1;
        }
    }

    /// The summary so far: the exact (upper) median and maximum of the samples kept.
    pub fn summary(&self) -> Summary {
        let kept = &self.samples[..self.len];
        let max_after_first = kept.iter().skip(1).copied().max().unwrap_or(0);
        let mut sorted = self.samples;
        let sorted = &mut sorted[..self.len];
        sorted.sort_unstable();
        Summary {
            median: sorted.get(sorted.len() / 2).copied().unwrap_or(0),
            max: sorted.last().copied().unwrap_or(0),
            max_after_first,
            first: kept.first().copied().unwrap_or(0),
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
        4095,
        4096,
        4097,
        8191,
        8192,
        36_571,
        299_285,
        2_274_282,
        (1 << 23) - 1,
        1 << 23,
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
