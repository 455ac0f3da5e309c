//! The run's console: one line per episode, printed on a thread of its own
//! from a fixed-capacity queue so the control thread never does I/O
//! (feature `std`).

use crate::runtime::{EpisodeRecord, TickSink};
use crate::session_log::end_name;
use std::sync::atomic::{AtomicBool, Ordering};

/// Prints episodes from a fixed-capacity queue on a thread of its own, so
/// the control thread never does I/O.
struct EpisodeQueue<'q> {
    producer: heapless::spsc::Producer<'q, EpisodeRecord>,
    dropped: u64,
}

impl TickSink for EpisodeQueue<'_> {
    fn episode(&mut self, ep: &EpisodeRecord) {
        if self.producer.enqueue(*ep).is_err() {
            self.dropped += 1;
        }
    }
}

/// What a score's results measure.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Metric {
    /// Per cent of the track driven (Duckie).
    TrackPercent,
    /// The episode's return (Cart-Pole, Car Racing).
    Return,
}

impl Metric {
    /// The name the summary and the log use.
    pub fn name(self) -> &'static str {
        match self {
            Metric::TrackPercent => "track_percent",
            Metric::Return => "return",
        }
    }
}

/// Prints the episode line `dcoach-robot` and `dcoach teach` print, led by
/// the world's `metric`: track % (Duckie), or the return, followed by the
/// track % where the world measures it too (Car Racing's tiles).
pub fn print_episode(ep: &EpisodeRecord, metric: Metric) {
    if metric == Metric::Return && ep.progress >= 0.0 {
        println!(
            "episode {:4}  minute {:6.2}  return {:8.2}  track {:5.1} %  steps {:4}  corrections {:4}  end {}",
            ep.index,
            ep.end_minute,
            ep.ret,
            100.0 * ep.progress,
            ep.steps,
            ep.corrections,
            end_name(ep.end)
        );
        return;
    }
    if metric == Metric::TrackPercent && ep.progress >= 0.0 {
        println!(
            "episode {:4}  minute {:6.2}  track {:5.1} %  steps {:4}  corrections {:4}  end {}",
            ep.index,
            ep.end_minute,
            100.0 * ep.progress,
            ep.steps,
            ep.corrections,
            end_name(ep.end)
        );
        return;
    }
    println!(
        "episode {:4}  minute {:6.2}  return {:8.2}  steps {:4}  corrections {:4}  end {}",
        ep.index,
        ep.end_minute,
        ep.ret,
        ep.steps,
        ep.corrections,
        end_name(ep.end)
    );
}

/// Runs `f` with an episode sink that prints on a separate thread, lines led
/// by `metric` (or a silent one).
pub fn with_printer<R>(print: bool, metric: Metric, f: impl FnOnce(&mut dyn TickSink) -> R) -> R {
    if !print {
        return f(&mut ());
    }
    let mut queue: heapless::spsc::Queue<EpisodeRecord, 1024> = heapless::spsc::Queue::new();
    let (producer, mut consumer) = queue.split();
    let done = AtomicBool::new(false);
    std::thread::scope(|scope| {
        scope.spawn(|| loop {
            let finished = done.load(Ordering::Acquire);
            while let Some(ep) = consumer.dequeue() {
                print_episode(&ep, metric);
            }
            if finished {
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(2));
        });
        let mut sink = EpisodeQueue {
            producer,
            dropped: 0,
        };
        let r = f(&mut sink);
        done.store(true, Ordering::Release);
        if sink.dropped > 0 {
            eprintln!(
                "note: {} episode lines were not printed (queue full)",
                sink.dropped
            );
        }
        r
    })
}
