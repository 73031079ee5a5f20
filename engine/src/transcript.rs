//! Rendering outputs as a transcript: one line per output, session time first.
//! Golden tests compare these lines, so the format is stable.

use crate::output::{Emitted, Output};

/// One transcript line, e.g. `   12.345 utterance guidance "Turn to 2 o'clock."`.
pub fn line(e: &Emitted) -> String {
    let body = match &e.output {
        Output::Utterance(u) => {
            let lang = serde_json::to_string(&u.language).unwrap_or_default();
            let prio = serde_json::to_string(&u.priority).unwrap_or_default();
            format!(
                "utterance {} {}{} {}",
                prio.trim_matches('"'),
                lang.trim_matches('"'),
                if u.interrupt { " interrupt" } else { "" },
                serde_json::to_string(&u.text).unwrap_or_default()
            )
        }
        // The prompt texts are long and tested on their own; the line keeps what identifies the request.
        Output::LlmRequest(r) => {
            let views: Vec<String> = r.views.iter().map(|v| format!("{:.3}", v.frame_timestamp_s)).collect();
            format!("llm_request id={} entity={} purpose={:?} views=[{}]", r.id, r.entity_id, r.purpose, views.join(","))
        }
        other => {
            let json = serde_json::to_value(other).unwrap_or_default();
            let kind = json.get("type").and_then(|v| v.as_str()).unwrap_or("output").to_string();
            let mut fields = json;
            if let Some(map) = fields.as_object_mut() {
                map.remove("type");
            }
            format!("{kind} {fields}")
        }
    };
    format!("{:>9.3} {body}", e.t_s)
}
