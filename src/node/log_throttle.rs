//! Throttled logging of refused inputs (pure: the time is passed in).
//!
//! A peer that sends the same bad message at 1 kHz (a wrong type on a topic, a NaN in every
//! command) would otherwise write a thousand identical warnings a second. Each distinct
//! text is logged the first time, then at most once per `period`; the next line it gets
//! says how many identical refusals were left out in between (all of them are still
//! counted in `/diagnostics`). Distinct texts are never held back by each other.

/// Identical refusals logged at most once per period.
#[derive(Debug)]
pub struct LogThrottle {
    period_ns: i64,
    /// (text, when last logged, identical ones left out since), most recent last.
    recent: Vec<(String, i64, u64)>,
}

/// How many distinct texts are remembered (the oldest is forgotten beyond that).
const REMEMBERED: usize = 16;

impl LogThrottle {
    /// `period_s`: the least time between two lines of one text (s).
    pub fn new(period_s: f64) -> Self {
        Self {
            period_ns: (period_s * 1e9) as i64,
            recent: Vec::with_capacity(REMEMBERED),
        }
    }

    /// Whether to log `text` at `now_ns` (monotonic): `Some(n)` = log it, `n` identical
    /// ones were left out since its last line; `None` = leave it out (counted).
    pub fn admit(&mut self, text: &str, now_ns: i64) -> Option<u64> {
        if let Some(i) = self.recent.iter().position(|(t, _, _)| t == text) {
            let (_, last, skipped) = &mut self.recent[i];
            if now_ns - *last < self.period_ns {
                *skipped += 1;
                return None;
            }
            let n = *skipped;
            *last = now_ns;
            *skipped = 0;
            return Some(n);
        }
        if self.recent.len() == REMEMBERED {
            self.recent.remove(0);
        }
        self.recent.push((text.to_string(), now_ns, 0));
        Some(0)
    }

    /// `text`, with the number left out since its last line when there were any.
    pub fn line(text: &str, skipped: u64) -> String {
        if skipped == 0 {
            text.to_string()
        } else {
            format!("{text} ({skipped} identical refusals not logged since the last line)")
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: i64 = 1_000_000;

    #[test]
    fn identical_texts_once_per_period_with_the_count_left_out() {
        let mut t = LogThrottle::new(1.0);
        assert_eq!(t.admit("a", 0), Some(0));
        // 1 kHz of the same text for just under a second: all left out
        for k in 1..1000 {
            assert_eq!(t.admit("a", k * MS), None, "at {k} ms");
        }
        assert_eq!(t.admit("a", 1000 * MS), Some(999));
        assert_eq!(t.admit("a", 1500 * MS), None);
        assert_eq!(t.admit("a", 2000 * MS), Some(1));
        assert_eq!(
            LogThrottle::line("a", 1),
            "a (1 identical refusals not logged since the last line)"
        );
        assert_eq!(LogThrottle::line("a", 0), "a");
    }

    #[test]
    fn distinct_texts_are_not_held_back() {
        let mut t = LogThrottle::new(1.0);
        for k in 0..10 {
            assert_eq!(t.admit(&format!("stamp {k}"), k * MS), Some(0));
        }
        assert_eq!(t.admit("stamp 3", 11 * MS), None);
        // forgetting the oldest beyond REMEMBERED texts: it is logged again
        for k in 10..(10 + REMEMBERED as i64) {
            t.admit(&format!("stamp {k}"), 20 * MS);
        }
        assert_eq!(t.admit("stamp 0", 30 * MS), Some(0));
    }
}
