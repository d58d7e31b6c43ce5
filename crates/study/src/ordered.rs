//! A parallel map whose results are taken in order as they come, with a bounded window:
//! what `ridelab run` evaluates its blocks with, so that results.csv and the checkpoint
//! are written in point order while the threads never wait for one another (only, when a
//! block is slow, for the window).

use std::collections::VecDeque;
use std::sync::{Condvar, Mutex, MutexGuard, PoisonError};

/// What the workers and the taker share.
struct State<T> {
    /// The next item to hand out.
    next: usize,
    /// The items taken so far.
    taken: usize,
    /// The results of the items from `taken` on (`None`: not mapped yet).
    ready: VecDeque<Option<T>>,
    /// Whether the workers are to stop: the taker failed, or a worker panicked.
    stop: bool,
    /// Whether a worker panicked.
    panicked: bool,
}

struct Shared<T> {
    state: Mutex<State<T>>,
    /// Signalled when a result is ready, or a worker panicked.
    ready: Condvar,
    /// Signalled when a result was taken (the window moved), or the workers are to stop.
    space: Condvar,
}

impl<T> Shared<T> {
    /// The state. No lock is held while user code runs, so the mutex is never poisoned by
    /// it; a poisoned one is taken as it is.
    fn lock(&self) -> MutexGuard<'_, State<T>> {
        self.state.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

/// Stops the pipeline if its worker unwinds, so that the taker does not wait for a result
/// that will never come.
struct PanicGuard<'a, T>(&'a Shared<T>);

impl<T> Drop for PanicGuard<'_, T> {
    fn drop(&mut self) {
        if std::thread::panicking() {
            let mut s = self.0.lock();
            s.stop = true;
            s.panicked = true;
            drop(s);
            self.0.ready.notify_all();
            self.0.space.notify_all();
        }
    }
}

/// Stops the workers when the taker is done, returns early or unwinds (a panic of `take`),
/// so that none waits for room in the window for ever.
struct StopOnDrop<'a, T>(&'a Shared<T>);

impl<T> Drop for StopOnDrop<'_, T> {
    fn drop(&mut self) {
        self.0.lock().stop = true;
        self.0.space.notify_all();
    }
}

/// Maps every item of `items` with `map` on `threads` threads and hands the results to
/// `take` on the calling thread in the order of `items`, each as soon as it and the ones
/// before it are mapped. The threads take the items in order and never wait for one
/// another: an item is handed out only while it is fewer than `window` items ahead of the
/// one `take` waits for, so at most `window` results wait to be taken. With one thread
/// (or one item) the items are mapped and taken one after the other on the calling thread.
///
/// # Errors
///
/// The first error of `take`: the threads then stop after the items they are mapping, and
/// nothing more is taken.
///
/// # Panics
///
/// A panic of `map` is resumed on the calling thread (with its payload) once the other
/// threads have stopped.
pub fn map_in_order<I, T, E>(
    items: &[I],
    threads: usize,
    window: usize,
    map: impl Fn(&I) -> T + Sync,
    mut take: impl FnMut(T) -> Result<(), E>,
) -> Result<(), E>
where
    I: Sync,
    T: Send,
{
    let threads = threads.min(items.len());
    if threads <= 1 {
        return items.iter().try_for_each(|item| take(map(item)));
    }
    let window = window.max(threads);
    let shared = Shared {
        state: Mutex::new(State {
            next: 0,
            taken: 0,
            ready: VecDeque::with_capacity(window),
            stop: false,
            panicked: false,
        }),
        ready: Condvar::new(),
        space: Condvar::new(),
    };
    let worker = || {
        let _guard = PanicGuard(&shared);
        loop {
            let k = {
                let mut s = shared.lock();
                loop {
                    if s.stop || s.next >= items.len() {
                        return;
                    }
                    if s.next < s.taken + window {
                        break;
                    }
                    s = shared.space.wait(s).unwrap_or_else(PoisonError::into_inner);
                }
                s.next += 1;
                s.next - 1
            };
            let result = map(&items[k]);
            let mut s = shared.lock();
            let at = k - s.taken;
            if s.ready.len() <= at {
                s.ready.resize_with(at + 1, || None);
            }
            s.ready[at] = Some(result);
            drop(s);
            shared.ready.notify_one();
        }
    };
    std::thread::scope(|scope| {
        // Before the workers, so that they stop even if spawning one fails.
        let stop = StopOnDrop(&shared);
        let handles: Vec<_> = (0..threads).map(|_| scope.spawn(worker)).collect();
        let outcome = (|| {
            for _ in 0..items.len() {
                let result = {
                    let mut s = shared.lock();
                    loop {
                        if let Some(Some(_)) = s.ready.front() {
                            // Taken in the same lock as the front is popped: a worker
                            // places its result at its item minus `taken`.
                            s.taken += 1;
                            break s.ready.pop_front().flatten();
                        }
                        if s.panicked {
                            break None;
                        }
                        s = shared.ready.wait(s).unwrap_or_else(PoisonError::into_inner);
                    }
                };
                let Some(result) = result else {
                    return Ok(());
                };
                shared.space.notify_all();
                take(result)?;
            }
            Ok(())
        })();
        drop(stop);
        for h in handles {
            if let Err(payload) = h.join() {
                std::panic::resume_unwind(payload);
            }
        }
        outcome
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};

    /// The message of the panic `f` must end in.
    fn panic_message(f: impl FnOnce() + std::panic::UnwindSafe) -> String {
        let caught = std::panic::catch_unwind(f).expect_err("a panic");
        caught.downcast_ref::<String>().cloned().unwrap_or_default()
    }

    #[test]
    fn results_come_in_order_whatever_the_threads_and_the_window() {
        let items: Vec<u64> = (0..200).collect();
        for threads in [1, 2, 3, 8] {
            for window in [1, 2, 5, 64] {
                let mut seen = Vec::new();
                let r: Result<(), ()> = map_in_order(
                    &items,
                    threads,
                    window,
                    |&i| {
                        // Uneven costs, so that the items finish out of order.
                        let spin = (i * 7919) % 13 * 200;
                        std::hint::black_box((0..spin).map(std::hint::black_box).sum::<u64>());
                        i
                    },
                    |v| {
                        seen.push(v);
                        Ok(())
                    },
                );
                assert!(r.is_ok());
                assert_eq!(seen, items, "{threads} threads, window {window}");
            }
        }
    }

    #[test]
    fn no_more_than_the_window_is_mapped_ahead_of_the_taker() {
        let items: Vec<usize> = (0..100).collect();
        let mapped = AtomicUsize::new(0);
        let mut taken = 0;
        let r: Result<(), ()> = map_in_order(
            &items,
            4,
            6,
            |&i| {
                mapped.fetch_add(1, Ordering::SeqCst);
                i
            },
            |i| {
                // Everything mapped so far was handed out while fewer than 6 ahead of the
                // item being taken (`i`, the `taken`-th).
                assert_eq!(i, taken);
                assert!(mapped.load(Ordering::SeqCst) <= taken + 1 + 6, "at {i}");
                std::thread::sleep(std::time::Duration::from_micros(200));
                taken += 1;
                Ok(())
            },
        );
        assert!(r.is_ok());
        assert_eq!(taken, 100);
    }

    #[test]
    fn the_first_error_of_take_stops_the_map() {
        let items: Vec<usize> = (0..1000).collect();
        let mapped = AtomicUsize::new(0);
        let mut taken = Vec::new();
        let r = map_in_order(
            &items,
            2,
            4,
            |&i| {
                mapped.fetch_add(1, Ordering::SeqCst);
                i
            },
            |i| {
                if i == 10 {
                    return Err(format!("cannot take {i}"));
                }
                taken.push(i);
                Ok(())
            },
        );
        assert_eq!(r, Err("cannot take 10".to_string()));
        assert_eq!(taken, (0..10).collect::<Vec<_>>());
        // At most the window beyond the failed item, plus the one each thread was on.
        assert!(mapped.load(Ordering::SeqCst) <= 11 + 4 + 2);
    }

    #[test]
    fn a_panic_of_take_stops_the_threads_and_reaches_the_caller() {
        let items: Vec<usize> = (0..1000).collect();
        let message = panic_message(|| {
            let _: Result<(), ()> = map_in_order(
                &items,
                3,
                2,
                |&i| i,
                |i| {
                    assert!(i != 5, "cannot take {i}");
                    Ok(())
                },
            );
        });
        assert_eq!(message, "cannot take 5");
    }

    #[test]
    fn a_panic_of_map_reaches_the_caller_with_its_message() {
        let items: Vec<usize> = (0..50).collect();
        let message = panic_message(|| {
            let _: Result<(), ()> = map_in_order(
                &items,
                2,
                4,
                |&i| {
                    assert!(i != 17, "item {i} is bad");
                    i
                },
                |_| Ok(()),
            );
        });
        assert_eq!(message, "item 17 is bad");
    }
}
