//! Bounded concurrency for blocking requests: at most N calls in flight, results in input
//! order. Requests to a server spend their time waiting, not computing, so they run on
//! their own scoped threads rather than on the rayon pool (whose threads would sit idle
//! blocked, and which sizes itself to the cores, not to what the server allows).

use std::sync::atomic::{AtomicUsize, Ordering};

/// `f` applied to every item, on at most `workers` threads at once (each thread takes the
/// next unclaimed index until none is left); the results are in the order of `items`.
///
/// With one worker or one item the work runs on the calling thread. A panic in `f` is
/// passed on to the caller once every thread has stopped.
pub fn map_bounded<T, R, F>(items: &[T], workers: usize, f: F) -> Vec<R>
where
    T: Sync,
    R: Send,
    F: Fn(&T) -> R + Sync,
{
    let workers = workers.clamp(1, items.len().max(1));
    if workers == 1 {
        return items.iter().map(f).collect();
    }
    let next = AtomicUsize::new(0);
    let work = || {
        let mut done = Vec::new();
        loop {
            let i = next.fetch_add(1, Ordering::Relaxed);
            let Some(item) = items.get(i) else { break };
            done.push((i, f(item)));
        }
        done
    };
    let mut pairs: Vec<(usize, R)> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..workers).map(|_| s.spawn(work)).collect();
        let mut all = Vec::with_capacity(items.len());
        for h in handles {
            match h.join() {
                Ok(done) => all.extend(done),
                Err(panic) => std::panic::resume_unwind(panic),
            }
        }
        all
    });
    // Every index was claimed exactly once, so sorting restores the input order.
    pairs.sort_unstable_by_key(|&(i, _)| i);
    pairs.into_iter().map(|(_, r)| r).collect()
}

#[cfg(test)]
mod tests {
    use super::map_bounded;
    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::time::Duration;

    #[test]
    fn keeps_the_order_and_the_bound() {
        let items: Vec<u32> = (0..40).collect();
        let (now, max) = (AtomicUsize::new(0), AtomicUsize::new(0));
        let out = map_bounded(&items, 3, |&x| {
            let n = now.fetch_add(1, Ordering::SeqCst) + 1;
            max.fetch_max(n, Ordering::SeqCst);
            std::thread::sleep(Duration::from_millis(2));
            now.fetch_sub(1, Ordering::SeqCst);
            x * 2
        });
        assert_eq!(out, (0..40).map(|x| x * 2).collect::<Vec<_>>());
        let max = max.load(Ordering::SeqCst);
        assert!((1..=3).contains(&max), "max in flight {max}");
        assert!(map_bounded(&[] as &[u32], 4, |&x| x).is_empty());
        assert_eq!(map_bounded(&[5u32], 0, |&x| x + 1), [6]);
    }
}
