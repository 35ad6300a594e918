//! The names of the twin's bodies, as collision reports print them.

use core::fmt;

/// A body of the twin: the robot's links, the gripper, the held cube (these
/// move), and the table, cubes and obstacles of the scene (these stand still).
///
/// A colliding pair is always reported as (moving body, static body).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Body {
    /// A robot link by its index: 0 = `Link_0` (base) .. 6 = `Link_6` (flange).
    Link(u8),
    /// The gripper's palm (its body on the flange).
    Palm,
    /// The finger on the -x side of the flange frame (x is the closing direction).
    FingerLeft,
    /// The finger on the +x side of the flange frame.
    FingerRight,
    /// The cube the gripper holds, by its id.
    HeldCube(u8),
    /// The table.
    Table,
    /// A cube standing on the table, by its id.
    Cube(u8),
    /// An obstacle, by its index in the scene.
    Obstacle(u8),
}

impl Body {
    /// True for the robot's links, the gripper and the held cube.
    pub fn is_moving(&self) -> bool {
        matches!(
            self,
            Self::Link(_) | Self::Palm | Self::FingerLeft | Self::FingerRight | Self::HeldCube(_)
        )
    }

    /// True for the palm and the two fingers.
    pub fn is_gripper(&self) -> bool {
        matches!(self, Self::Palm | Self::FingerLeft | Self::FingerRight)
    }
}

impl fmt::Display for Body {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::Link(k) => write!(f, "Link_{k}"),
            Self::Palm => write!(f, "gripper palm"),
            Self::FingerLeft => write!(f, "gripper left finger"),
            Self::FingerRight => write!(f, "gripper right finger"),
            Self::HeldCube(id) => write!(f, "held cube {id}"),
            Self::Table => write!(f, "table"),
            Self::Cube(id) => write!(f, "cube {id}"),
            Self::Obstacle(i) => write!(f, "obstacle {i}"),
        }
    }
}

/// Serialises as its `Display` text (`"Link_3"`, `"cube 4"`), so a pair prints
/// in JSON as `["Link_3", "obstacle 1"]`.
impl serde::Serialize for Body {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_str(self)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::*;

    #[test]
    fn bodies_print_as_the_reports_name_them() {
        assert_eq!(Body::Link(3).to_string(), "Link_3");
        assert_eq!(Body::Palm.to_string(), "gripper palm");
        assert_eq!(Body::FingerLeft.to_string(), "gripper left finger");
        assert_eq!(Body::HeldCube(2).to_string(), "held cube 2");
        assert_eq!(Body::Cube(4).to_string(), "cube 4");
        assert_eq!(Body::Obstacle(1).to_string(), "obstacle 1");
        assert_eq!(Body::Table.to_string(), "table");
    }

    #[test]
    fn a_pair_serialises_as_two_names() {
        let json = serde_json::to_string(&(Body::Link(3), Body::Obstacle(1))).unwrap();
        assert_eq!(json, r#"["Link_3","obstacle 1"]"#);
    }

    #[test]
    fn only_robot_gripper_and_held_cube_move() {
        assert!(Body::Link(0).is_moving() && Body::HeldCube(1).is_moving() && Body::FingerRight.is_moving());
        assert!(!Body::Table.is_moving() && !Body::Cube(1).is_moving() && !Body::Obstacle(0).is_moving());
        assert!(Body::Palm.is_gripper() && !Body::Link(6).is_gripper());
    }
}
