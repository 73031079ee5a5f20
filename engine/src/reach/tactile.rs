//! The touch route (large to small tactile anchors: the table edge, then the cup's place
//! relative to it) and the tactile description of the target. From the LLM when it answered
//! (its identification answer already describes the object; a touch-route request adds the
//! anchors), else from the map (the surface under the target) and the built-in knowledge base,
//! said to be generic.

use glam::{IVec3, Vec2, Vec3};
use serde::{Deserialize, Serialize};

use crate::ground::llm::ReplyError;
use crate::ground::vocab::Wanted;
use crate::ground::ObjectReport;
use crate::input::TargetBox;
use crate::map::{voxel_of, Occupancy, VoxelMap, VOXEL_M};

pub const TOUCH_ROUTE_SCHEMA_NAME: &str = "touvigation_touch_route_v1";
const MAX_ITEMS: usize = 8;
const MAX_TEXT: usize = 200;
/// How far the surface under the target is followed toward the user to find its edge.
const MAX_EDGE_SEARCH_M: f32 = 1.2;

/// What the user hears to find the object by touch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TouchRoute {
    /// Anchors from large to small ("the table edge", "the thermos cup").
    pub anchors: Vec<String>,
    /// Where the object is relative to the last large anchor ("two palms in from the edge").
    pub relation: String,
    pub nearby: Vec<String>,
    /// The tactile description, one sentence.
    pub description: String,
    /// Built in rather than from the LLM.
    pub generic: bool,
}

/// The LLM's touch-route answer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TouchRouteReport {
    pub anchors: Vec<String>,
    pub object_position: String,
    pub nearby_objects: Vec<String>,
    pub material: String,
    pub shape: String,
    pub texture: String,
    pub size: String,
    pub tactile_features: Vec<String>,
}

pub fn touch_route_schema() -> serde_json::Value {
    let s = |d: &str| serde_json::json!({ "type": "string", "description": d });
    let list = |d: &str| serde_json::json!({ "type": "array", "items": { "type": "string" }, "description": d });
    serde_json::json!({
        "type": "object",
        "additionalProperties": false,
        "required": ["anchors", "object_position", "nearby_objects", "material", "shape", "texture", "size", "tactile_features"],
        "properties": {
            "anchors": list("touch landmarks from large to small, e.g. ['the table edge', 'the cup']"),
            "object_position": s("where the object is relative to the last large landmark, in palms or hand widths"),
            "nearby_objects": list("objects the hand may touch on the way, to expect and not mistake for the target"),
            "material": s("what the target is made of"),
            "shape": s("its shape as a hand feels it"),
            "texture": s("its surface texture"),
            "size": s("its size in everyday terms"),
            "tactile_features": list("features that tell it apart by touch")
        }
    })
}

/// Strict parse, as for identification answers.
pub fn parse_touch_route(text: &str) -> Result<TouchRouteReport, ReplyError> {
    if text.len() > crate::ground::llm::MAX_REPLY_BYTES {
        return Err(ReplyError::TooLong(text.len()));
    }
    let r: TouchRouteReport = serde_json::from_str(text.trim()).map_err(|e| ReplyError::NotJson(e.to_string()))?;
    let long = |s: &String| s.chars().count() > MAX_TEXT;
    if r.anchors.is_empty() || r.anchors.iter().any(|a| a.trim().is_empty()) {
        return Err(ReplyError::Field { field: "anchors", problem: "empty".into() });
    }
    for (field, list) in [("anchors", &r.anchors), ("nearby_objects", &r.nearby_objects), ("tactile_features", &r.tactile_features)] {
        if list.len() > MAX_ITEMS || list.iter().any(long) {
            return Err(ReplyError::Field { field, problem: "too many or too long items".into() });
        }
    }
    for (field, v) in [("object_position", &r.object_position), ("material", &r.material), ("shape", &r.shape), ("texture", &r.texture), ("size", &r.size)] {
        if long(v) {
            return Err(ReplyError::Field { field, problem: "too long".into() });
        }
    }
    Ok(r)
}

impl TouchRoute {
    pub fn from_llm(r: &TouchRouteReport) -> TouchRoute {
        TouchRoute {
            anchors: r.anchors.iter().map(|a| a.trim().to_string()).collect(),
            relation: r.object_position.trim().to_string(),
            nearby: r.nearby_objects.clone(),
            description: describe(&r.size, &r.texture, &r.material, &r.shape, &r.tactile_features),
            generic: false,
        }
    }
}

/// "Tall, smooth, metal cylinder, with a screw lid."
fn describe(size: &str, texture: &str, material: &str, shape: &str, features: &[String]) -> String {
    let words: Vec<&str> = [size, texture, material, shape].into_iter().map(str::trim).filter(|s| !s.is_empty()).collect();
    let mut s = words.join(", ");
    let feats: Vec<&str> = features.iter().map(|f| f.trim()).filter(|f| !f.is_empty()).take(2).collect();
    if !feats.is_empty() {
        if !s.is_empty() {
            s.push_str(", with ");
        }
        s.push_str(&feats.join(" and "));
    }
    capital_sentence(&s)
}

fn capital_sentence(s: &str) -> String {
    let s = s.trim().trim_end_matches('.');
    let mut c = s.chars();
    match c.next() {
        Some(f) => format!("{}{}.", f.to_uppercase(), c.as_str()),
        None => String::new(),
    }
}

/// Where the target stands, for the built-in route.
#[derive(Debug, Clone, Copy)]
pub struct Placement<'a> {
    /// What it stands on, when known ("table").
    pub support: Option<&'a str>,
    pub on_floor: bool,
    /// The user's position (world x, z): the edge nearest them is the one to find.
    pub body_m: Vec2,
    pub voxels: &'a VoxelMap,
}

/// The route without an LLM: the surface under the target (from the voxel map) and how far in
/// from its edge nearest the user the object stands; the description from the LLM's
/// identification answer when there is one, else from the knowledge base.
pub fn offline_route(wanted: &Wanted, target: &TargetBox, at: Placement<'_>, user_height_m: f32, identified: Option<&ObjectReport>) -> TouchRoute {
    let Placement { support, on_floor, body_m, voxels } = at;
    let object = wanted.spoken.clone();
    let (anchors, relation) = if on_floor {
        (vec!["the floor in front of your feet".to_string(), object.clone()], String::new())
    } else {
        let surface = support.map_or_else(|| "the edge of the surface".to_string(), |s| format!("the {s} edge"));
        let relation = match edge_distance_m(target, body_m, voxels) {
            Some(d) if d > 0.03 => {
                let palms = ((d / (super::guide::PALM_RATIO * user_height_m)).round() as u32).max(1);
                format!("about {palms} palm{} in from the edge", if palms == 1 { "" } else { "s" })
            }
            Some(_) => "right at the edge".to_string(),
            None => String::new(),
        };
        (vec![surface, object.clone()], relation)
    };
    let description = match identified {
        Some(r) => describe(&r.size, &r.texture, &r.material, &r.shape, &r.tactile_features),
        None => wanted.concept.map_or_else(String::new, |c| {
            let t = c.tactile;
            capital_sentence(&format!("{}, {}, {}, {}, with {}", t.size, t.texture, t.material, t.shape, t.features))
        }),
    };
    TouchRoute { anchors, relation, nearby: Vec::new(), description, generic: identified.is_none() }
}

/// Distance from the target's side nearest the user to the edge of the surface it stands on,
/// following occupied voxels just under its base toward the user.
fn edge_distance_m(target: &TargetBox, body_m: Vec2, voxels: &VoxelMap) -> Option<f32> {
    let (lo, hi) = (Vec3::from_array(target.min_m), Vec3::from_array(target.max_m));
    let centre = Vec2::new((lo.x + hi.x) * 0.5, (lo.z + hi.z) * 0.5);
    let dir = (body_m - centre).try_normalize()?;
    // Leave the target's own footprint first.
    let half_extent = ((hi.x - lo.x) * dir.x.abs() + (hi.z - lo.z) * dir.y.abs()) * 0.5;
    let y = lo.y - 0.5 * VOXEL_M;
    let occupied_under = |p: Vec2| {
        let v = voxel_of(Vec3::new(p.x, y, p.y));
        (0..3).any(|k| voxels.occupancy(v - IVec3::new(0, k, 0)) == Occupancy::Occupied)
    };
    let step = 0.5 * VOXEL_M;
    let mut d = 0.0;
    let mut seen_surface = false;
    while d <= MAX_EDGE_SEARCH_M {
        let p = centre + dir * (half_extent + d);
        if occupied_under(p) {
            seen_surface = true;
        } else if seen_surface || d > 0.1 {
            return seen_surface.then_some(d);
        }
        d += step;
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    fn report() -> String {
        serde_json::json!({
            "anchors": ["the table edge", "the thermos cup"], "object_position": "two palms in from the edge, slightly left",
            "nearby_objects": ["a paper cup"], "material": "stainless steel", "shape": "tall cylinder", "texture": "smooth",
            "size": "about a hand tall", "tactile_features": ["a screw lid"]
        })
        .to_string()
    }

    #[test]
    fn touch_route_answers_parse_strictly() {
        let r = parse_touch_route(&report()).expect("valid");
        let route = TouchRoute::from_llm(&r);
        assert_eq!(route.anchors, vec!["the table edge", "the thermos cup"]);
        assert_eq!(route.description, "About a hand tall, smooth, stainless steel, tall cylinder, with a screw lid.");
        assert!(!route.generic);
        assert!(parse_touch_route("{}").is_err());
        assert!(parse_touch_route(&report().replace("[\"the table edge\",\"the thermos cup\"]", "[]")).is_err());
        assert!(parse_touch_route(&report().replace('}', ",\"x\":1}")).is_err());
        assert!(parse_touch_route("the table edge").is_err());
        let schema = touch_route_schema();
        assert_eq!(schema["required"].as_array().map(Vec::len), Some(8));
    }

    fn at<'a>(support: Option<&'a str>, on_floor: bool, body_m: Vec2, voxels: &'a VoxelMap) -> Placement<'a> {
        Placement { support, on_floor, body_m, voxels }
    }

    #[test]
    fn offline_routes_use_the_knowledge_base_and_say_so() {
        let voxels = VoxelMap::new();
        let t = TargetBox { label: "thermos".into(), min_m: [0.0, 0.74, 0.0], max_m: [0.07, 0.94, 0.07] };
        let route = offline_route(&Wanted::new("thermos"), &t, at(Some("table"), false, Vec2::new(0.0, 1.0), &voxels), 1.7, None);
        assert_eq!(route.anchors[0], "the table edge");
        assert!(route.generic);
        assert!(route.description.starts_with("About a hand tall, smooth and cool, metal, tall cylinder"), "{}", route.description);
        let floor = offline_route(&Wanted::new("keys"), &t, at(None, true, Vec2::ZERO, &voxels), 1.7, None);
        assert_eq!(floor.anchors[0], "the floor in front of your feet");
    }
}
