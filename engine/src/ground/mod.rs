//! Grounding (paper 4.2): flickering 2D detector boxes become persistent 3D entities; multi-view
//! voting with an optional vision LLM names them; the one the user asked for is confirmed and
//! locked as a world-frame box that needs no further detection.
//!
//! - [`extract`]: a box's depth pixels to a world box (`S_real`, `H_real`, distance);
//! - [`associate`]: boxes to entities by projected screen-space AABB overlap;
//! - [`entity`]: one object's evidence;
//! - [`vote`]: view quality, azimuth bins, fusion `S(L)`;
//! - [`llm`]: the LLM request and the strict parse of its answer;
//! - [`vocab`]: names, synonyms, size priors and tactile descriptions of everyday objects;
//! - [`sighting`]: boxes of what may be the object that the depth cannot place yet;
//! - [`verify`]: depth evidence that the locked object is no longer there;
//! - [`stage`]: the stage that ties them together.

pub mod associate;
pub mod entity;
pub mod extract;
pub mod llm;
pub mod sighting;
pub mod stage;
pub mod verify;
pub mod vocab;
pub mod vote;

pub use entity::{Entity, EntityStatus};
pub use llm::{object_schema, parse_report, schema_json, LlmRequest, ObjectReport, OBJECT_SCHEMA_NAME};
pub use stage::{Confirmation, EntitySnapshot, GroundEvent, GroundSnapshot, GroundStage, Support};
pub use vocab::{Match, Wanted};

#[cfg(test)]
mod tests;
