//! The names a URDF defines (links, joints and joint kinds), read with urdf-rs, so configs can
//! be checked by name without building the kinematic model (`src/model`).
//!
//! Implements: the "every joint/frame/link name exists in the URDF" check of `ctl validate`
//! (issue #2, section 3). Coordinate naming follows `lib.rs`: movable joints by URDF name,
//! velocities `<joint>dot`.

use std::collections::{BTreeMap, BTreeSet};

/// Kind of a URDF joint, as far as naming is concerned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum JointKind {
    /// No degree of freedom.
    Fixed,
    /// One degree of freedom (revolute, continuous, prismatic).
    Movable,
    /// A URDF joint type ctl does not model (floating, planar, spherical).
    Unsupported(&'static str),
}

/// Link and joint names of one URDF.
#[derive(Debug, Clone)]
pub(crate) struct UrdfNames {
    /// All link names.
    pub(crate) links: BTreeSet<String>,
    /// Joint names in file order, with their kind.
    pub(crate) joints: Vec<(String, JointKind)>,
    /// Joints by name.
    by_name: BTreeMap<String, JointKind>,
    /// Position limits [lower, upper] of revolute and prismatic joints, rad or m.
    pub(crate) limits: BTreeMap<String, (f64, f64)>,
}

impl UrdfNames {
    /// Parses URDF text. The error is urdf-rs's message.
    pub(crate) fn parse(text: &str) -> Result<Self, String> {
        let robot = urdf_rs::read_from_string(text).map_err(|e| {
            let msg = e.to_string();
            msg.lines().next().unwrap_or("invalid URDF").to_owned()
        })?;
        let links = robot.links.iter().map(|l| l.name.clone()).collect();
        let joints: Vec<(String, JointKind)> = robot
            .joints
            .iter()
            .map(|j| {
                use urdf_rs::JointType as T;
                let kind = match j.joint_type {
                    T::Fixed => JointKind::Fixed,
                    T::Revolute | T::Continuous | T::Prismatic => JointKind::Movable,
                    T::Floating => JointKind::Unsupported("floating"),
                    T::Planar => JointKind::Unsupported("planar"),
                    T::Spherical => JointKind::Unsupported("spherical"),
                };
                (j.name.clone(), kind)
            })
            .collect();
        let by_name = joints.iter().cloned().collect();
        let limits = robot
            .joints
            .iter()
            .filter(|j| {
                matches!(
                    j.joint_type,
                    urdf_rs::JointType::Revolute | urdf_rs::JointType::Prismatic
                )
            })
            .filter(|j| {
                j.limit.lower <= j.limit.upper && (j.limit.lower != 0.0 || j.limit.upper != 0.0)
            })
            .map(|j| (j.name.clone(), (j.limit.lower, j.limit.upper)))
            .collect();
        Ok(Self {
            links,
            joints,
            by_name,
            limits,
        })
    }

    /// Kind of the joint `name`, if the URDF has it.
    pub(crate) fn joint(&self, name: &str) -> Option<JointKind> {
        self.by_name.get(name).copied()
    }

    /// Names of the movable joints, in file order.
    pub(crate) fn movable_joints(&self) -> impl Iterator<Item = &str> + Clone {
        self.joints
            .iter()
            .filter(|(_, k)| *k == JointKind::Movable)
            .map(|(n, _)| n.as_str())
    }

    /// All link names.
    pub(crate) fn link_names(&self) -> impl Iterator<Item = &str> + Clone {
        self.links.iter().map(String::as_str)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const URDF: &str = r#"<robot name="r">
      <link name="a"/><link name="b"/><link name="c"/>
      <joint name="j1" type="revolute"><parent link="a"/><child link="b"/>
        <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
      <joint name="j2" type="fixed"><parent link="b"/><child link="c"/></joint>
    </robot>"#;

    #[test]
    fn lists_links_and_joint_kinds() {
        let n = UrdfNames::parse(URDF).expect("valid URDF");
        assert_eq!(n.link_names().collect::<Vec<_>>(), ["a", "b", "c"]);
        assert_eq!(n.joint("j1"), Some(JointKind::Movable));
        assert_eq!(n.joint("j2"), Some(JointKind::Fixed));
        assert_eq!(n.joint("j3"), None);
        assert_eq!(n.movable_joints().collect::<Vec<_>>(), ["j1"]);
        assert_eq!(n.limits.get("j1"), Some(&(-1.0, 1.0)));
        assert_eq!(n.limits.get("j2"), None);
    }

    #[test]
    fn junk_is_an_error_not_a_panic() {
        assert!(UrdfNames::parse("not xml at all <<<").is_err());
        assert!(UrdfNames::parse("").is_err());
        assert!(UrdfNames::parse("\u{0}\u{1}binary").is_err());
    }
}
