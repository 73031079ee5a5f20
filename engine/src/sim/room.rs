//! The room model: the JSON file format (`fixtures/rooms/*.json`, described field by field in
//! `docs/rooms.md`), its validation, and the resolved room the simulator works on.
//!
//! Room frame: metres, +y up, floor at y = 0, the floor rectangle spans x in [0, size_m[0]] and
//! z in [0, size_m[1]]. Yaw turns about +y; yaw 0 faces -z. A bad file is a [`RoomError`], never a panic.
//!
//! ```
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../fixtures/rooms/L1.json");
//! let room = touvigation::sim::Room::from_json(&std::fs::read_to_string(path)?)?;
//! assert_eq!(room.targets.len(), 6);
//! # Ok(())
//! # }
//! ```

use std::collections::{BTreeMap, BTreeSet};

use glam::{Quat, Vec2, Vec3};
use serde::{Deserialize, Serialize};

use super::geometry::Shape;

pub const ROOM_FORMAT: &str = "touvigation-room";
pub const ROOM_VERSION: u32 = 1;
pub const MAX_OBJECTS: usize = 2000;
pub const MAX_PARTS_PER_OBJECT: usize = 64;
pub const MAX_TEMPLATES: usize = 256;
pub const MAX_TARGETS: usize = 64;
pub const MAX_ID_BYTES: usize = 64;
pub const MAX_TEXT_BYTES: usize = 2048;
/// Rooms larger than this on a side are rejected (the simulator's grid is sized from the room).
pub const MAX_ROOM_SIDE_M: f32 = 100.0;
/// How far a part may stick out of the room box before the file is rejected.
pub const ROOM_TOLERANCE_M: f32 = 0.05;
/// A class name the detector may report must fit the engine's label limit.
pub const MAX_CLASS_BYTES: usize = 64;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RoomError {
    #[error("room JSON is malformed: {0}")]
    Json(String),
    #[error("not a room file: format is {found:?}, expected \"touvigation-room\"")]
    WrongFormat { found: String },
    #[error("room format version {found} is not supported (this build reads version 1)")]
    UnsupportedVersion { found: u32 },
    #[error("{field} is not finite")]
    NonFinite { field: String },
    #[error("{field} is out of range: {detail}")]
    OutOfRange { field: String, detail: String },
    #[error("{field} is too long ({len} > {max} bytes)")]
    TooLong { field: String, len: usize, max: usize },
    #[error("too many {what}: {count} > {max}")]
    TooMany { what: &'static str, count: usize, max: usize },
    #[error("duplicate id {id:?}")]
    DuplicateId { id: String },
    #[error("object {object:?} uses unknown template {template:?}")]
    UnknownTemplate { object: String, template: String },
    #[error("object {object:?} has no parts (give `parts` or a `template` with parts)")]
    NoParts { object: String },
    #[error("{what} is outside the room: {detail}")]
    OutsideRoom { what: String, detail: String },
    #[error("target {target:?} rests on unknown support {support:?}")]
    UnknownSupport { target: String, support: String },
    #[error("target {target:?}: the {label} placed there would intersect {object:?}")]
    TargetCollides { target: String, label: String, object: String },
    #[error("the start position is inside or against {object:?}")]
    StartBlocked { object: String },
    #[error("the room has no targets")]
    NoTargets,
}

// ---------------------------------------------------------------------------------------------
// File format (serde)
// ---------------------------------------------------------------------------------------------

/// The JSON document as written. Every struct rejects unknown fields so a typo is an error.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoomFile {
    pub format: String,
    pub version: u32,
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// Floor rectangle `[x extent, z extent]`, metres.
    pub size_m: [f32; 2],
    pub ceiling_height_m: f32,
    #[serde(default)]
    pub floor: SurfaceSpec,
    #[serde(default)]
    pub walls: SurfaceSpec,
    pub start: StartSpec,
    pub target_object: TargetObjectSpec,
    #[serde(default)]
    pub templates: BTreeMap<String, TemplateSpec>,
    #[serde(default)]
    pub objects: Vec<ObjectSpec>,
    pub targets: Vec<TargetSpec>,
}

/// Material of the floor, ceiling and perimeter walls.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SurfaceSpec {
    #[serde(default)]
    pub material: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reflectivity: Option<f32>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StartSpec {
    /// Floor position `[x, z]`, metres.
    pub position_m: [f32; 2],
    /// Facing: 0 faces -z, positive turns left (counter-clockwise seen from above), degrees.
    pub yaw_deg: f32,
    #[serde(default)]
    pub description: String,
}

/// The object the user is looking for (placed at the chosen target position).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TargetObjectSpec {
    pub label: String,
    /// Detector (COCO) class.
    pub class: String,
    pub radius_m: f32,
    pub height_m: f32,
    #[serde(default)]
    pub material: String,
    #[serde(default)]
    pub color: String,
    #[serde(default)]
    pub surface: String,
    #[serde(default)]
    pub tactile: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reflectivity: Option<f32>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObjectKind {
    /// Walls, pillars: structure.
    Wall,
    /// Tables, chairs, sofas, shelves.
    #[default]
    Furniture,
    /// Things fixed to walls: whiteboards, curtains, doors.
    Fixture,
    /// Small movable things: cups, bottles, books (not walking obstacles by default).
    Object,
}

impl ObjectKind {
    fn default_obstacle(self) -> bool {
        !matches!(self, ObjectKind::Object)
    }
}

/// Shared attributes and parts for several objects (`"template": "folding_chair"`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TemplateSpec {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kind: Option<ObjectKind>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub label: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub class: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub material: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub color: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub surface: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tactile: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reflectivity: Option<f32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub obstacle: Option<bool>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub confusable_classes: Option<Vec<String>>,
    #[serde(default)]
    pub parts: Vec<PartSpec>,
}

/// One object: a pose on the floor plus parts in the object's own frame.
/// Fields given here override the template's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectSpec {
    pub id: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub template: Option<String>,
    /// Object origin in the room frame `[x, y, z]`, metres (usually y = 0, on the floor).
    #[serde(default)]
    pub position_m: [f32; 3],
    #[serde(default)]
    pub yaw_deg: f32,
    /// Parts of one piece of furniture described as several objects share a group name.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub group: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kind: Option<ObjectKind>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub label: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub class: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub material: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub color: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub surface: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tactile: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reflectivity: Option<f32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub obstacle: Option<bool>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub confusable_classes: Option<Vec<String>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub parts: Option<Vec<PartSpec>>,
}

/// A part in its object's frame (x right, y up, z back when the object's yaw is 0).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "shape", rename_all = "snake_case", deny_unknown_fields)]
pub enum PartSpec {
    Box {
        #[serde(default, skip_serializing_if = "Option::is_none")]
        name: Option<String>,
        center_m: [f32; 3],
        size_m: [f32; 3],
        #[serde(default)]
        yaw_deg: f32,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        material: Option<String>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        reflectivity: Option<f32>,
    },
    Cylinder {
        #[serde(default, skip_serializing_if = "Option::is_none")]
        name: Option<String>,
        center_m: [f32; 3],
        radius_m: f32,
        height_m: f32,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        material: Option<String>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        reflectivity: Option<f32>,
    },
}

/// A named place the target object can be put.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TargetSpec {
    pub id: String,
    #[serde(default)]
    pub description: String,
    /// Id of the object it stands on, or `"floor"`.
    pub support: String,
    /// Bottom centre of the target object, room frame, metres.
    pub position_m: [f32; 3],
}

// ---------------------------------------------------------------------------------------------
// Resolved room
// ---------------------------------------------------------------------------------------------

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Surface {
    pub material: String,
    pub reflectivity: f32,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StartPose {
    pub position_m: Vec2,
    pub yaw_rad: f32,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TargetObject {
    pub label: String,
    pub class: String,
    pub radius_m: f32,
    pub height_m: f32,
    pub material: String,
    pub color: String,
    pub surface: String,
    pub tactile: String,
    pub reflectivity: f32,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Part {
    pub name: Option<String>,
    /// In the room frame.
    pub shape: Shape,
    pub material: String,
    pub reflectivity: f32,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RoomObject {
    pub id: String,
    pub kind: ObjectKind,
    pub label: String,
    /// Detector class; `None` for things a COCO detector has no name for (walls, whiteboards).
    pub class: Option<String>,
    pub material: String,
    pub color: String,
    pub surface: String,
    pub tactile: String,
    pub obstacle: bool,
    pub group: Option<String>,
    pub confusable_classes: Vec<String>,
    pub parts: Vec<Part>,
}

impl RoomObject {
    pub fn bounds(&self) -> super::geometry::Bounds {
        self.parts.iter().fold(super::geometry::Bounds::EMPTY, |b, p| b.union(p.shape.bounds()))
    }
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Target {
    pub id: String,
    pub description: String,
    pub support: String,
    /// Bottom centre of the target object, room frame.
    pub position_m: Vec3,
}

/// A validated room.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Room {
    pub name: String,
    pub description: String,
    pub size_m: Vec2,
    pub ceiling_height_m: f32,
    pub floor: Surface,
    pub walls: Surface,
    pub start: StartPose,
    pub target_object: TargetObject,
    pub objects: Vec<RoomObject>,
    pub targets: Vec<Target>,
}

impl Room {
    /// Parse and validate a room file.
    pub fn from_json(text: &str) -> Result<Room, RoomError> {
        let file: RoomFile = serde_json::from_str(text).map_err(|e| RoomError::Json(e.to_string()))?;
        Room::from_file(&file)
    }

    /// Validate an already parsed room file.
    pub fn from_file(file: &RoomFile) -> Result<Room, RoomError> {
        resolve(file)
    }

    /// Target by its 1-based number (as the CLI and the paper count them).
    pub fn target(&self, number: usize) -> Option<&Target> {
        number.checked_sub(1).and_then(|i| self.targets.get(i))
    }

    pub fn object(&self, id: &str) -> Option<&RoomObject> {
        self.objects.iter().find(|o| o.id == id)
    }

    /// The target object's solid when it stands at `target`.
    pub fn target_shape(&self, target: &Target) -> Shape {
        let h = self.target_object.height_m;
        Shape::Cylinder {
            center_m: target.position_m + Vec3::new(0.0, h * 0.5, 0.0),
            radius_m: self.target_object.radius_m,
            half_height_m: h * 0.5,
        }
    }

    /// Horizontal distance from floor point `p` to the nearest walking obstacle or wall.
    pub fn clearance_m(&self, p: Vec2) -> f32 {
        let walls = p.x.min(p.y).min(self.size_m.x - p.x).min(self.size_m.y - p.y);
        self.obstacle_parts().map(|s| s.footprint_distance(p)).fold(walls, f32::min)
    }

    /// Shapes that block walking: parts of obstacle objects that reach into the body's height band.
    pub fn obstacle_parts(&self) -> impl Iterator<Item = &Shape> + '_ {
        self.objects.iter().filter(|o| o.obstacle).flat_map(|o| o.parts.iter()).map(|p| &p.shape).filter(|s| {
            let (lo, hi) = s.y_range();
            hi > OBSTACLE_MIN_HEIGHT_M && lo < OBSTACLE_MAX_HEIGHT_M
        })
    }
}

/// Parts entirely below this height (rugs, cables) do not block walking.
pub const OBSTACLE_MIN_HEIGHT_M: f32 = 0.03;
/// Parts entirely above this height (lamps, high shelves) do not block walking.
pub const OBSTACLE_MAX_HEIGHT_M: f32 = 1.9;

/// Default LiDAR reflectivity (0..1) by material keyword; the first keyword found wins.
pub fn default_reflectivity(material: &str) -> f32 {
    const TABLE: &[(&str, f32)] = &[
        ("black leather", 0.08),
        ("leather", 0.15),
        ("glass", 0.10),
        ("mirror", 0.05),
        ("black", 0.15),
        ("felt", 0.30),
        ("carpet", 0.30),
        ("fabric", 0.40),
        ("curtain", 0.40),
        ("stainless", 0.45),
        ("white metal", 0.80),
        ("whiteboard", 0.75),
        ("paint", 0.80),
        ("drywall", 0.80),
        ("plaster", 0.80),
        ("metal", 0.55),
        ("ceramic", 0.70),
        ("plastic", 0.50),
        ("laminate", 0.60),
        ("wood", 0.50),
    ];
    let m = material.to_ascii_lowercase();
    TABLE.iter().find(|(k, _)| m.contains(k)).map(|(_, r)| *r).unwrap_or(0.5)
}

// ---------------------------------------------------------------------------------------------
// Validation
// ---------------------------------------------------------------------------------------------

fn finite(field: impl Into<String>, values: &[f32]) -> Result<(), RoomError> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(RoomError::NonFinite { field: field.into() })
    }
}

fn range(field: impl Into<String>, v: f32, lo: f32, hi: f32) -> Result<(), RoomError> {
    let field = field.into();
    finite(field.clone(), &[v])?;
    if v < lo || v > hi {
        return Err(RoomError::OutOfRange { field, detail: format!("{v} is not in [{lo}, {hi}]") });
    }
    Ok(())
}

fn text(field: impl Into<String>, s: &str, max: usize) -> Result<(), RoomError> {
    if s.len() > max {
        return Err(RoomError::TooLong { field: field.into(), len: s.len(), max });
    }
    Ok(())
}

fn id_text(field: impl Into<String>, s: &str) -> Result<(), RoomError> {
    let field = field.into();
    if s.is_empty() {
        return Err(RoomError::OutOfRange { field, detail: "empty id".into() });
    }
    text(field, s, MAX_ID_BYTES)
}

fn reflectivity(field: impl Into<String>, given: Option<f32>, material: &str) -> Result<f32, RoomError> {
    match given {
        Some(r) => {
            range(field, r, 0.0, 1.0)?;
            Ok(r)
        }
        None => Ok(default_reflectivity(material)),
    }
}

fn count(what: &'static str, n: usize, max: usize) -> Result<(), RoomError> {
    if n > max {
        return Err(RoomError::TooMany { what, count: n, max });
    }
    Ok(())
}

fn resolve(file: &RoomFile) -> Result<Room, RoomError> {
    if file.format != ROOM_FORMAT {
        return Err(RoomError::WrongFormat { found: file.format.clone() });
    }
    if file.version != ROOM_VERSION {
        return Err(RoomError::UnsupportedVersion { found: file.version });
    }
    text("name", &file.name, MAX_ID_BYTES)?;
    text("description", &file.description, MAX_TEXT_BYTES)?;
    range("size_m[0]", file.size_m[0], 1.0, MAX_ROOM_SIDE_M)?;
    range("size_m[1]", file.size_m[1], 1.0, MAX_ROOM_SIDE_M)?;
    range("ceiling_height_m", file.ceiling_height_m, 2.0, 10.0)?;
    count("objects", file.objects.len(), MAX_OBJECTS)?;
    count("templates", file.templates.len(), MAX_TEMPLATES)?;
    count("targets", file.targets.len(), MAX_TARGETS)?;
    let size = Vec2::from_array(file.size_m);
    let ceiling = file.ceiling_height_m;

    let floor = surface("floor", &file.floor, "carpet")?;
    let walls = surface("walls", &file.walls, "painted drywall")?;
    let target_object = target_object(&file.target_object)?;

    let mut ids = BTreeSet::new();
    ids.insert("floor".to_string());
    let mut objects = Vec::with_capacity(file.objects.len());
    for spec in &file.objects {
        id_text("objects[].id", &spec.id)?;
        if !ids.insert(spec.id.clone()) {
            return Err(RoomError::DuplicateId { id: spec.id.clone() });
        }
        let object = resolve_object(spec, &file.templates)?;
        for part in &object.parts {
            inside_room(&format!("object {:?}", object.id), &part.shape, size, ceiling)?;
        }
        objects.push(object);
    }

    let start = resolve_start(&file.start, size)?;
    let mut room = Room {
        name: file.name.clone(),
        description: file.description.clone(),
        size_m: size,
        ceiling_height_m: ceiling,
        floor,
        walls,
        start,
        target_object,
        objects,
        targets: Vec::new(),
    };
    check_start(&room)?;

    if file.targets.is_empty() {
        return Err(RoomError::NoTargets);
    }
    let mut target_ids = BTreeSet::new();
    for spec in &file.targets {
        id_text("targets[].id", &spec.id)?;
        if !target_ids.insert(spec.id.clone()) {
            return Err(RoomError::DuplicateId { id: spec.id.clone() });
        }
        let target = resolve_target(spec, &room)?;
        room.targets.push(target);
    }
    Ok(room)
}

fn surface(field: &str, spec: &SurfaceSpec, default_material: &str) -> Result<Surface, RoomError> {
    text(format!("{field}.material"), &spec.material, MAX_TEXT_BYTES)?;
    let material = if spec.material.is_empty() { default_material.to_string() } else { spec.material.clone() };
    let reflectivity = reflectivity(format!("{field}.reflectivity"), spec.reflectivity, &material)?;
    Ok(Surface { material, reflectivity })
}

fn target_object(spec: &TargetObjectSpec) -> Result<TargetObject, RoomError> {
    text("target_object.label", &spec.label, MAX_TEXT_BYTES)?;
    id_text("target_object.class", &spec.class)?;
    text("target_object.class", &spec.class, MAX_CLASS_BYTES)?;
    for (f, s) in [("material", &spec.material), ("color", &spec.color), ("surface", &spec.surface), ("tactile", &spec.tactile)] {
        text(format!("target_object.{f}"), s, MAX_TEXT_BYTES)?;
    }
    range("target_object.radius_m", spec.radius_m, 0.01, 0.3)?;
    range("target_object.height_m", spec.height_m, 0.02, 0.6)?;
    Ok(TargetObject {
        label: spec.label.clone(),
        class: spec.class.clone(),
        radius_m: spec.radius_m,
        height_m: spec.height_m,
        material: spec.material.clone(),
        color: spec.color.clone(),
        surface: spec.surface.clone(),
        tactile: spec.tactile.clone(),
        reflectivity: reflectivity("target_object.reflectivity", spec.reflectivity, &spec.material)?,
    })
}

fn pick(own: &Option<String>, template: Option<&Option<String>>) -> Option<String> {
    own.clone().or_else(|| template.and_then(|t| t.clone()))
}

fn resolve_object(spec: &ObjectSpec, templates: &BTreeMap<String, TemplateSpec>) -> Result<RoomObject, RoomError> {
    let tpl = match &spec.template {
        Some(name) => Some(templates.get(name).ok_or_else(|| RoomError::UnknownTemplate {
            object: spec.id.clone(),
            template: name.clone(),
        })?),
        None => None,
    };
    let field = |f: &str| format!("object {:?} {f}", spec.id);
    finite(field("position_m"), &spec.position_m)?;
    finite(field("yaw_deg"), &[spec.yaw_deg])?;
    let kind = spec.kind.or(tpl.and_then(|t| t.kind)).unwrap_or_default();
    let label = pick(&spec.label, tpl.map(|t| &t.label)).unwrap_or_else(|| spec.id.clone());
    let class = pick(&spec.class, tpl.map(|t| &t.class)).filter(|c| !c.is_empty());
    let material = pick(&spec.material, tpl.map(|t| &t.material)).unwrap_or_default();
    let color = pick(&spec.color, tpl.map(|t| &t.color)).unwrap_or_default();
    let surface = pick(&spec.surface, tpl.map(|t| &t.surface)).unwrap_or_default();
    let tactile = pick(&spec.tactile, tpl.map(|t| &t.tactile)).unwrap_or_default();
    for (f, s) in [("label", &label), ("material", &material), ("color", &color), ("surface", &surface), ("tactile", &tactile)] {
        text(field(f), s, MAX_TEXT_BYTES)?;
    }
    if let Some(c) = &class {
        text(field("class"), c, MAX_CLASS_BYTES)?;
    }
    if let Some(g) = &spec.group {
        text(field("group"), g, MAX_ID_BYTES)?;
    }
    let confusable_classes = spec
        .confusable_classes
        .clone()
        .or_else(|| tpl.and_then(|t| t.confusable_classes.clone()))
        .unwrap_or_default();
    count("confusable classes", confusable_classes.len(), 16)?;
    for c in &confusable_classes {
        id_text(field("confusable_classes[]"), c)?;
    }
    let object_reflectivity = spec.reflectivity.or(tpl.and_then(|t| t.reflectivity));
    let obstacle = spec.obstacle.or(tpl.and_then(|t| t.obstacle)).unwrap_or(kind.default_obstacle());
    let part_specs: &[PartSpec] = match (&spec.parts, tpl) {
        (Some(p), _) => p,
        (None, Some(t)) => &t.parts,
        (None, None) => &[],
    };
    if part_specs.is_empty() {
        return Err(RoomError::NoParts { object: spec.id.clone() });
    }
    count("parts in one object", part_specs.len(), MAX_PARTS_PER_OBJECT)?;
    let origin = Vec3::from_array(spec.position_m);
    let yaw = spec.yaw_deg.to_radians();
    let rot = Quat::from_rotation_y(yaw);
    let mut parts = Vec::with_capacity(part_specs.len());
    for (i, ps) in part_specs.iter().enumerate() {
        let pf = |f: &str| format!("object {:?} parts[{i}].{f}", spec.id);
        let (name, part_material, part_reflectivity, shape) = match ps {
            PartSpec::Box { name, center_m, size_m, yaw_deg, material, reflectivity } => {
                finite(pf("center_m"), center_m)?;
                finite(pf("yaw_deg"), &[*yaw_deg])?;
                for (k, s) in size_m.iter().enumerate() {
                    range(pf(&format!("size_m[{k}]")), *s, 0.001, MAX_ROOM_SIDE_M)?;
                }
                let shape = Shape::Box {
                    center_m: origin + rot * Vec3::from_array(*center_m),
                    half_extents_m: Vec3::from_array(*size_m) * 0.5,
                    yaw_rad: yaw + yaw_deg.to_radians(),
                };
                (name, material, reflectivity, shape)
            }
            PartSpec::Cylinder { name, center_m, radius_m, height_m, material, reflectivity } => {
                finite(pf("center_m"), center_m)?;
                range(pf("radius_m"), *radius_m, 0.001, MAX_ROOM_SIDE_M)?;
                range(pf("height_m"), *height_m, 0.001, 10.0)?;
                let shape = Shape::Cylinder {
                    center_m: origin + rot * Vec3::from_array(*center_m),
                    radius_m: *radius_m,
                    half_height_m: height_m * 0.5,
                };
                (name, material, reflectivity, shape)
            }
        };
        if let Some(n) = name {
            text(pf("name"), n, MAX_ID_BYTES)?;
        }
        let material = part_material.clone().unwrap_or_else(|| material.clone());
        text(pf("material"), &material, MAX_TEXT_BYTES)?;
        let r = match part_reflectivity.or(if part_material.is_some() { None } else { object_reflectivity }) {
            Some(r) => reflectivity(pf("reflectivity"), Some(r), &material)?,
            None => default_reflectivity(&material),
        };
        parts.push(Part { name: name.clone(), shape, material, reflectivity: r });
    }
    Ok(RoomObject {
        id: spec.id.clone(),
        kind,
        label,
        class,
        material,
        color,
        surface,
        tactile,
        obstacle,
        group: spec.group.clone(),
        confusable_classes,
        parts,
    })
}

fn inside_room(what: &str, shape: &Shape, size: Vec2, ceiling: f32) -> Result<(), RoomError> {
    let b = shape.bounds();
    let t = ROOM_TOLERANCE_M;
    let ok = b.min_m.x >= -t
        && b.min_m.z >= -t
        && b.min_m.y >= -t
        && b.max_m.x <= size.x + t
        && b.max_m.z <= size.y + t
        && b.max_m.y <= ceiling + t;
    if ok {
        Ok(())
    } else {
        Err(RoomError::OutsideRoom {
            what: what.to_string(),
            detail: format!("bounds {:?}..{:?} leave the {}x{} m room (ceiling {ceiling} m)", b.min_m, b.max_m, size.x, size.y),
        })
    }
}

fn resolve_start(spec: &StartSpec, size: Vec2) -> Result<StartPose, RoomError> {
    finite("start.position_m", &spec.position_m)?;
    range("start.yaw_deg", spec.yaw_deg, -720.0, 720.0)?;
    text("start.description", &spec.description, MAX_TEXT_BYTES)?;
    let p = Vec2::from_array(spec.position_m);
    if p.x <= 0.0 || p.y <= 0.0 || p.x >= size.x || p.y >= size.y {
        return Err(RoomError::OutsideRoom { what: "start".into(), detail: format!("{p:?}") });
    }
    Ok(StartPose { position_m: p, yaw_rad: super::geometry::wrap_angle(spec.yaw_deg.to_radians()) })
}

/// The start must leave room for a body: nothing within this distance.
pub const START_MIN_CLEARANCE_M: f32 = 0.25;

fn check_start(room: &Room) -> Result<(), RoomError> {
    let p = room.start.position_m;
    let walls = p.x.min(p.y).min(room.size_m.x - p.x).min(room.size_m.y - p.y);
    if walls < START_MIN_CLEARANCE_M {
        return Err(RoomError::StartBlocked { object: "wall".into() });
    }
    for o in room.objects.iter().filter(|o| o.obstacle) {
        for part in &o.parts {
            let (lo, hi) = part.shape.y_range();
            if hi > OBSTACLE_MIN_HEIGHT_M && lo < OBSTACLE_MAX_HEIGHT_M && part.shape.footprint_distance(p) < START_MIN_CLEARANCE_M {
                return Err(RoomError::StartBlocked { object: o.id.clone() });
            }
        }
    }
    Ok(())
}

fn resolve_target(spec: &TargetSpec, room: &Room) -> Result<Target, RoomError> {
    let field = |f: &str| format!("target {:?} {f}", spec.id);
    finite(field("position_m"), &spec.position_m)?;
    text(field("description"), &spec.description, MAX_TEXT_BYTES)?;
    id_text(field("support"), &spec.support)?;
    if spec.support != "floor" && room.object(&spec.support).is_none() {
        return Err(RoomError::UnknownSupport { target: spec.id.clone(), support: spec.support.clone() });
    }
    let target = Target {
        id: spec.id.clone(),
        description: spec.description.clone(),
        support: spec.support.clone(),
        position_m: Vec3::from_array(spec.position_m),
    };
    let shape = room.target_shape(&target);
    inside_room(&format!("target {:?}", spec.id), &shape, room.size_m, room.ceiling_height_m)?;
    // The object must rest in free space: shrink it a little (it may touch its support).
    let probe = match shape {
        Shape::Cylinder { center_m, radius_m, half_height_m } => Shape::Cylinder {
            center_m: center_m + Vec3::new(0.0, 0.004, 0.0),
            radius_m: (radius_m - 0.002).max(0.001),
            half_height_m: (half_height_m - 0.003).max(0.001),
        },
        other => other,
    };
    if probe.bounds().min_m.y < -ROOM_TOLERANCE_M {
        return Err(RoomError::OutsideRoom { what: field("position_m"), detail: "below the floor".into() });
    }
    for o in &room.objects {
        if o.parts.iter().any(|p| p.shape.intersects(&probe)) {
            return Err(RoomError::TargetCollides {
                target: spec.id.clone(),
                label: room.target_object.label.clone(),
                object: o.id.clone(),
            });
        }
    }
    Ok(target)
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn tiny_room_json() -> String {
        r#"{
          "format": "touvigation-room", "version": 1, "name": "tiny",
          "size_m": [4.0, 5.0], "ceiling_height_m": 2.5,
          "start": {"position_m": [2.0, 4.0], "yaw_deg": 0},
          "target_object": {"label": "thermos cup", "class": "cup", "radius_m": 0.04, "height_m": 0.2},
          "templates": {"table": {"label": "table", "class": "dining table", "material": "wood",
             "parts": [{"shape": "box", "name": "top", "center_m": [0, 0.72, 0], "size_m": [1.2, 0.04, 0.6]}]}},
          "objects": [{"id": "t1", "template": "table", "position_m": [2.0, 0, 1.5], "yaw_deg": 90}],
          "targets": [{"id": "T1", "support": "t1", "position_m": [2.0, 0.74, 1.5]}]
        }"#
        .to_string()
    }

    #[test]
    fn tiny_room_resolves_with_template_and_yaw() {
        let room = Room::from_json(&tiny_room_json()).unwrap();
        let t = room.object("t1").unwrap();
        assert_eq!(t.class.as_deref(), Some("dining table"));
        let b = t.bounds();
        // Turned 90 degrees: 0.6 wide in x, 1.2 in z.
        assert!((b.max_m.x - b.min_m.x - 0.6).abs() < 1e-4, "{b:?}");
        assert!((b.max_m.z - b.min_m.z - 1.2).abs() < 1e-4, "{b:?}");
        assert_eq!(t.parts[0].reflectivity, default_reflectivity("wood"));
        assert!(room.target(1).is_some() && room.target(0).is_none() && room.target(2).is_none());
    }

    #[test]
    fn bad_rooms_are_typed_errors() {
        let good = tiny_room_json();
        type Check = fn(&RoomError) -> bool;
        let cases: Vec<(String, Check)> = vec![
            ("{".into(), |e| matches!(e, RoomError::Json(_))),
            ("[]".into(), |e| matches!(e, RoomError::Json(_))),
            (good.replace("\"version\": 1", "\"version\": 9"), |e| matches!(e, RoomError::UnsupportedVersion { found: 9 })),
            (good.replace("touvigation-room", "other"), |e| matches!(e, RoomError::WrongFormat { .. })),
            (good.replace("\"size_m\": [4.0, 5.0]", "\"size_m\": [-4.0, 5.0]"), |e| matches!(e, RoomError::OutOfRange { .. })),
            (good.replace("\"template\": \"table\"", "\"template\": \"nope\""), |e| matches!(e, RoomError::UnknownTemplate { .. })),
            (good.replace("\"support\": \"t1\"", "\"support\": \"t9\""), |e| matches!(e, RoomError::UnknownSupport { .. })),
            (good.replace("[2.0, 0.74, 1.5]", "[2.0, 0.70, 1.5]"), |e| matches!(e, RoomError::TargetCollides { .. })),
            (good.replace("[2.0, 0.74, 1.5]", "[9.0, 0.74, 1.5]"), |e| matches!(e, RoomError::OutsideRoom { .. })),
            (good.replace("\"position_m\": [2.0, 4.0]", "\"position_m\": [2.0, 1.5]"), |e| matches!(e, RoomError::StartBlocked { .. })),
            (good.replace("\"name\": \"tiny\"", "\"name\": \"tiny\", \"colour\": 3"), |e| matches!(e, RoomError::Json(_))),
            (good.replace("\"shape\": \"box\"", "\"shape\": \"sphere\""), |e| matches!(e, RoomError::Json(_))),
            (good.replace("\"name\": \"top\",", "\"name\": \"top\", \"radius_m\": 1,"), |e| matches!(e, RoomError::Json(_))),
            (good.replace("\"id\": \"T1\"", "\"id\": \"\""), |e| matches!(e, RoomError::OutOfRange { .. })),
            (good.replace("[{\"id\": \"T1\", \"support\": \"t1\", \"position_m\": [2.0, 0.74, 1.5]}]", "[]"), |e| matches!(e, RoomError::NoTargets)),
            (good.replace("\"radius_m\": 0.04", "\"radius_m\": 1e39"), |e| matches!(e, RoomError::Json(_) | RoomError::NonFinite { .. } | RoomError::OutOfRange { .. })),
        ];
        for (i, (json, check)) in cases.iter().enumerate() {
            assert_ne!(json, &good, "case {i} did not change the file");
            match Room::from_json(json) {
                Ok(_) => panic!("case {i} was accepted"),
                Err(e) => assert!(check(&e), "case {i}: unexpected error {e}"),
            }
        }
    }
}
