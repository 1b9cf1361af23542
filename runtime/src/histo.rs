//! Nanosecond latency histograms (HdrHistogram, 3 significant digits) and
//! their percentile tables.

use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};

/// A histogram of nanosecond values that never refuses a value (it grows).
#[derive(Debug, Clone)]
pub struct NsHistogram {
    h: Histogram<u64>,
    /// A run of equal values not yet in `h`: `(value, count)`. Lockstep
    /// records the same hold, delay, age and period for every command, in
    /// the plant loop and in the observer; one `record_n` per run costs
    /// a fraction of HdrHistogram's record per value.
    run: (u64, u64),
}

/// The values a histogram holds without growing: 1000 s. A histogram that
/// grows allocates, and under `mlockall` the kernel then faults in and
/// locks the new pages inside the loop: measured here, the auto-resized
/// histograms' first records in a realtime run (`brk` at steps 80-800)
/// stalled the plant and the controller by up to 0.5 ms right after step
/// 0. About 250 KiB each, allocated once.
pub const PREALLOCATED_NS: u64 = 1_000_000_000_000;

impl Default for NsHistogram {
    fn default() -> Self {
        Self::new()
    }
}

impl NsHistogram {
    /// An empty histogram, 3 significant digits, its counts allocated up to
    /// [`PREALLOCATED_NS`] (auto-resized above).
    pub fn new() -> Self {
        let mut h = Histogram::new_with_bounds(1, PREALLOCATED_NS, 3)
            .expect("1 ns .. PREALLOCATED_NS at 3 digits are valid bounds");
        h.auto(true);
        NsHistogram { h, run: (0, 0) }
    }

    /// Record one value (0 is recorded as 0).
    #[inline]
    pub fn record(&mut self, ns: u64) {
        // Auto-resizing histograms accept every u64 below 2^63; clamp above.
        let ns = ns.min(i64::MAX as u64);
        if self.run.1 > 0 && self.run.0 == ns {
            self.run.1 += 1;
        } else {
            self.settle();
            self.run = (ns, 1);
        }
    }

    /// Put the pending run of equal values into the histogram.
    pub fn settle(&mut self) {
        if self.run.1 > 0 {
            let _ = self.h.record_n(self.run.0, self.run.1);
            self.run.1 = 0;
        }
    }

    /// Forget every value, keeping the allocation.
    pub fn reset(&mut self) {
        self.h.reset();
        self.run.1 = 0;
    }

    /// HdrHistogram's V2 encoding (uncompressed: cheap to make).
    pub fn encode(&self) -> Vec<u8> {
        let mut out = Vec::new();
        use hdrhistogram::serialization::Serializer;
        let _ =
            hdrhistogram::serialization::V2Serializer::new().serialize(&*self.inner(), &mut out);
        out
    }

    /// A histogram from its [`NsHistogram::encode`]d bytes.
    pub fn decode(bytes: &[u8]) -> Option<NsHistogram> {
        let h = decode_bounded(bytes).ok()?;
        let mut n = NsHistogram::new();
        n.h.add(&h).ok()?;
        Some(n)
    }

    /// The underlying histogram, every value in it (a copy while a run of
    /// equal values is pending: [`NsHistogram::settle`] first avoids it).
    pub fn inner(&self) -> std::borrow::Cow<'_, Histogram<u64>> {
        if self.run.1 == 0 {
            std::borrow::Cow::Borrowed(&self.h)
        } else {
            let mut h = self.h.clone();
            let _ = h.record_n(self.run.0, self.run.1);
            std::borrow::Cow::Owned(h)
        }
    }

    /// Number of values.
    pub fn len(&self) -> u64 {
        self.h.len() + self.run.1
    }

    /// Whether nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Counts in bins of `width_ns` from `lo_ns` up to `hi_ns`; values
    /// above `hi_ns` are summed into the last bin's overflow count.
    pub fn bins(&self, lo_ns: u64, hi_ns: u64, width_ns: u64) -> (Vec<(u64, u64, u64)>, u64) {
        let width = width_ns.max(1);
        let n = ((hi_ns.saturating_sub(lo_ns)) / width + 1) as usize;
        let mut bins: Vec<(u64, u64, u64)> = (0..n)
            .map(|i| (lo_ns + i as u64 * width, lo_ns + (i as u64 + 1) * width, 0))
            .collect();
        let mut over = 0;
        for v in self.inner().iter_recorded() {
            let x = v.value_iterated_to();
            let c = v.count_at_value();
            if x < lo_ns {
                bins[0].2 += c;
            } else if x >= lo_ns + n as u64 * width {
                over += c;
            } else {
                bins[((x - lo_ns) / width) as usize].2 += c;
            }
        }
        (bins, over)
    }

    /// `(percentile, value)` pairs for a percentile plot.
    pub fn percentile_curve(&self) -> Vec<(f64, u64)> {
        if self.is_empty() {
            return Vec::new();
        }
        self.inner()
            .iter_quantiles(4)
            .map(|v| (v.quantile_iterated_to(), v.value_iterated_to()))
            .collect()
    }

    /// Add all of `other`.
    pub fn add(&mut self, other: &NsHistogram) {
        let _ = self.h.add(&other.h);
        if other.run.1 > 0 {
            let _ = self.h.record_n(other.run.0, other.run.1);
        }
    }

    /// The percentile table.
    pub fn percentiles(&self) -> Percentiles {
        let h = &*self.inner();
        let q = |p: f64| {
            if h.is_empty() {
                0
            } else {
                h.value_at_quantile(p)
            }
        };
        Percentiles {
            count: h.len(),
            min: if h.is_empty() { 0 } else { h.min() },
            p50: q(0.5),
            p90: q(0.9),
            p99: q(0.99),
            p999: q(0.999),
            p9999: q(0.9999),
            max: if h.is_empty() { 0 } else { h.max() },
            mean: if h.is_empty() { 0.0 } else { h.mean() },
        }
    }
}

/// Percentiles of a nanosecond histogram (values at HdrHistogram's
/// 3-significant-digit resolution).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Percentiles {
    /// Number of values.
    pub count: u64,
    /// Smallest.
    pub min: u64,
    /// Median.
    pub p50: u64,
    /// 90th percentile.
    pub p90: u64,
    /// 99th percentile.
    pub p99: u64,
    /// 99.9th percentile.
    pub p999: u64,
    /// 99.99th percentile.
    pub p9999: u64,
    /// Largest.
    pub max: u64,
    /// Mean.
    pub mean: f64,
}

/// Write histograms to `path` in HdrHistogram's interval-log format
/// (`.hlog`, V2 + deflate encoding, readable by HdrHistogram's
/// `HistogramLogProcessor` and HdrHistogram_py). Each `(tag, histogram)`
/// becomes one interval covering `[0, duration)` of the run.
pub fn write_interval_log(
    path: &std::path::Path,
    start: std::time::SystemTime,
    duration: std::time::Duration,
    histograms: &[(&str, &NsHistogram)],
) -> std::io::Result<()> {
    let whole: Vec<Interval<'_>> = histograms
        .iter()
        .map(|(tag, h)| Interval {
            tag,
            start: std::time::Duration::ZERO,
            length: duration,
            histogram: h,
        })
        .collect();
    write_intervals(path, start, &whole)
}

/// One interval of an interval log: a tagged histogram of what was
/// recorded in `[start, start + length)` of the run.
#[derive(Debug, Clone, Copy)]
pub struct Interval<'a> {
    /// Its tag (an identifier: no ',' or whitespace).
    pub tag: &'a str,
    /// Its start, from the log's start time.
    pub start: std::time::Duration,
    /// Its length.
    pub length: std::time::Duration,
    /// What was recorded in it.
    pub histogram: &'a NsHistogram,
}

/// The unit convention of tauguard's logs: values are nanoseconds, and
/// `Interval_Max` is given in milliseconds (the maximum divided by 1e6), as
/// HdrHistogram's own `HistogramLogWriter` writes nanosecond latencies.
pub const MAX_VALUE_DIVISOR: f64 = 1e6;

/// Write `intervals` to `path` in HdrHistogram's interval-log format (V2 +
/// deflate), in the order given, atomically.
pub fn write_intervals(
    path: &std::path::Path,
    start: std::time::SystemTime,
    intervals: &[Interval<'_>],
) -> std::io::Result<()> {
    use hdrhistogram::serialization::interval_log::{IntervalLogWriterBuilder, Tag};
    use hdrhistogram::serialization::V2DeflateSerializer;
    let mut out = Vec::new();
    let mut ser = V2DeflateSerializer::new();
    {
        let mut w = IntervalLogWriterBuilder::new()
            .add_comment("[Logged with tauguard]")
            .add_comment("[Histogram log format version 1.3]")
            .add_comment("[values in nanoseconds; Interval_Max in milliseconds (max / 1e6)]")
            .with_start_time(start)
            .with_base_time(start)
            .with_max_value_divisor(MAX_VALUE_DIVISOR)
            .begin_log_with(&mut out, &mut ser)
            .map_err(std::io::Error::other)?;
        for i in intervals {
            // Tags may not hold ',' or whitespace; ours are identifiers.
            let tag = Tag::new(i.tag)
                .ok_or_else(|| std::io::Error::other(format!("bad tag {:?}", i.tag)))?;
            w.write_histogram(&i.histogram.inner(), i.start, i.length, Some(tag))
                .map_err(|e| std::io::Error::other(format!("encoding {}: {e:?}", i.tag)))?;
        }
    }
    crate::files::write_atomic(path, &out)
}

/// HdrHistogram's V2 cookies (uncompressed, and deflated) and the size of
/// the V2 header (`hdrhistogram::serialization`'s private constants).
const V2_COOKIE: u32 = 0x1c84_9313;
const V2_COMPRESSED_COOKIE: u32 = 0x1c84_9314;
const V2_HEADER_SIZE: usize = 40;

/// The most bytes one histogram of a run's log inflates to. A run records
/// nanoseconds below 2^63 at 3 significant digits: about 54 x 1024 counts,
/// each a varint of at most 9 bytes, under 0.5 MiB; twice that is what any
/// histogram tauguard wrote can take.
pub const MAX_HISTOGRAM_BYTES: usize = 1 << 20;

/// The most significant digits of a histogram in a run's log (tauguard
/// writes 3): each digit more multiplies the counts the decoder allocates
/// by ten.
const MAX_DIGITS: u32 = 3;

fn be_u32(b: &[u8], at: usize) -> Option<u32> {
    Some(u32::from_be_bytes(b.get(at..at + 4)?.try_into().ok()?))
}

fn be_u64(b: &[u8], at: usize) -> Option<u64> {
    Some(u64::from_be_bytes(b.get(at..at + 8)?.try_into().ok()?))
}

/// Decode one V2 (or V2 + deflate) histogram, bounded by what a run could
/// have written: every length its header declares is checked against the
/// bytes actually there before anything is allocated. hdrhistogram's own
/// decoder allocates the declared payload first: a 341-byte log declaring
/// a 0xFFFFFFFF-byte payload zeroed 4 GiB (and aborted under `ulimit -v`).
pub fn decode_bounded(bytes: &[u8]) -> Result<Histogram<u64>, String> {
    use std::io::Read;
    let inflated;
    let plain: &[u8] = match be_u32(bytes, 0) {
        Some(V2_COOKIE) => bytes,
        Some(V2_COMPRESSED_COOKIE) => {
            let len = be_u32(bytes, 4).ok_or("a compressed histogram cut in its header")? as usize;
            let body = bytes.get(8..).unwrap_or_default();
            if len > body.len() {
                return Err(format!(
                    "a compressed histogram declares {len} bytes and holds {}",
                    body.len()
                ));
            }
            let mut out = Vec::new();
            flate2::read::ZlibDecoder::new(&body[..len])
                .take(MAX_HISTOGRAM_BYTES as u64 + 1)
                .read_to_end(&mut out)
                .map_err(|e| format!("a compressed histogram does not inflate: {e}"))?;
            if out.len() > MAX_HISTOGRAM_BYTES {
                return Err(format!(
                    "a compressed histogram inflates past {MAX_HISTOGRAM_BYTES} bytes, more than any run writes"
                ));
            }
            inflated = out;
            &inflated
        }
        _ => return Err("not an HdrHistogram V2 histogram (unknown cookie)".into()),
    };
    if be_u32(plain, 0) != Some(V2_COOKIE) || plain.len() < V2_HEADER_SIZE {
        return Err("not an HdrHistogram V2 histogram (cut or unknown header)".into());
    }
    let payload = be_u32(plain, 4).unwrap_or(u32::MAX) as usize;
    let held = plain.len() - V2_HEADER_SIZE;
    if payload > held {
        return Err(format!(
            "a histogram declares a payload of {payload} bytes and holds {held}"
        ));
    }
    let digits = be_u32(plain, 12).unwrap_or(u32::MAX);
    let high = be_u64(plain, 24).unwrap_or(u64::MAX);
    if !(1..=MAX_DIGITS).contains(&digits) || high > i64::MAX as u64 {
        return Err(format!(
            "a histogram of {digits} significant digits up to {high}: a run writes at most {MAX_DIGITS} digits below 2^63"
        ));
    }
    hdrhistogram::serialization::Deserializer::new()
        .deserialize(&mut &plain[..])
        .map_err(|e| format!("{e:?}"))
}

/// Read every tagged histogram of an interval log written by
/// [`write_interval_log`] (intervals of the same tag are merged).
pub fn read_interval_log(path: &std::path::Path) -> std::io::Result<Vec<(String, NsHistogram)>> {
    use base64::Engine as _;
    use hdrhistogram::serialization::interval_log::{IntervalLogIterator, LogEntry};
    let bytes = std::fs::read(path)
        .map_err(|e| std::io::Error::new(e.kind(), format!("reading {}: {e}", path.display())))?;
    let mut out: Vec<(String, NsHistogram)> = Vec::new();
    let bad = |what: String| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("{}: {what}", path.display()),
        )
    };
    for e in IntervalLogIterator::new(&bytes) {
        let e = e.map_err(|e| bad(format!("not an interval log: {e:?}")))?;
        if let LogEntry::Interval(ilh) = e {
            let raw = base64::engine::general_purpose::STANDARD
                .decode(ilh.encoded_histogram())
                .map_err(|e| bad(e.to_string()))?;
            let h = decode_bounded(&raw).map_err(bad)?;
            let tag = ilh.tag().map_or(String::new(), |t| t.as_str().to_string());
            let slot = match out.iter().position(|(t, _)| *t == tag) {
                Some(i) => i,
                None => {
                    out.push((tag, NsHistogram::new()));
                    out.len() - 1
                }
            };
            let _ = out[slot].1.h.add(&h);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_of_known_values() {
        let mut h = NsHistogram::new();
        for v in 1..=1000u64 {
            h.record(v * 1000);
        }
        let p = h.percentiles();
        assert_eq!(p.count, 1000);
        assert!((499_000..=501_000).contains(&p.p50), "{}", p.p50);
        assert!((989_000..=991_000).contains(&p.p99), "{}", p.p99);
        assert!(p.max >= 999_000 && p.max <= 1_001_000);
        assert_eq!(NsHistogram::new().percentiles().count, 0);
    }

    #[test]
    fn runs_of_equal_values_count_as_single_records() {
        // Runs of every length, 0 and a value past the preallocated range
        // included: every reading must be that of a plain histogram.
        let mut plain = Histogram::<u64>::new_with_bounds(1, PREALLOCATED_NS, 3).unwrap();
        plain.auto(true);
        let mut h = NsHistogram::new();
        let mut other = NsHistogram::new();
        let mut s = 12345u64;
        for i in 0..20_000u64 {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let v = match (s >> 60) % 4 {
                0 => 0,
                1 => 138_000,
                2 => (s >> 20) % 5_000_000,
                _ => 2 * PREALLOCATED_NS,
            };
            for _ in 0..(s >> 56) % 5 {
                plain.record(v).unwrap();
                if i % 3 == 0 {
                    other.record(v);
                } else {
                    h.record(v);
                }
            }
        }
        let mut merged = h.clone();
        merged.add(&other);
        assert_eq!(merged.len(), plain.len());
        assert_eq!(*merged.inner(), plain);
        let p = merged.percentiles();
        assert_eq!(
            (p.count, p.p50, p.max),
            (plain.len(), plain.value_at_quantile(0.5), plain.max())
        );
        assert_eq!(
            NsHistogram::decode(&merged.encode()).unwrap().percentiles(),
            p
        );
        merged.settle();
        assert_eq!(*merged.inner(), plain);
        merged.reset();
        assert!(merged.is_empty() && merged.percentiles().count == 0);
    }

    fn deflated(v2: &[u8]) -> Vec<u8> {
        use std::io::Write;
        let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::default());
        z.write_all(v2).unwrap();
        let body = z.finish().unwrap();
        let mut raw = V2_COMPRESSED_COOKIE.to_be_bytes().to_vec();
        raw.extend((body.len() as u32).to_be_bytes());
        raw.extend(body);
        raw
    }

    /// Issue 24 item 11: a histogram declaring a 0xFFFFFFFF-byte payload
    /// made hdrhistogram's decoder zero 4 GiB. Every declared length is
    /// held to the bytes there, before anything is allocated.
    #[test]
    fn a_histogram_s_declared_lengths_are_held_to_its_bytes() {
        let mut h = NsHistogram::new();
        for v in [1_000u64, 138_000, 2 * PREALLOCATED_NS] {
            h.record(v);
        }
        let v2 = h.encode();
        let want = h.percentiles();
        // What a run writes decodes, plain and deflated.
        assert_eq!(NsHistogram::decode(&v2).unwrap().percentiles(), want);
        let back = decode_bounded(&deflated(&v2)).unwrap();
        assert_eq!(back.len(), 3);
        // A payload declared past the bytes there.
        let mut lie = v2.clone();
        lie[4..8].copy_from_slice(&u32::MAX.to_be_bytes());
        for raw in [lie.clone(), deflated(&lie)] {
            let e = decode_bounded(&raw).unwrap_err();
            assert!(e.contains("declares a payload of 4294967295 bytes"), "{e}");
        }
        // A compressed length past the bytes there.
        let mut raw = deflated(&v2);
        raw[4..8].copy_from_slice(&u32::MAX.to_be_bytes());
        assert!(decode_bounded(&raw)
            .unwrap_err()
            .contains("declares 4294967295 bytes"));
        // A bomb: far more than any run writes, inflated no further.
        let mut bomb = v2[..V2_HEADER_SIZE].to_vec();
        bomb[4..8].copy_from_slice(&(64u32 << 20).to_be_bytes());
        bomb.resize(V2_HEADER_SIZE + (64 << 20), 0);
        let e = decode_bounded(&deflated(&bomb)).unwrap_err();
        assert!(e.contains("inflates past"), "{e}");
        // More digits than a run writes (each multiplies the counts).
        let mut digits = v2.clone();
        digits[12..16].copy_from_slice(&5u32.to_be_bytes());
        assert!(decode_bounded(&digits)
            .unwrap_err()
            .contains("significant digits"));
        // Cut headers and other cookies.
        for raw in [&v2[..3], &v2[..20], b"garbage-garbage-garbage".as_slice()] {
            assert!(decode_bounded(raw).is_err());
        }
    }

    #[test]
    fn interval_log_round_trips() {
        let mut a = NsHistogram::new();
        let mut b = NsHistogram::new();
        for v in 0..5000u64 {
            a.record(1000 + v);
            b.record(138_000 + 7 * v);
        }
        let dir = std::env::temp_dir().join(format!("tg-hlog-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("t.hlog");
        let t0 = std::time::SystemTime::now();
        write_interval_log(
            &p,
            t0,
            std::time::Duration::from_secs(2),
            &[("period", &a), ("hold", &b)],
        )
        .unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(
            text.contains("Tag=period,") && text.contains("Tag=hold,"),
            "{text}"
        );
        assert!(text.contains("HISTF"), "V2+deflate cookie expected");
        let back = read_interval_log(&p).unwrap();
        assert_eq!(back.len(), 2);
        assert_eq!(back[0].0, "period");
        assert_eq!(back[0].1.percentiles(), a.percentiles());
        assert_eq!(back[1].1.percentiles(), b.percentiles());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
