//! The measurement's Rust stages (and the renderer's rows) on all of the
//! machine's cores, in scoped threads. OpenCV's matcher already uses every
//! core; without this the rectification, the refinement and the split
//! search (most of a pair's time) would run on one. Every helper returns its
//! results in input order, so the threads never change a measurement or an
//! image.

use std::ops::Range;
use std::sync::OnceLock;

/// How many threads the helpers use: the machine's cores, at most 8 (a
/// pair's work is a few milliseconds: more threads cost more than they save).
pub fn threads() -> usize {
    static N: OnceLock<usize> = OnceLock::new();
    *N.get_or_init(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
            .clamp(1, 8)
    })
}

/// `a` and `b` at once.
pub fn join<A: Send, B: Send>(
    a: impl FnOnce() -> A + Send,
    b: impl FnOnce() -> B + Send,
) -> (A, B) {
    if threads() < 2 {
        return (a(), b());
    }
    std::thread::scope(|s| {
        let hb = s.spawn(b);
        let ra = a();
        let rb = match hb.join() {
            Ok(v) => v,
            Err(e) => std::panic::resume_unwind(e),
        };
        (ra, rb)
    })
}

/// `f` over `0..n` cut into one contiguous range per thread; the ranges'
/// results in order.
pub fn ranges<T: Send>(n: usize, f: impl Fn(Range<usize>) -> T + Sync) -> Vec<T> {
    let k = threads().min(n.max(1));
    if k < 2 {
        return vec![f(0..n)];
    }
    let cuts: Vec<Range<usize>> = (0..k).map(|j| j * n / k..(j + 1) * n / k).collect();
    std::thread::scope(|s| {
        let f = &f;
        let handles: Vec<_> = cuts[1..]
            .iter()
            .cloned()
            .map(|r| s.spawn(move || f(r)))
            .collect();
        let mut out = vec![f(cuts[0].clone())];
        for h in handles {
            match h.join() {
                Ok(v) => out.push(v),
                Err(e) => std::panic::resume_unwind(e),
            }
        }
        out
    })
}

/// `f` of every item, in order.
pub fn map<I: Sync, T: Send>(items: &[I], f: impl Fn(&I) -> T + Sync) -> Vec<T> {
    ranges(items.len(), |r| items[r].iter().map(&f).collect::<Vec<T>>())
        .into_iter()
        .flatten()
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_come_back_in_input_order() {
        let items: Vec<usize> = (0..1001).collect();
        assert_eq!(
            map(&items, |i| i * 3),
            items.iter().map(|i| i * 3).collect::<Vec<_>>()
        );
        let parts = ranges(10, |r| r);
        assert_eq!(parts.first().map(|r| r.start), Some(0));
        assert_eq!(parts.last().map(|r| r.end), Some(10));
        assert!(parts.windows(2).all(|w| w[0].end == w[1].start));
        assert_eq!(ranges(0, |r| r.len()).iter().sum::<usize>(), 0);
        assert_eq!(join(|| 1, || "b"), (1, "b"));
    }
}
