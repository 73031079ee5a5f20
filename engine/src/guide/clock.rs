//! Clock directions: the signed horizontal angle from where the user faces to where they
//! should go, spoken as a clock hour (12 ahead, 3 right, 9 left, 6 behind).

use glam::{Quat, Vec2, Vec3};

/// Half of the "straight ahead" sector: a direction within this of the facing is 12 o'clock.
pub const AHEAD_HALF_DEG: f32 = 15.0;
/// Once the user is told to go straight, a turn is asked for only beyond this (body sway while
/// walking is ±5-10 degrees; a 5 degree band stops it from toggling).
pub const AHEAD_EXIT_DEG: f32 = 20.0;

/// The user's horizontal facing (world x, z) from a chest camera: the camera's forward (-z)
/// projected onto the floor. A camera pointing straight down has no facing; then its up axis
/// (+y, which points forward when the phone is tilted down) stands in.
pub fn facing(orientation: Quat) -> Option<Vec2> {
    let forward = orientation * Vec3::NEG_Z;
    let up = orientation * Vec3::Y;
    let f = Vec2::new(forward.x, forward.z);
    let u = Vec2::new(up.x, up.z);
    if f.length() > 0.2 {
        Some(f.normalize())
    } else if u.length() > 0.2 {
        Some(u.normalize())
    } else {
        None
    }
}

/// Signed angle (degrees) from `facing` to `direction`, positive clockwise seen from above, i.e.
/// to the user's right. World frame: +x right, -z forward at start, +y up; seen from above with
/// -z up on the page, turning right takes -z toward +x.
pub fn signed_angle_deg(facing: Vec2, direction: Vec2) -> f32 {
    let (f, d) = (facing.normalize_or_zero(), direction.normalize_or_zero());
    // cross (f x d) in the x-z plane: f.x * d.z - f.z * d.x is positive for a right turn here
    // because +z points toward the viewer (down the page).
    let cross = f.x * d.y - f.y * d.x;
    let dot = f.dot(d);
    cross.atan2(dot).to_degrees()
}

/// Clock hour 1..=12 for a signed angle; 30 degree sectors centred on each hour.
pub fn clock_hour(angle_deg: f32) -> u8 {
    if !angle_deg.is_finite() {
        return 12;
    }
    let hour = (angle_deg / 30.0).round() as i32;
    (hour.rem_euclid(12)) as u8 + if hour.rem_euclid(12) == 0 { 12 } else { 0 }
}

/// Whether a direction counts as straight ahead, with hysteresis: `was_ahead` widens the sector.
pub fn is_ahead(angle_deg: f32, was_ahead: bool) -> bool {
    angle_deg.abs() < if was_ahead { AHEAD_EXIT_DEG } else { AHEAD_HALF_DEG }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn right_is_three_oclock_and_left_nine() {
        let ahead = Vec2::new(0.0, -1.0); // facing -z
        assert!((signed_angle_deg(ahead, Vec2::new(1.0, 0.0)) - 90.0).abs() < 1e-4, "+x is to the right");
        assert_eq!(clock_hour(signed_angle_deg(ahead, Vec2::new(1.0, 0.0))), 3);
        assert_eq!(clock_hour(signed_angle_deg(ahead, Vec2::new(-1.0, 0.0))), 9);
        assert_eq!(clock_hour(signed_angle_deg(ahead, Vec2::new(0.0, 1.0))), 6);
        assert_eq!(clock_hour(10.0), 12);
        assert_eq!(clock_hour(-14.0), 12);
        assert_eq!(clock_hour(16.0), 1);
        assert_eq!(clock_hour(-50.0), 10);
        assert_eq!(clock_hour(f32::NAN), 12);
    }

    #[test]
    fn facing_from_the_camera() {
        assert_eq!(facing(Quat::IDENTITY), Some(Vec2::new(0.0, -1.0)));
        // Turned 90 degrees right (yaw -90 about +y): faces +x.
        let f = facing(Quat::from_rotation_y(-std::f32::consts::FRAC_PI_2)).unwrap_or(Vec2::ZERO);
        assert!((f - Vec2::new(1.0, 0.0)).length() < 1e-5);
        // Pointing at the floor, tilted forward: the up axis gives the facing.
        let down = Quat::from_rotation_x(-std::f32::consts::FRAC_PI_2);
        assert!(facing(down).is_some_and(|f| (f - Vec2::new(0.0, -1.0)).length() < 1e-5));
    }

    #[test]
    fn sway_does_not_toggle_ahead() {
        assert!(is_ahead(17.0, true));
        assert!(!is_ahead(17.0, false));
        assert!(!is_ahead(21.0, true));
    }
}
