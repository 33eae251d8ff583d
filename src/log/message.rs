//! Message kinds: what a channel carries, its JSON Schema, and how one message is encoded.
//!
//! A kind (a type implementing [`Message`]) has three parts:
//! - a **layout**, fixed when the channel is registered: coordinate, actuator, contact or frame
//!   names. It is validated once (names unique) and its strings are escaped once;
//! - a **schema** built from the layout, a `serde_json` value with encoding `jsonschema`, so
//!   Foxglove knows every field (plot paths autocomplete) and renders well-known types;
//! - the per-write **data**, a borrowed view (`&[f64]`, `&[Isometry3]`, ...) encoded by hand into
//!   the recorder's reused buffer: a steady-state write allocates nothing.
//!
//! ctl's own kinds: [`Time`] (`ctl.Time`), [`State`] (`ctl.State`), [`NamedValues`]
//! (`ctl.Torques` and others), [`Contacts`] (`ctl.Contacts`), and [`Json`] for any `Serialize`
//! type with a caller-given schema. Foxglove's well-known kinds, with the exact field names of
//! `foxglove/foxglove-sdk:schemas/jsonschema`: [`FrameTransforms`] (`foxglove.FrameTransforms`,
//! drives the 3D panel's URDF layer), [`JointStates`] (`foxglove.JointStates`), [`Log`]
//! (`foxglove.Log`, the Log panel) and [`RobotDescription`] (`foxglove.RobotDescription`).
//!
//! Objects keyed by name (`{"q": {"base_z": 0.9, ...}}`) are used wherever the set of names is
//! fixed, since a Foxglove plot path is then just `/state.q.base_z`. JSON has no NaN: non-finite
//! numbers are written as `null` (omitted in [`JointStates`], where absence means "unknown").

use std::collections::{BTreeMap, HashSet};
use std::marker::PhantomData;

use nalgebra::{Isometry3, Vector3};
use serde::Serialize;
use serde_json::{json, Value};

use super::json::{self, Keys};
use super::LogError;

/// A kind of message: its layout, its JSON Schema, and its encoding.
///
/// Implemented by the kinds of this module. A component with its own signals can use [`Json`]
/// instead of implementing this trait.
pub trait Message {
    /// What is fixed per channel (names), given at registration.
    type Layout;
    /// What is passed per write: a borrowed view of the signal values.
    type Data<'a>
    where
        Self: 'a;

    /// The schema name (e.g. `foxglove.FrameTransforms`); Foxglove renders well-known names.
    fn schema_name(layout: &Self::Layout) -> &str;

    /// The JSON Schema of the encoded messages (a `"type": "object"` schema).
    fn schema(layout: &Self::Layout) -> Value;

    /// Channel metadata (string pairs stored in the MCAP channel record).
    fn channel_metadata(_layout: &Self::Layout) -> BTreeMap<String, String> {
        BTreeMap::new()
    }

    /// Appends the JSON encoding of `data` at time `t_ns` (simulated nanoseconds) to `out`.
    ///
    /// # Errors
    /// [`LogError::Length`] when a slice in `data` does not match the layout.
    fn encode(
        layout: &Self::Layout,
        t_ns: u64,
        data: Self::Data<'_>,
        out: &mut Vec<u8>,
    ) -> Result<(), LogError>;
}

// ------------------------------------------------------------------------------------------------
// names

/// A list of unique names, with their escaped JSON forms.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Names {
    names: Vec<String>,
    keys: Keys,
}

impl Names {
    /// Checks that the names are non-empty strings, each used once.
    ///
    /// # Errors
    /// [`LogError::Layout`] on an empty or repeated name.
    pub fn new<S: AsRef<str>>(names: &[S]) -> Result<Self, LogError> {
        let mut seen = HashSet::with_capacity(names.len());
        for name in names {
            let name = name.as_ref();
            if name.is_empty() {
                return Err(LogError::Layout("empty name".into()));
            }
            if !seen.insert(name) {
                return Err(LogError::Layout(format!("name `{name}` is used twice")));
            }
        }
        Ok(Self {
            names: names.iter().map(|s| s.as_ref().to_owned()).collect(),
            keys: Keys::new(names),
        })
    }

    /// The names, in order.
    pub fn as_slice(&self) -> &[String] {
        &self.names
    }

    /// Number of names.
    pub fn len(&self) -> usize {
        self.names.len()
    }

    /// Whether there are no names.
    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }

    /// The names as a JSON array string (for channel metadata).
    fn to_json_string(&self) -> String {
        Value::from(self.names.clone()).to_string()
    }

    fn check(&self, field: &'static str, found: usize) -> Result<(), LogError> {
        if found == self.len() {
            Ok(())
        } else {
            Err(LogError::Length {
                topic: String::new(),
                field,
                expected: self.len(),
                found,
            })
        }
    }
}

/// Schema of an object with one number per name, all required.
fn number_object(names: &Names, description: &str) -> Value {
    let properties: serde_json::Map<String, Value> = names
        .as_slice()
        .iter()
        .map(|n| (n.clone(), json!({ "type": "number" })))
        .collect();
    json!({
        "type": "object",
        "description": description,
        "properties": properties,
        "required": names.as_slice(),
    })
}

/// Foxglove's `time` schema (`{sec, nsec}`).
fn time_schema(description: &str) -> Value {
    json!({
        "type": "object",
        "title": "time",
        "description": description,
        "properties": {
            "sec": { "type": "integer", "minimum": 0 },
            "nsec": { "type": "integer", "minimum": 0, "maximum": 999_999_999 },
        },
        "required": ["sec", "nsec"],
    })
}

/// Schema of a `{x, y, z}` object.
fn vec3_schema(title: &str, description: &str) -> Value {
    json!({
        "title": title,
        "description": description,
        "type": "object",
        "properties": {
            "x": { "type": "number" },
            "y": { "type": "number" },
            "z": { "type": "number" },
        },
        "required": ["x", "y", "z"],
    })
}

fn xyz(v: &Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

// ------------------------------------------------------------------------------------------------
// ctl.Time

/// `ctl.Time`: `{t, wall, step}`, one per simulation step (`/time`).
#[derive(Debug, Clone, Copy)]
pub struct Time;

/// One `/time` sample. The simulated time is the write's `t`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeSample {
    /// Step counter.
    pub step: u64,
    /// Wall-clock seconds since the run started. Pass a fixed value (e.g. 0) when the log must be
    /// bit-identical across runs.
    pub wall: f64,
}

impl Message for Time {
    type Layout = ();
    type Data<'a> = TimeSample;

    fn schema_name((): &()) -> &str {
        "ctl.Time"
    }

    fn schema((): &()) -> Value {
        json!({
            "title": "ctl.Time",
            "description": "Simulation clock",
            "type": "object",
            "properties": {
                "t": { "type": "number", "description": "simulated time (s)" },
                "wall": { "type": "number", "description": "wall-clock time since start (s)" },
                "step": { "type": "integer", "minimum": 0, "description": "step counter" },
            },
            "required": ["t", "wall", "step"],
        })
    }

    fn encode((): &(), t_ns: u64, data: TimeSample, out: &mut Vec<u8>) -> Result<(), LogError> {
        out.extend_from_slice(b"{\"t\":");
        // Exact for any t below 2^53 ns (104 days).
        json::f64_value(out, t_ns as f64 * 1e-9)?;
        out.extend_from_slice(b",\"wall\":");
        json::f64_value(out, data.wall)?;
        out.extend_from_slice(b",\"step\":");
        json::u64_value(out, data.step)?;
        out.push(b'}');
        Ok(())
    }
}

// ------------------------------------------------------------------------------------------------
// ctl.State

/// `ctl.State`: `{q: {name: value}, v: {name: value}}` (`/state`).
///
/// Plot paths are `/state.q.base_z`, `/state.v.knee_leftdot`. The name lists are also in the
/// channel metadata (`q_names`, `v_names`, JSON arrays) for tools that want them in order.
#[derive(Debug, Clone, Copy)]
pub struct State;

/// Names of the generalized positions and velocities (`base_qw .. base_z`, joints,
/// `base_wx .. base_vz`, `<joint>dot`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StateLayout {
    /// Position names, length nq.
    pub q: Names,
    /// Velocity names, length nv.
    pub v: Names,
}

impl StateLayout {
    /// Builds the layout from the position and velocity names.
    ///
    /// # Errors
    /// [`LogError::Layout`] on an empty or repeated name.
    pub fn new<S: AsRef<str>, T: AsRef<str>>(q: &[S], v: &[T]) -> Result<Self, LogError> {
        Ok(Self {
            q: Names::new(q)?,
            v: Names::new(v)?,
        })
    }
}

/// One `/state` sample: q (nq) and v (nv) in the layout's order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateSample<'a> {
    /// Generalized positions.
    pub q: &'a [f64],
    /// Generalized velocities.
    pub v: &'a [f64],
}

impl Message for State {
    type Layout = StateLayout;
    type Data<'a> = StateSample<'a>;

    fn schema_name(_: &StateLayout) -> &str {
        "ctl.State"
    }

    fn schema(layout: &StateLayout) -> Value {
        json!({
            "title": "ctl.State",
            "description": "Generalized positions and velocities, keyed by coordinate name",
            "type": "object",
            "properties": {
                "q": number_object(&layout.q, "positions (m, rad, quaternion)"),
                "v": number_object(&layout.v, "velocities (m/s, rad/s)"),
            },
            "required": ["q", "v"],
        })
    }

    fn channel_metadata(layout: &StateLayout) -> BTreeMap<String, String> {
        BTreeMap::from([
            ("q_names".to_owned(), layout.q.to_json_string()),
            ("v_names".to_owned(), layout.v.to_json_string()),
        ])
    }

    fn encode(
        layout: &StateLayout,
        _t_ns: u64,
        data: StateSample<'_>,
        out: &mut Vec<u8>,
    ) -> Result<(), LogError> {
        layout.q.check("q", data.q.len())?;
        layout.v.check("v", data.v.len())?;
        out.extend_from_slice(b"{\"q\":");
        json::keyed_f64s(out, &layout.q.keys, data.q)?;
        out.extend_from_slice(b",\"v\":");
        json::keyed_f64s(out, &layout.v.keys, data.v)?;
        out.push(b'}');
        Ok(())
    }
}

// ------------------------------------------------------------------------------------------------
// named values (ctl.Torques, ...)

/// One number per name in a flat object, `{name: value}`: torques (`ctl.Torques` on
/// `/torque/commanded` and `/torque/applied`, keyed by actuator name) or any other named signals.
#[derive(Debug, Clone, Copy)]
pub struct NamedValues;

/// Schema name and names of a [`NamedValues`] channel.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NamedValuesLayout {
    schema_name: String,
    description: String,
    names: Names,
}

impl NamedValuesLayout {
    /// A layout with the given schema name, description (with units) and names.
    ///
    /// # Errors
    /// [`LogError::Layout`] on an empty schema name, or an empty or repeated name.
    pub fn new<S: AsRef<str>>(
        schema_name: &str,
        description: &str,
        names: &[S],
    ) -> Result<Self, LogError> {
        if schema_name.is_empty() {
            return Err(LogError::Layout("empty schema name".into()));
        }
        Ok(Self {
            schema_name: schema_name.to_owned(),
            description: description.to_owned(),
            names: Names::new(names)?,
        })
    }

    /// Actuator torques (`ctl.Torques`), keyed by actuator name.
    ///
    /// # Errors
    /// [`LogError::Layout`] on an empty or repeated name.
    pub fn torques<S: AsRef<str>>(actuators: &[S]) -> Result<Self, LogError> {
        Self::new(
            "ctl.Torques",
            "actuator torques (N m) or forces (N), keyed by actuator name",
            actuators,
        )
    }

    /// The names, in order.
    pub fn names(&self) -> &Names {
        &self.names
    }
}

impl Message for NamedValues {
    type Layout = NamedValuesLayout;
    type Data<'a> = &'a [f64];

    fn schema_name(layout: &NamedValuesLayout) -> &str {
        &layout.schema_name
    }

    fn schema(layout: &NamedValuesLayout) -> Value {
        let mut schema = number_object(&layout.names, &layout.description);
        schema["title"] = Value::from(layout.schema_name.clone());
        schema
    }

    fn channel_metadata(layout: &NamedValuesLayout) -> BTreeMap<String, String> {
        BTreeMap::from([("names".to_owned(), layout.names.to_json_string())])
    }

    fn encode(
        layout: &NamedValuesLayout,
        _t_ns: u64,
        data: &[f64],
        out: &mut Vec<u8>,
    ) -> Result<(), LogError> {
        layout.names.check("values", data.len())?;
        json::keyed_f64s(out, &layout.names.keys, data)
    }
}

// ------------------------------------------------------------------------------------------------
// ctl.Contacts

/// `ctl.Contacts`: `{contacts: [{name, active, position, normal, force, distance}]}`
/// (`/contacts`), one entry per contact candidate of the layout, in order.
///
/// Plot one contact with a filter: `/contacts.contacts[:]{name=="toe_left"}.force.z`.
#[derive(Debug, Clone, Copy)]
pub struct Contacts;

/// One contact candidate's state, everything in the world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactSample {
    /// Whether the contact carries force (or is within its activation distance) this step.
    pub active: bool,
    /// Contact point (m).
    pub position: Vector3<f64>,
    /// Unit normal, pointing from the environment into the robot.
    pub normal: Vector3<f64>,
    /// Force on the robot at the contact point (N), normal plus friction.
    pub force: Vector3<f64>,
    /// Signed distance along the normal (m); negative is penetration.
    ///
    /// For an active contact `position`, `normal` and `distance` are the contact's at the start
    /// of the step. For an inactive one they are the point's nearest shape's (its surface
    /// point, the normal from that shape and the gap), so a plotted gap closes to the touchdown.
    pub distance: f64,
}

impl Message for Contacts {
    type Layout = Names;
    type Data<'a> = &'a [ContactSample];

    fn schema_name(_: &Names) -> &str {
        "ctl.Contacts"
    }

    fn schema(_: &Names) -> Value {
        json!({
            "title": "ctl.Contacts",
            "description": "Contact candidates, world frame",
            "type": "object",
            "properties": {
                "contacts": {
                    "type": "array",
                    "items": {
                        "title": "ctl.Contact",
                        "type": "object",
                        "properties": {
                            "name": { "type": "string" },
                            "active": { "type": "boolean" },
                            "position": vec3_schema("ctl.Vector3", "contact point (m)"),
                            "normal": vec3_schema("ctl.Vector3", "unit normal into the robot"),
                            "force": vec3_schema("ctl.Vector3", "force on the robot (N)"),
                            "distance": {
                                "type": "number",
                                "description": "signed distance (m), negative = penetration",
                            },
                        },
                        "required": ["name", "active", "position", "normal", "force", "distance"],
                    },
                },
            },
            "required": ["contacts"],
        })
    }

    fn channel_metadata(layout: &Names) -> BTreeMap<String, String> {
        BTreeMap::from([("names".to_owned(), layout.to_json_string())])
    }

    fn encode(
        layout: &Names,
        _t_ns: u64,
        data: &[ContactSample],
        out: &mut Vec<u8>,
    ) -> Result<(), LogError> {
        layout.check("contacts", data.len())?;
        out.extend_from_slice(b"{\"contacts\":[");
        for (i, c) in data.iter().enumerate() {
            if i > 0 {
                out.push(b',');
            }
            out.extend_from_slice(b"{\"name\":");
            out.extend_from_slice(layout.keys.get(i));
            out.extend_from_slice(if c.active {
                b",\"active\":true,\"position\":"
            } else {
                b",\"active\":false,\"position\":"
            });
            json::vec3(out, xyz(&c.position))?;
            out.extend_from_slice(b",\"normal\":");
            json::vec3(out, xyz(&c.normal))?;
            out.extend_from_slice(b",\"force\":");
            json::vec3(out, xyz(&c.force))?;
            out.extend_from_slice(b",\"distance\":");
            json::f64_value(out, c.distance)?;
            out.push(b'}');
        }
        out.extend_from_slice(b"]}");
        Ok(())
    }
}

// ------------------------------------------------------------------------------------------------
// foxglove.FrameTransforms

/// `foxglove.FrameTransforms` (`/tf`): the pose of every frame in its parent, all stamped with the
/// write's time. With one transform per URDF link (child = link name, parent = its parent link,
/// or `world` for the floating base) the 3D panel's URDF layer moves the robot.
#[derive(Debug, Clone, Copy)]
pub struct FrameTransforms;

/// The (parent, child) frame pairs of a [`FrameTransforms`] channel.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FramesLayout {
    pairs: Vec<(String, String)>,
    /// Per transform: `,"parent_frame_id":"P","child_frame_id":"C","translation":`.
    fragments: Vec<Vec<u8>>,
}

impl FramesLayout {
    /// A layout from `(parent_frame_id, child_frame_id)` pairs.
    ///
    /// # Errors
    /// [`LogError::Layout`] on an empty frame name, a frame that is its own parent, or a child
    /// frame listed twice (a frame has one parent).
    pub fn new<P: AsRef<str>, C: AsRef<str>>(pairs: &[(P, C)]) -> Result<Self, LogError> {
        let children: Vec<&str> = pairs.iter().map(|(_, c)| c.as_ref()).collect();
        Names::new(&children)?;
        let mut fragments = Vec::with_capacity(pairs.len());
        for (parent, child) in pairs {
            let (parent, child) = (parent.as_ref(), child.as_ref());
            if parent.is_empty() {
                return Err(LogError::Layout(format!(
                    "frame `{child}` has an empty parent"
                )));
            }
            if parent == child {
                return Err(LogError::Layout(format!(
                    "frame `{child}` is its own parent"
                )));
            }
            let mut f = Vec::new();
            f.extend_from_slice(b",\"parent_frame_id\":");
            json::str_value(&mut f, parent)?;
            f.extend_from_slice(b",\"child_frame_id\":");
            json::str_value(&mut f, child)?;
            f.extend_from_slice(b",\"translation\":");
            fragments.push(f);
        }
        Ok(Self {
            pairs: pairs
                .iter()
                .map(|(p, c)| (p.as_ref().to_owned(), c.as_ref().to_owned()))
                .collect(),
            fragments,
        })
    }

    /// The (parent, child) pairs, in order.
    pub fn pairs(&self) -> &[(String, String)] {
        &self.pairs
    }
}

impl Message for FrameTransforms {
    type Layout = FramesLayout;
    /// X_PC: the pose of each child frame in its parent, in the layout's order.
    type Data<'a> = &'a [Isometry3<f64>];

    fn schema_name(_: &FramesLayout) -> &str {
        "foxglove.FrameTransforms"
    }

    fn schema(_: &FramesLayout) -> Value {
        json!({
            "title": "foxglove.FrameTransforms",
            "description": "An array of FrameTransform messages",
            "type": "object",
            "properties": {
                "transforms": {
                    "type": "array",
                    "items": {
                        "title": "foxglove.FrameTransform",
                        "description": "A transform between two reference frames in 3D space",
                        "type": "object",
                        "properties": {
                            "timestamp": time_schema("Timestamp of transform"),
                            "parent_frame_id": { "type": "string" },
                            "child_frame_id": { "type": "string" },
                            "translation": vec3_schema(
                                "foxglove.Vector3",
                                "Position of the child frame's origin in the parent frame",
                            ),
                            "rotation": {
                                "title": "foxglove.Quaternion",
                                "description": "Orientation of the child frame in the parent frame",
                                "type": "object",
                                "properties": {
                                    "x": { "type": "number" },
                                    "y": { "type": "number" },
                                    "z": { "type": "number" },
                                    "w": { "type": "number" },
                                },
                                "required": ["x", "y", "z", "w"],
                            },
                        },
                        "required": [
                            "timestamp", "parent_frame_id", "child_frame_id", "translation",
                            "rotation",
                        ],
                    },
                },
            },
            "required": ["transforms"],
        })
    }

    fn encode(
        layout: &FramesLayout,
        t_ns: u64,
        data: &[Isometry3<f64>],
        out: &mut Vec<u8>,
    ) -> Result<(), LogError> {
        if data.len() != layout.pairs.len() {
            return Err(LogError::Length {
                topic: String::new(),
                field: "transforms",
                expected: layout.pairs.len(),
                found: data.len(),
            });
        }
        out.extend_from_slice(b"{\"transforms\":[");
        let mut stamp = 0..0;
        for (i, (x, fragment)) in data.iter().zip(&layout.fragments).enumerate() {
            // every transform carries the same stamp: encode it once, then copy it
            if i == 0 {
                out.extend_from_slice(b"{\"timestamp\":");
                let start = out.len();
                json::timestamp(out, t_ns)?;
                stamp = start..out.len();
            } else {
                out.extend_from_slice(b",{\"timestamp\":");
                out.extend_from_within(stamp.clone());
            }
            out.extend_from_slice(fragment);
            json::vec3(out, xyz(&x.translation.vector))?;
            out.extend_from_slice(b",\"rotation\":");
            let c = x.rotation.coords; // (i, j, k, w)
            json::quat_xyzw(out, [c.x, c.y, c.z, c.w])?;
            out.push(b'}');
        }
        out.extend_from_slice(b"]}");
        Ok(())
    }
}

// ------------------------------------------------------------------------------------------------
// foxglove.JointStates

/// `foxglove.JointStates` (`/joint_states`): `{timestamp, joints: [{name, position, velocity,
/// effort}]}`. Newer Foxglove versions drive a URDF's joints from it directly; the floating base
/// still comes from `/tf`.
#[derive(Debug, Clone, Copy)]
pub struct JointStates;

/// One `/joint_states` sample, one entry per joint of the layout. A non-finite entry, or a
/// `None` slice, is written as an absent field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointSample<'a> {
    /// Joint positions (rad or m).
    pub position: &'a [f64],
    /// Joint velocities (rad/s or m/s).
    pub velocity: Option<&'a [f64]>,
    /// Joint efforts (N m or N).
    pub effort: Option<&'a [f64]>,
}

impl Message for JointStates {
    type Layout = Names;
    type Data<'a> = JointSample<'a>;

    fn schema_name(_: &Names) -> &str {
        "foxglove.JointStates"
    }

    fn schema(_: &Names) -> Value {
        json!({
            "title": "foxglove.JointStates",
            "description": "The state of a set of joints at a given time.",
            "type": "object",
            "properties": {
                "timestamp": time_schema("Timestamp of the joint states"),
                "joints": {
                    "type": "array",
                    "items": {
                        "title": "foxglove.JointState",
                        "type": "object",
                        "properties": {
                            "name": { "type": "string" },
                            "position": { "type": "number" },
                            "velocity": { "type": "number" },
                            "acceleration": { "type": "number" },
                            "effort": { "type": "number" },
                        },
                        "required": ["name"],
                    },
                },
            },
            "required": ["timestamp", "joints"],
        })
    }

    fn encode(
        layout: &Names,
        t_ns: u64,
        data: JointSample<'_>,
        out: &mut Vec<u8>,
    ) -> Result<(), LogError> {
        layout.check("position", data.position.len())?;
        if let Some(v) = data.velocity {
            layout.check("velocity", v.len())?;
        }
        if let Some(e) = data.effort {
            layout.check("effort", e.len())?;
        }
        out.extend_from_slice(b"{\"timestamp\":");
        json::timestamp(out, t_ns)?;
        out.extend_from_slice(b",\"joints\":[");
        for i in 0..layout.len() {
            if i > 0 {
                out.push(b',');
            }
            out.extend_from_slice(b"{\"name\":");
            out.extend_from_slice(layout.keys.get(i));
            let fields = [
                (&b",\"position\":"[..], Some(data.position)),
                (&b",\"velocity\":"[..], data.velocity),
                (&b",\"effort\":"[..], data.effort),
            ];
            for (field, values) in fields {
                if let Some(&x) = values.map(|v| &v[i]) {
                    if x.is_finite() {
                        out.extend_from_slice(field);
                        json::f64_value(out, x)?;
                    }
                }
            }
            out.push(b'}');
        }
        out.extend_from_slice(b"]}");
        Ok(())
    }
}

// ------------------------------------------------------------------------------------------------
// foxglove.Log

/// `foxglove.Log` (`/events`): run events and faults, shown by Foxglove's Log panel.
#[derive(Debug, Clone, Copy)]
pub struct Log;

/// Severity of an [`Event`] (the values of `foxglove.LogLevel`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Level {
    /// Debug detail.
    Debug = 1,
    /// Normal progress (start, phase changes, end).
    Info = 2,
    /// Something unusual that the run survives (a solver fallback, a clipped torque).
    Warning = 3,
    /// A fault (a failed check, a diverged state).
    Error = 4,
    /// A fault that ends the run.
    Fatal = 5,
}

/// One event: severity, source component and text.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Event<'a> {
    /// Severity.
    pub level: Level,
    /// Component that raised it (`sim`, `osc`, `c3`, ...), Foxglove's `name`.
    pub source: &'a str,
    /// Human-readable text.
    pub text: &'a str,
    /// Source file, or empty.
    pub file: &'a str,
    /// Source line, or 0.
    pub line: u32,
}

impl<'a> Event<'a> {
    /// An event without a source location.
    pub fn new(level: Level, source: &'a str, text: &'a str) -> Self {
        Self {
            level,
            source,
            text,
            file: "",
            line: 0,
        }
    }
}

impl Message for Log {
    type Layout = ();
    type Data<'a> = Event<'a>;

    fn schema_name((): &()) -> &str {
        "foxglove.Log"
    }

    fn schema((): &()) -> Value {
        let level = |title: &str, value: u8| json!({ "title": title, "const": value });
        json!({
            "title": "foxglove.Log",
            "description": "A log message",
            "type": "object",
            "properties": {
                "timestamp": time_schema("Timestamp of log message"),
                "level": {
                    "title": "foxglove.LogLevel",
                    "description": "Log level",
                    "oneOf": [
                        level("UNKNOWN", 0), level("DEBUG", 1), level("INFO", 2),
                        level("WARNING", 3), level("ERROR", 4), level("FATAL", 5),
                    ],
                },
                "message": { "type": "string", "description": "Log message" },
                "name": { "type": "string", "description": "Process or node name" },
                "file": { "type": "string", "description": "Filename" },
                "line": { "type": "integer", "minimum": 0, "description": "Line number" },
            },
            "required": ["timestamp", "level", "message", "name", "file", "line"],
        })
    }

    fn encode((): &(), t_ns: u64, data: Event<'_>, out: &mut Vec<u8>) -> Result<(), LogError> {
        out.extend_from_slice(b"{\"timestamp\":");
        json::timestamp(out, t_ns)?;
        out.extend_from_slice(b",\"level\":");
        json::u64_value(out, data.level as u64)?;
        out.extend_from_slice(b",\"message\":");
        json::str_value(out, data.text)?;
        out.extend_from_slice(b",\"name\":");
        json::str_value(out, data.source)?;
        out.extend_from_slice(b",\"file\":");
        json::str_value(out, data.file)?;
        out.extend_from_slice(b",\"line\":");
        json::u64_value(out, u64::from(data.line))?;
        out.push(b'}');
        Ok(())
    }
}

// ------------------------------------------------------------------------------------------------
// foxglove.RobotDescription

/// `foxglove.RobotDescription` (`/robot_description`): the URDF text, written once. Meshes it
/// references must be reachable by absolute URL.
#[derive(Debug, Clone, Copy)]
pub struct RobotDescription;

/// One robot description.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Description<'a> {
    /// Where the description lives, or empty when `data` holds it.
    pub url: &'a str,
    /// Format; Foxglove supports `urdf`.
    pub format: &'a str,
    /// The description itself (e.g. URDF XML), base64-encoded on the wire.
    pub data: &'a [u8],
}

impl<'a> Description<'a> {
    /// An embedded URDF.
    pub fn urdf(text: &'a str) -> Self {
        Self {
            url: "",
            format: "urdf",
            data: text.as_bytes(),
        }
    }
}

impl Message for RobotDescription {
    type Layout = ();
    type Data<'a> = Description<'a>;

    fn schema_name((): &()) -> &str {
        "foxglove.RobotDescription"
    }

    fn schema((): &()) -> Value {
        json!({
            "title": "foxglove.RobotDescription",
            "description": "A robot description used to visualize an articulated 3D model.",
            "type": "object",
            "properties": {
                "url": { "type": "string", "description": "URL of the description file" },
                "format": { "type": "string", "description": "Format, e.g. `urdf`" },
                "data": {
                    "type": "string",
                    "contentEncoding": "base64",
                    "description": "Embedded robot description",
                },
            },
            "required": ["url", "format", "data"],
        })
    }

    fn encode(
        (): &(),
        _t_ns: u64,
        data: Description<'_>,
        out: &mut Vec<u8>,
    ) -> Result<(), LogError> {
        out.extend_from_slice(b"{\"url\":");
        json::str_value(out, data.url)?;
        out.extend_from_slice(b",\"format\":");
        json::str_value(out, data.format)?;
        out.extend_from_slice(b",\"data\":");
        json::base64_value(out, data.data);
        out.push(b'}');
        Ok(())
    }
}

// ------------------------------------------------------------------------------------------------
// any Serialize type

/// Any `Serialize` type `T`, encoded with `serde_json`, under a caller-given schema (for a
/// component's own signals: OSC costs, C3 plans, FSM state).
#[derive(Debug, Clone, Copy)]
pub struct Json<T>(PhantomData<fn(&T)>);

/// Schema name and JSON Schema of a [`Json`] channel.
#[derive(Debug, Clone, PartialEq)]
pub struct JsonLayout {
    schema_name: String,
    schema: Value,
}

impl JsonLayout {
    /// A layout with the given schema name and JSON Schema (must be `"type": "object"`, as
    /// Foxglove requires).
    ///
    /// # Errors
    /// [`LogError::Layout`] on an empty name or a schema that is not an object schema.
    pub fn new(schema_name: &str, schema: Value) -> Result<Self, LogError> {
        if schema_name.is_empty() {
            return Err(LogError::Layout("empty schema name".into()));
        }
        if schema.get("type").and_then(Value::as_str) != Some("object") {
            return Err(LogError::Layout(format!(
                "schema `{schema_name}` must have \"type\": \"object\""
            )));
        }
        Ok(Self {
            schema_name: schema_name.to_owned(),
            schema,
        })
    }
}

impl<T: Serialize> Message for Json<T> {
    type Layout = JsonLayout;
    type Data<'a>
        = &'a T
    where
        Self: 'a;

    fn schema_name(layout: &JsonLayout) -> &str {
        &layout.schema_name
    }

    fn schema(layout: &JsonLayout) -> Value {
        layout.schema.clone()
    }

    fn encode(_: &JsonLayout, _t_ns: u64, data: &T, out: &mut Vec<u8>) -> Result<(), LogError> {
        serde_json::to_writer(out, data).map_err(LogError::Json)
    }
}
