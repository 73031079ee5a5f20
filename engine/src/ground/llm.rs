//! Layer 2 of the vote: the vision-LLM request for one candidate entity, and the strict parse of
//! its answer.
//!
//! The engine writes the whole request (system text, user text with the geometric priors,
//! references to the views) and the host only resolves the view references to JPEG crops and
//! speaks HTTP. The answer must be exactly one JSON object of [`object_schema`]; anything else
//! is an error, never a guess.

use serde::{Deserialize, Serialize};

use super::entity::Entity;
use super::vocab::Wanted;
use super::vote::View;

pub const OBJECT_SCHEMA_NAME: &str = "touvigation_object_v1";
/// The host gives each attempt this long (it retries once).
pub const LLM_ATTEMPT_TIMEOUT_S: f32 = 8.0;
/// No answer by then (two attempts and the retry pause) counts as a timeout here too.
pub const LLM_DEADLINE_S: f64 = 2.0 * LLM_ATTEMPT_TIMEOUT_S as f64 + 2.0;
/// Limits on the answer's fields: a longer one is invalid, not truncated.
const MAX_LABEL_CHARS: usize = 80;
const MAX_TEXT_CHARS: usize = 300;
const MAX_LIST_ITEMS: usize = 12;
/// The answer as a whole (the host passes message content through).
pub const MAX_REPLY_BYTES: usize = 16 * 1024;

/// What a request is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LlmPurpose {
    /// Say what the entity is (label, with the physical priors), and describe it for the hand.
    Identify,
    /// The route for the hand from large to small tactile anchors, and the tactile description.
    TouchRoute,
}

/// A view the host resolves to an image: the frame (by sensor timestamp) and the object's box.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ViewRef {
    pub frame_timestamp_s: f64,
    pub box_norm: [f32; 4],
    pub azimuth_deg: f32,
    pub quality: f32,
}

/// `Output::LlmRequest`: the host sends it to the user's OpenAI-compatible endpoint and answers
/// with `Input::LlmReply` or `Input::LlmError` carrying the same `id`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LlmRequest {
    pub id: u64,
    /// The entity asked about, or a far sighting (`sighting.rs`) with an id from the same count
    /// that no snapshot lists.
    pub entity_id: u32,
    /// The entity's world-frame box (gravity +y), for hosts that show what is being checked;
    /// for a far sighting, 0.2 m square round its guessed place, from the floor up 1.2 m.
    pub entity_min_m: [f32; 3],
    pub entity_max_m: [f32; 3],
    pub purpose: LlmPurpose,
    pub schema_name: String,
    pub system: String,
    pub prompt: String,
    pub views: Vec<ViewRef>,
    pub timeout_s: f32,
}

/// The parsed answer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectReport {
    pub label: String,
    pub confidence: f32,
    pub material: String,
    pub shape: String,
    pub texture: String,
    pub size: String,
    pub tactile_features: Vec<String>,
    pub sits_on: String,
    pub nearby_objects: Vec<String>,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ReplyError {
    #[error("the answer is {0} bytes (at most {MAX_REPLY_BYTES})")]
    TooLong(usize),
    #[error("the answer is not the JSON object asked for: {0}")]
    NotJson(String),
    #[error("field {field}: {problem}")]
    Field { field: &'static str, problem: String },
}

/// The JSON schema of the answer (strict: every field required, nothing else allowed).
pub fn object_schema() -> serde_json::Value {
    let s = |description: &str| serde_json::json!({ "type": "string", "description": description });
    let list = |description: &str| serde_json::json!({ "type": "array", "items": { "type": "string" }, "description": description });
    serde_json::json!({
        "type": "object",
        "additionalProperties": false,
        "required": ["label", "confidence", "material", "shape", "texture", "size", "tactile_features", "sits_on", "nearby_objects"],
        "properties": {
            "label": s("final name of the object in the box, a short common noun phrase in English"),
            "confidence": { "type": "number", "description": "probability from 0 to 1 that the label is right" },
            "material": s("what it is made of"),
            "shape": s("its shape as a hand would feel it"),
            "texture": s("its surface texture"),
            "size": s("its size in everyday terms, consistent with the measured size"),
            "tactile_features": list("features that tell it apart by touch"),
            "sits_on": s("what it stands on or is attached to, e.g. 'table', 'shelf', 'floor'"),
            "nearby_objects": list("objects within arm's reach of it")
        }
    })
}

/// The schema for `name` as a JSON string, if the engine has one by that name.
pub fn schema_json(name: &str) -> Option<String> {
    match name {
        OBJECT_SCHEMA_NAME => Some(object_schema().to_string()),
        crate::reach::tactile::TOUCH_ROUTE_SCHEMA_NAME => Some(crate::reach::tactile::touch_route_schema().to_string()),
        _ => None,
    }
}

/// Parse an answer strictly: one JSON object with exactly the schema's fields, confidence a
/// finite number in [0, 1], non-empty label, bounded lengths.
pub fn parse_report(text: &str) -> Result<ObjectReport, ReplyError> {
    if text.len() > MAX_REPLY_BYTES {
        return Err(ReplyError::TooLong(text.len()));
    }
    let report: ObjectReport = serde_json::from_str(text.trim()).map_err(|e| ReplyError::NotJson(e.to_string()))?;
    let field = |field: &'static str, problem: &str| Err(ReplyError::Field { field, problem: problem.to_string() });
    if report.label.trim().is_empty() {
        return field("label", "empty");
    }
    if report.label.chars().count() > MAX_LABEL_CHARS {
        return field("label", "too long");
    }
    if !(report.confidence.is_finite() && (0.0..=1.0).contains(&report.confidence)) {
        return field("confidence", "not a number from 0 to 1");
    }
    let texts = [
        ("material", &report.material),
        ("shape", &report.shape),
        ("texture", &report.texture),
        ("size", &report.size),
        ("sits_on", &report.sits_on),
    ];
    for (name, value) in texts {
        if value.chars().count() > MAX_TEXT_CHARS {
            return field(name, "too long");
        }
    }
    for (name, list) in [("tactile_features", &report.tactile_features), ("nearby_objects", &report.nearby_objects)] {
        if list.len() > MAX_LIST_ITEMS || list.iter().any(|s| s.chars().count() > MAX_TEXT_CHARS) {
            return field(name, "too many or too long items");
        }
    }
    Ok(report)
}

/// Another entity near the candidate, for the prompt.
#[derive(Debug, Clone, PartialEq)]
pub struct Neighbour {
    pub label: String,
    pub distance_m: f32,
}

const SYSTEM_PROMPT: &str = "You help a blind person find and pick up an object. You are shown crops of camera frames \
from a phone worn on the chest; each crop is centred on the same physical object, seen from different directions. \
The phone's LiDAR measured the object; those measurements are reliable to a few centimetres. \
First form a visual guess of what the object is. Then check that guess against the measurements: reject labels \
whose usual size or height contradicts them (a coffee cup over 30 cm wide, a door 20 cm tall). Then give your final \
label and how confident you are. Describe the object as a hand would find it. \
Answer with only the JSON object the schema asks for.";

/// The system and user texts for identifying `entity`.
pub fn identify_prompt(entity: &Entity, wanted: Option<&Wanted>, floor_y_m: Option<f32>, neighbours: &[Neighbour], views: &[View]) -> (String, String) {
    let mut lines = Vec::new();
    lines.push(format!("Object #{}.", entity.id));
    let mut labels: Vec<_> = entity.labels.iter().collect();
    labels.sort_by(|a, b| b.count.cmp(&a.count).then(a.key.cmp(&b.key)));
    let det: Vec<String> = labels
        .iter()
        .take(4)
        .map(|l| format!("\"{}\" in {} of {} boxes (mean score {:.2})", l.key, l.count, entity.hits, l.score_sum / l.count.max(1) as f32))
        .collect();
    if !det.is_empty() {
        lines.push(format!("The phone's object detector called it {}.", det.join(", ")));
    }
    let (width_m, height_m) = entity.size_m();
    lines.push(format!("Measured size: about {:.2} m wide and {:.2} m tall.", width_m, height_m));
    if let Some(floor) = floor_y_m {
        let base = entity.min_m().y - floor;
        lines.push(format!("Its base is {:.2} m above the floor.", base.max(0.0)));
    }
    lines.push(format!("It was {:.1} m from the camera.", entity.range_m));
    if !neighbours.is_empty() {
        let n: Vec<String> = neighbours.iter().map(|n| format!("{} ({:.1} m away)", n.label, n.distance_m)).collect();
        lines.push(format!("Other objects seen near it: {}.", n.join(", ")));
    }
    if let Some(w) = wanted {
        lines.push(looking_for(w));
    }
    lines.push(format!("Views: {} crops, from azimuths {} degrees around the object.", views.len(), azimuths(views)));
    (SYSTEM_PROMPT.to_string(), lines.join("\n"))
}

const FAR_SYSTEM_PROMPT: &str = "You help a blind person find an object. You are shown small crops of camera frames \
from a phone worn on the chest, each centred on a detector box of the same thing, too far away for the phone's depth \
sensor to measure. Say what the object most likely is, even if it is not what the person is looking for. The crops are \
small: when you cannot tell similar objects apart (a steel bottle from a thermos), say your best guess with a low \
confidence. Answer with only the JSON object the schema asks for.";

fn looking_for(w: &Wanted) -> String {
    format!("The user is looking for: {}. Say what the object really is, even if it is not that.", w.concept.map_or(w.spoken.as_str(), |c| c.key))
}

/// The system and user texts for a glimpse of far lead `lead_id` (`sighting.rs`): boxed `hits`
/// times, roughly `range_m` away (its box size and bearings), nothing measured.
pub fn far_prompt(lead_id: u32, hits: u32, range_m: f32, wanted: Option<&Wanted>, views: &[View]) -> (String, String) {
    let mut lines = vec![format!("Object #{lead_id}, seen only from afar: the depth sensor could not measure it.")];
    let mut labels: Vec<(&str, usize)> = Vec::new();
    for v in views {
        match labels.iter_mut().find(|(l, _)| *l == v.label) {
            Some((_, n)) => *n += 1,
            None => labels.push((&v.label, 1)),
        }
    }
    let called: Vec<String> = labels.iter().map(|(l, n)| format!("\"{l}\" in {n}")).collect();
    lines.push(format!("The phone's object detector boxed it {hits} times; in these crops it called it {}.", called.join(", ")));
    lines.push(format!("It is roughly {range_m:.0} m from the camera (a guess from its box size and bearings)."));
    if let Some(w) = wanted {
        lines.push(looking_for(w));
    }
    lines.push(format!("Views: {} crops.", views.len()));
    (FAR_SYSTEM_PROMPT.to_string(), lines.join("\n"))
}

fn azimuths(views: &[View]) -> String {
    views.iter().map(|v| format!("{:.0}", v.azimuth_deg)).collect::<Vec<_>>().join(", ")
}

impl From<&View> for ViewRef {
    fn from(v: &View) -> ViewRef {
        ViewRef { frame_timestamp_s: v.frame_timestamp_s, box_norm: v.box_norm, azimuth_deg: v.azimuth_deg, quality: v.quality }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    pub fn reply(label: &str, confidence: f32) -> String {
        serde_json::json!({
            "label": label, "confidence": confidence, "material": "stainless steel", "shape": "tall cylinder",
            "texture": "smooth", "size": "20 cm tall", "tactile_features": ["screw lid"], "sits_on": "table",
            "nearby_objects": ["paper cup"]
        })
        .to_string()
    }

    #[test]
    fn a_valid_answer_parses() {
        let r = parse_report(&reply("thermos cup", 0.9)).expect("valid");
        assert_eq!(r.label, "thermos cup");
        assert_eq!(r.sits_on, "table");
        assert!(parse_report(&format!("  {}\n", reply("cup", 0.0))).is_ok());
    }

    #[test]
    fn anything_else_is_an_error() {
        let bad = [
            "".to_string(),
            "thermos cup".to_string(),
            "```json\n{}\n```".to_string(),
            "{\"label\": \"cup\"}".to_string(),
            reply("", 0.5),
            reply("cup", 1.5),
            reply("cup", -0.1),
            reply(&"x".repeat(100), 0.5),
            reply("cup", 0.5).replace("\"confidence\":0.5", "\"confidence\":\"high\""),
            reply("cup", 0.5).replace('}', ",\"extra\":1}"),
            format!("[{}]", reply("cup", 0.5)),
            format!("{} {}", reply("cup", 0.5), reply("cup", 0.5)),
            " ".repeat(MAX_REPLY_BYTES + 1),
        ];
        for text in &bad {
            assert!(parse_report(text).is_err(), "accepted {:?}", &text[..text.len().min(80)]);
        }
    }

    #[test]
    fn the_schema_requires_every_field_the_parser_requires() {
        let schema = object_schema();
        let required: Vec<&str> = schema["required"].as_array().into_iter().flatten().filter_map(|v| v.as_str()).collect();
        let sample: serde_json::Value = serde_json::from_str(&reply("cup", 0.5)).unwrap_or_default();
        let fields: Vec<&str> = sample.as_object().into_iter().flat_map(|o| o.keys().map(String::as_str)).collect();
        assert_eq!(required.len(), fields.len());
        for f in fields {
            assert!(required.contains(&f), "{f}");
            assert!(schema["properties"].get(f).is_some(), "{f}");
        }
        assert_eq!(schema["additionalProperties"], false);
    }
}
