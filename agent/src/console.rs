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

/// The episode line `dcoach-robot` and `dcoach teach` print, led by the
/// world's `metric`: track % (Duckie), or the return, followed by the track
/// % where the world measures it too (Car Racing's tiles).
pub fn episode_line(ep: &EpisodeRecord, metric: Metric) -> String {
    let track = format!("track {:5.1} %", 100.0 * ep.progress);
    let score = match (metric, ep.progress >= 0.0) {
        (Metric::TrackPercent, true) => track,
        (Metric::Return, true) => format!("return {:8.2}  {track}", ep.ret),
        (_, false) => format!("return {:8.2}", ep.ret),
    };
    format!(
        "episode {:4}  minute {:6.2}  {score}  steps {:4}  corrections {:4}  end {}",
        ep.index,
        ep.end_minute,
        ep.steps,
        ep.corrections,
        end_name(ep.end)
    )
}

/// Prints [`episode_line`] (on the printer thread, never the control thread).
pub fn print_episode(ep: &EpisodeRecord, metric: Metric) {
    println!("{}", episode_line(ep, metric));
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_episode_line_leads_with_the_worlds_metric() {
        let ep = EpisodeRecord {
            index: 3,
            ret: 812.5,
            steps: 900,
            corrections: 40,
            end_minute: 1.5,
            end: None,
            progress: 0.931,
        };
        let car = episode_line(&ep, Metric::Return);
        assert!(
            car.contains("return   812.50  track  93.1 %  steps  900"),
            "{car}"
        );
        let duckie = episode_line(&ep, Metric::TrackPercent);
        assert!(
            duckie.contains("minute   1.50  track  93.1 %  steps"),
            "{duckie}"
        );
        assert!(!duckie.contains("return"), "{duckie}");
        let cartpole = episode_line(
            &EpisodeRecord {
                progress: -1.0,
                ..ep
            },
            Metric::Return,
        );
        assert!(cartpole.contains("return   812.50  steps"), "{cartpole}");
        assert!(!cartpole.contains("track"), "{cartpole}");
    }
}
