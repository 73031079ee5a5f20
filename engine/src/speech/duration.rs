//! How long the host will take to say a sentence, so that gaps count from the end of speech.

use crate::Language;

/// Typical synthesised English at rate 1.0 (about 150 words a minute).
pub const ENGLISH_WORDS_PER_S: f64 = 2.5;
/// Typical synthesised Mandarin at rate 1.0, in characters (syllables) a second.
pub const MANDARIN_UNITS_PER_S: f64 = 4.0;
/// The host's rate multiplier is clamped to the same range as `Config::speech_rate`.
const MIN_SPEECH_RATE: f64 = 0.25;
const MAX_SPEECH_RATE: f64 = 4.0;

/// Estimated seconds to speak `text` at the host's rate multiplier `speech_rate` (1.0 = normal).
/// English counts words; Mandarin counts characters, with each run of Latin letters or digits
/// as one unit ("12" is read 十二, about one beat). A bad rate counts as 1.0.
pub fn estimate_speech_duration_s(text: &str, language: Language, speech_rate: f32) -> f64 {
    let units = match language {
        Language::English => text.split_whitespace().count() as f64 / ENGLISH_WORDS_PER_S,
        Language::Mandarin => mandarin_units(text) as f64 / MANDARIN_UNITS_PER_S,
    };
    units / sanitized_rate(speech_rate)
}

fn sanitized_rate(speech_rate: f32) -> f64 {
    let rate = f64::from(speech_rate);
    if rate.is_finite() {
        rate.clamp(MIN_SPEECH_RATE, MAX_SPEECH_RATE)
    } else {
        1.0
    }
}

fn mandarin_units(text: &str) -> usize {
    let mut units = 0;
    let mut in_latin_run = false;
    for c in text.chars() {
        let latin = c.is_ascii_alphanumeric();
        if latin && !in_latin_run {
            units += 1;
        } else if !latin && c.is_alphanumeric() {
            units += 1; // a CJK character; punctuation and spaces are not alphanumeric
        }
        in_latin_run = latin;
    }
    units
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn english_counts_words() {
        let s = estimate_speech_duration_s("Turn to 2 o'clock. Walk 4 steps.", Language::English, 1.0);
        assert!((s - 7.0 / 2.5).abs() < 1e-9);
        let fast = estimate_speech_duration_s("Turn to 2 o'clock. Walk 4 steps.", Language::English, 2.0);
        assert!((fast - 1.4).abs() < 1e-9);
    }

    #[test]
    fn mandarin_counts_characters_and_latin_runs() {
        // 转 到 2 点 钟 方 向 走 4 步 = 10 units
        let s = estimate_speech_duration_s("转到2点钟方向，走4步。", Language::Mandarin, 1.0);
        assert!((s - 2.5).abs() < 1e-9);
        assert_eq!(mandarin_units("转到12点钟"), 5);
        assert_eq!(mandarin_units("前方有ottoman，"), 4);
    }

    #[test]
    fn bad_rates_and_empty_text_are_safe() {
        for rate in [f32::NAN, f32::INFINITY, -3.0, 0.0, 100.0] {
            let s = estimate_speech_duration_s("Stop.", Language::English, rate);
            assert!(s.is_finite() && s > 0.0, "{rate} -> {s}");
        }
        assert_eq!(estimate_speech_duration_s("", Language::Mandarin, 1.0), 0.0);
    }
}
