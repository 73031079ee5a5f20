//! What was offered and said recently, per content, for deduplication. Bounded: a flood of
//! distinct offers evicts entries that no longer matter before ones that still do.

use std::collections::VecDeque;

use crate::phrase::Phrase;

/// Contents remembered at once. At 10 Hz with one offer per tick and class this covers well over
/// the dedupe window of distinct contents; the planner rarely produces more than a few.
pub const MAX_REMEMBERED_CONTENTS: usize = 64;

#[derive(Debug, Clone)]
struct Entry {
    phrase: Phrase,
    last_offered_s: Option<f64>,
    last_spoken_s: Option<f64>,
}

/// What was known about a content before the current offer.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(super) struct History {
    pub(super) previous_offer_s: Option<f64>,
    pub(super) last_spoken_s: Option<f64>,
}

/// Least recently touched first.
#[derive(Debug, Clone, Default)]
pub(super) struct ContentMemory {
    entries: VecDeque<Entry>,
}

impl ContentMemory {
    /// Record an offer of `phrase` at `now_s`, returning what was known before it.
    pub(super) fn note_offered(&mut self, phrase: &Phrase, now_s: f64, spoken_window_s: f64) -> History {
        let entry = self.touch(phrase, now_s, spoken_window_s);
        let history = History { previous_offer_s: entry.last_offered_s, last_spoken_s: entry.last_spoken_s };
        entry.last_offered_s = Some(now_s);
        history
    }

    pub(super) fn note_spoken(&mut self, phrase: &Phrase, now_s: f64, spoken_window_s: f64) {
        self.touch(phrase, now_s, spoken_window_s).last_spoken_s = Some(now_s);
    }

    pub(super) fn clear(&mut self) {
        self.entries.clear();
    }

    pub(super) fn len(&self) -> usize {
        self.entries.len()
    }

    /// The entry for `phrase`, moved to the most recent end (created if missing).
    fn touch(&mut self, phrase: &Phrase, now_s: f64, spoken_window_s: f64) -> &mut Entry {
        let entry = match self.entries.iter().position(|e| e.phrase == *phrase) {
            Some(i) => self.entries.remove(i),
            None => {
                self.make_room(now_s, spoken_window_s);
                None
            }
        };
        let entry = entry.unwrap_or_else(|| Entry { phrase: phrase.clone(), last_offered_s: None, last_spoken_s: None });
        self.entries.push_back(entry);
        let last = self.entries.len() - 1;
        &mut self.entries[last]
    }

    /// Evict the oldest entry whose content was not said within the window (forgetting it cannot
    /// cause a repeat); only if every entry was said recently, the oldest of all.
    fn make_room(&mut self, now_s: f64, spoken_window_s: f64) {
        if self.entries.len() < MAX_REMEMBERED_CONTENTS {
            return;
        }
        let stale = self
            .entries
            .iter()
            .position(|e| e.last_spoken_s.is_none_or(|s| now_s - s >= spoken_window_s))
            .unwrap_or(0);
        self.entries.remove(stale);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn remembers_offers_and_speech() {
        let mut m = ContentMemory::default();
        let p = Phrase::StepsLeft { steps: 3 };
        assert_eq!(m.note_offered(&p, 1.0, 8.0), History::default());
        m.note_spoken(&p, 1.0, 8.0);
        let h = m.note_offered(&p, 2.0, 8.0);
        assert_eq!(h, History { previous_offer_s: Some(1.0), last_spoken_s: Some(1.0) });
        assert_eq!(m.len(), 1);
    }

    #[test]
    fn flood_keeps_recently_spoken_content() {
        let mut m = ContentMemory::default();
        let said = Phrase::WrongWay { clock: 6 };
        m.note_spoken(&said, 0.0, 8.0);
        for i in 0..10_000u32 {
            m.note_offered(&Phrase::StepsLeft { steps: i }, 1.0, 8.0);
        }
        assert_eq!(m.len(), MAX_REMEMBERED_CONTENTS);
        assert_eq!(m.note_offered(&said, 1.0, 8.0).last_spoken_s, Some(0.0));
    }
}
