//! The study's outputs: the summary and per-participant tables in the layout of the paper's
//! table (successes, mean time with failures at the cap, mean time of the successes), failures
//! split, collisions, the sensitivity table, and the plot of mean distance to the target over
//! time (SVG).

use std::collections::BTreeMap;
use std::fmt::Write as _;

use super::person::SweepPoint;
use super::{summarise, Condition, ConditionSummary, Ending, TrialOutcome, WITHIN_REACH_M};

/// Outcomes grouped by condition, in [`Condition::ALL`] order.
pub fn by_condition(outcomes: &[TrialOutcome]) -> BTreeMap<Condition, Vec<TrialOutcome>> {
    let mut m: BTreeMap<Condition, Vec<TrialOutcome>> = BTreeMap::new();
    for o in outcomes {
        m.entry(o.condition).or_default().push(o.clone());
    }
    m
}

fn secs(v: Option<f64>) -> String {
    v.map_or("-".into(), |v| format!("{v:.1}"))
}

/// The summary table: one row per condition, with the paper's figure beside it.
pub fn summary_table(outcomes: &[TrialOutcome]) -> String {
    let mut s = String::from("| condition | success | mean time (failures at 240 s) | median time | mean time of successes | timeouts | wrong targets | collisions per trial | wrong-object touches | paper |\n|---|---|---|---|---|---|---|---|---|---|\n");
    for (c, v) in by_condition(outcomes) {
        let m = summarise(&v);
        let paper = c.paper().map_or("-".into(), |(k, t)| format!("{k}/48, {t} s"));
        let _ = writeln!(
            s,
            "| {} | {}/{} ({:.1} %) | {:.1} s | {:.1} s | {} s | {} | {} | {:.2} | {} | {} |",
            c.name(),
            m.successes,
            m.trials,
            100.0 * m.success_rate,
            m.mean_time_s,
            m.median_time_s,
            secs(m.mean_success_time_s),
            m.timeouts,
            m.wrong_targets,
            m.collisions_per_trial,
            m.wrong_touches,
            paper
        );
    }
    s
}

/// One row per simulated participant (seed), each condition's successes / trials, mean time
/// (failures at the cap) and mean time of the successes: the paper's per-participant layout.
pub fn participant_table(outcomes: &[TrialOutcome]) -> String {
    let groups = by_condition(outcomes);
    let conditions: Vec<Condition> = groups.keys().copied().collect();
    let mut s = String::from("| participant |");
    for c in &conditions {
        let _ = write!(s, " {} success | time | time of successes |", c.name());
    }
    s.push('\n');
    s.push_str("|---|");
    for _ in &conditions {
        s.push_str("---|---|---|");
    }
    s.push('\n');
    let mut seeds: Vec<u64> = outcomes.iter().map(|o| o.seed).collect();
    seeds.sort_unstable();
    seeds.dedup();
    for seed in seeds {
        let _ = write!(s, "| P{seed} |");
        for c in &conditions {
            let mine: Vec<TrialOutcome> = groups[c].iter().filter(|o| o.seed == seed).cloned().collect();
            let m = summarise(&mine);
            let _ = write!(s, " {}/{} | {:.1} | {} |", m.successes, m.trials, m.mean_time_s, secs(m.mean_success_time_s));
        }
        s.push('\n');
    }
    s
}

/// The sensitivity table: each swept parameter at its low and high level.
pub fn sensitivity_table(rows: &[(SweepPoint, Condition, ConditionSummary)]) -> String {
    let mut s = String::from("| parameter | value | condition | success | mean time | median time | collisions per trial | wrong targets |\n|---|---|---|---|---|---|---|---|\n");
    for (p, c, m) in rows {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {}/{} | {:.1} s | {:.1} s | {:.2} | {} |",
            p.parameter,
            p.value,
            c.name(),
            m.successes,
            m.trials,
            m.mean_time_s,
            m.median_time_s,
            m.collisions_per_trial,
            m.wrong_targets
        );
    }
    s
}

/// Mean distance to the target per second, per condition.
pub fn mean_distances(outcomes: &[TrialOutcome]) -> BTreeMap<Condition, Vec<f32>> {
    by_condition(outcomes)
        .into_iter()
        .map(|(c, v)| {
            let n = v.iter().map(|o| o.distance_m.len()).max().unwrap_or(0);
            let mean = (0..n)
                .map(|k| {
                    let vals: Vec<f32> = v.iter().filter_map(|o| o.distance_m.get(k).or(o.distance_m.last()).copied()).collect();
                    vals.iter().sum::<f32>() / vals.len().max(1) as f32
                })
                .collect();
            (c, mean)
        })
        .collect()
}

/// The distance plot: mean distance to the target over time per condition, with the
/// within-reach band, as a standalone SVG.
pub fn distance_svg(outcomes: &[TrialOutcome]) -> String {
    let series = mean_distances(outcomes);
    let (w, h, left, right, top, bottom) = (760.0f32, 420.0f32, 60.0f32, 170.0f32, 30.0f32, 50.0f32);
    let t_max = series.values().map(|v| v.len()).max().unwrap_or(1).saturating_sub(1).max(1) as f32;
    let d_max = series.values().flat_map(|v| v.iter().copied()).fold(1.0f32, f32::max).ceil();
    let x = |t: f32| left + (w - left - right) * t / t_max;
    let y = |d: f32| top + (h - top - bottom) * (1.0 - d / d_max);
    let mut s = String::new();
    let _ = writeln!(s, r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="12" role="img" aria-labelledby="title desc">"#);
    let _ = writeln!(s, r#"<title id="title">Mean distance to the target over time, per condition</title>"#);
    let _ = writeln!(s, r#"<desc id="desc">Simulated study: mean horizontal distance from the participant to the target each second, {} trials. The shaded band is within reach ({WITHIN_REACH_M} m).</desc>"#, outcomes.len());
    let _ = writeln!(s, r##"<rect x="0" y="0" width="{w}" height="{h}" fill="#ffffff"/>"##);
    let _ = writeln!(s, r##"<rect x="{left}" y="{:.1}" width="{:.1}" height="{:.1}" fill="#dfeee0"/>"##, y(WITHIN_REACH_M), w - left - right, y(0.0) - y(WITHIN_REACH_M));
    let _ = writeln!(s, r##"<text x="{:.1}" y="{:.1}" fill="#3b6b3f">within reach</text>"##, left + 6.0, y(0.0) - 6.0);
    // Axes and ticks.
    let _ = writeln!(s, r##"<line x1="{left}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="#333"/>"##, y(0.0), w - right, y(0.0));
    let _ = writeln!(s, r##"<line x1="{left}" y1="{top}" x2="{left}" y2="{:.1}" stroke="#333"/>"##, y(0.0));
    let mut t = 0.0;
    while t <= t_max + 1e-3 {
        let _ = writeln!(s, r##"<text x="{:.1}" y="{:.1}" text-anchor="middle">{t:.0}</text>"##, x(t), y(0.0) + 16.0);
        t += 30.0;
    }
    let mut d = 0.0;
    while d <= d_max + 1e-3 {
        let _ = writeln!(s, r##"<text x="{:.1}" y="{:.1}" text-anchor="end">{d:.0}</text>"##, left - 6.0, y(d) + 4.0);
        d += if d_max > 8.0 { 2.0 } else { 1.0 };
    }
    let _ = writeln!(s, r##"<text x="{:.1}" y="{:.1}" text-anchor="middle">time since the command (s)</text>"##, (left + w - right) / 2.0, h - 12.0);
    let _ = writeln!(s, r##"<text x="16" y="{:.1}" text-anchor="middle" transform="rotate(-90 16 {:.1})">mean distance to target (m)</text>"##, (top + h - bottom) / 2.0, (top + h - bottom) / 2.0);
    let colours = ["#1f5fbf", "#7aa6e0", "#c0392b", "#8e6c00"];
    let dashes = ["", "6 3", "2 3", "10 4"];
    for (i, (c, v)) in series.iter().enumerate() {
        let pts: Vec<String> = v.iter().enumerate().map(|(k, d)| format!("{:.1},{:.1}", x(k as f32), y(*d))).collect();
        let (colour, dash) = (colours[i % 4], dashes[i % 4]);
        let _ = writeln!(s, r#"<polyline fill="none" stroke="{colour}" stroke-width="2" stroke-dasharray="{dash}" points="{}"/>"#, pts.join(" "));
        let ly = top + 18.0 * i as f32 + 10.0;
        let _ = writeln!(s, r#"<line x1="{:.1}" y1="{ly:.1}" x2="{:.1}" y2="{ly:.1}" stroke="{colour}" stroke-width="2" stroke-dasharray="{dash}"/>"#, w - right + 10.0, w - right + 34.0);
        let _ = writeln!(s, r#"<text x="{:.1}" y="{:.1}">{}</text>"#, w - right + 40.0, ly + 4.0, c.name());
    }
    s.push_str("</svg>\n");
    s
}

/// Failures by kind, per condition.
pub fn failures_line(outcomes: &[TrialOutcome]) -> String {
    by_condition(outcomes)
        .into_iter()
        .map(|(c, v)| {
            let t = v.iter().filter(|o| o.ending == Ending::Timeout).count();
            let w = v.iter().filter(|o| o.ending == Ending::WrongTarget).count();
            format!("{}: {t} timeouts, {w} wrong targets", c.name())
        })
        .collect::<Vec<_>>()
        .join("; ")
}
