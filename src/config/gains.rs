//! Gains files (`gains/<name>.toml`): controller weights and gains, transcribed from the
//! dissertation's tables, in a form the OSC and C3 implementations can consume.
//!
//! Implements the schema for:
//! * `[osc]`: the OSC QP of Diss. eq. 3.18-3.25 (regularization weights W_u, W_acc, W_λ,
//!   friction μ) and its tracking objectives ÿ_cmd = ÿ_des + K_p (y_des − y) + K_d (ẏ_des − ẏ)
//!   (eq. 3.17), each with weight W_i; `[osc.impact_invariance]`: projection window T and blend
//!   time constant τ of eq. 4.11. Values of Diss. Tables 4.6-4.9.
//! * `[gait]`: the running-gait parameters of Diss. Table 4.8 (§4.6.2).
//! * `[c3]`: the C3 MPC parameters of Diss. Tables 5.3-5.4 (§5.6.3): horizon N, dt, ρ, ADMM
//!   iterations, friction per contact group, Q = blkdiag(diag(Q_q), diag(Q_v)), R, the
//!   three-value parameterisations of G and U, input bounds and end-effector workspace bounds.
//!
//! Diagonal matrices are written as vectors, as the tables do ([`Diag`]). Names of joints and
//! frames refer to the robot file named by `robot`; C3 vectors are checked against the LCS
//! coordinate names in `[c3.lcs]`.

use super::check::Checker;
use super::document::{kp, At, Document, KeyPath};
use super::error::ConfigError;
use super::loader::{join_normalized, Loader};
use super::robot::{absolute, RobotConfig};
use super::urdf_names::UrdfNames;
use super::values::Diag;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::PathBuf;

/// Keyword accepted by `relative_to`: the current stance foot (chosen by the FSM).
pub const STANCE_FOOT: &str = "stance_foot";

/// A gains file.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GainsConfig {
    /// Free text.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// Robot file whose joint and frame names the objectives use (relative to this file;
    /// absolute after loading). Required if `[osc]` has objectives.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robot: Option<PathBuf>,
    /// Operational-space controller weights and objectives.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub osc: Option<OscGains>,
    /// Running-gait parameters (Diss. Table 4.8).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gait: Option<RunningGait>,
    /// C3 MPC parameters (Diss. Tables 5.3-5.4).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub c3: Option<C3Gains>,
    /// Absolute path of this file (set when loaded).
    #[serde(skip)]
    pub source: PathBuf,
}

/// OSC QP settings (Diss. eq. 3.18-3.25).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OscGains {
    /// Friction coefficient μ of the friction-cone constraints (eq. 3.22-3.23), > 0.
    pub mu: f64,
    /// Regularization weight W_u on the inputs u (eq. 3.18), >= 0. None: the OSC's default.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub w_input: Option<f64>,
    /// Regularization weight W_acc on the generalized accelerations v̇, >= 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub w_accel: Option<f64>,
    /// Regularization weight W_λ on the contact forces, >= 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub w_lambda: Option<f64>,
    /// Weight on soft-constraint slack, >= 0 (not in the dissertation's tables).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub w_soft_constraint: Option<f64>,
    /// Impact-invariant projection (Diss. 4.2.4).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub impact_invariance: Option<ImpactInvariance>,
    /// Tracking objectives.
    #[serde(default)]
    pub objectives: Vec<OscObjective>,
}

/// Blending of the impact-invariant projection, α(t) of Diss. eq. 4.11.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImpactInvariance {
    /// Projection window T, s, > 0.
    pub window: f64,
    /// Blend time constant τ, s, > 0.
    pub blend_tau: f64,
}

/// What an OSC objective tracks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObjectiveKind {
    /// Position of a point on `frame` (optionally relative to `relative_to`), world axes; 3-D.
    Translational,
    /// Orientation of `frame` (roll, pitch, yaw error), world axes; 3-D.
    Rotational,
    /// Positions of the listed `joints`; one dimension per joint.
    Joint,
    /// Center of mass (optionally relative to `relative_to`); 3-D.
    Com,
}

/// What a translational objective is measured from: one frame, or the mean of several frames'
/// origins.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum RelativeTo {
    /// One frame (or `"stance_foot"`).
    One(String),
    /// The midpoint of these frames' origins.
    Mean(Vec<String>),
}

impl RelativeTo {
    /// The frame names.
    pub fn names(&self) -> Vec<&str> {
        match self {
            RelativeTo::One(s) => vec![s.as_str()],
            RelativeTo::Mean(v) => v.iter().map(String::as_str).collect(),
        }
    }
}

/// One OSC tracking objective: output y, weight W, gains K_p, K_d (Diss. eq. 3.17-3.18).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OscObjective {
    /// Name (unique in the file), e.g. `pelvis_position`.
    pub name: String,
    /// What is tracked.
    pub kind: ObjectiveKind,
    /// Frame tracked (translational, rotational): URDF link or named frame of the robot.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frame: Option<String>,
    /// Point in `frame`, m (translational; default the frame origin).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub point: Option<[f64; 3]>,
    /// Track the position relative to this frame's origin, to the midpoint of several frames'
    /// origins (a list, e.g. both toes), or to the stance foot (`"stance_foot"`); default: world.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub relative_to: Option<RelativeTo>,
    /// Joints tracked (joint objectives), by URDF name.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub joints: Vec<String>,
    /// Weight W_i (diagonal), >= 0.
    pub w: Diag,
    /// Proportional gain K_p (diagonal), 1/s², >= 0.
    pub kp: Diag,
    /// Derivative gain K_d (diagonal), 1/s, >= 0.
    pub kd: Diag,
}

impl OscObjective {
    /// Output dimension: 3, or the number of joints for a joint objective.
    pub fn dim(&self) -> usize {
        match self.kind {
            ObjectiveKind::Joint => self.joints.len(),
            _ => 3,
        }
    }
}

/// Running-gait parameters (Diss. Table 4.8, §4.6.2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunningGait {
    /// Pelvis target height l, m, > 0.
    pub pelvis_height: f64,
    /// Nominal stance duration T_s, s, > 0.
    pub stance_duration: f64,
    /// Nominal flight duration T_f, s, > 0.
    pub flight_duration: f64,
    /// Stance duration variance σ_s (as printed in Table 4.8), >= 0.
    pub stance_duration_variance: f64,
    /// Flight duration variance σ_f, >= 0.
    pub flight_duration_variance: f64,
    /// Footstep lateral offset c, m, >= 0.
    pub footstep_lateral_offset: f64,
    /// Swing-foot clearance d, m, >= 0.
    pub foot_clearance: f64,
    /// Raibert footstep sagittal feedback gain K_x, >= 0.
    pub raibert_kx: f64,
    /// Raibert footstep lateral feedback gain K_y, >= 0.
    pub raibert_ky: f64,
}

/// C3 parameters (Diss. §5.6.3, Tables 5.3-5.4). No separate terminal cost: Q_f = Q.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct C3Gains {
    /// MPC horizon N (knot points), >= 1.
    pub n: u32,
    /// Planning time step, s, > 0.
    pub dt: f64,
    /// ADMM parameter ρ, > 0.
    pub rho: f64,
    /// ADMM iterations per solve, >= 1.
    pub admm_iterations: u32,
    /// Friction coefficient per contact group (e.g. `tray_ee`), > 0.
    pub mu: BTreeMap<String, f64>,
    /// Coordinate names of the LCS the vectors below index.
    pub lcs: LcsCoordinates,
    /// Position block of Q: diag(Q_q), one entry per LCS position.
    pub q_q: ScaledDiag,
    /// Velocity block of Q: diag(Q_v), one entry per LCS velocity.
    pub q_v: ScaledDiag,
    /// Input cost R (diagonal), one entry per LCS input.
    pub r: ScaledDiag,
    /// G = blkdiag(w_Gx I, w_Gλ I, w_Gu I).
    pub w_g: BlockWeights,
    /// U = blkdiag(w_Ux I, w_Uλ I, w_Uu I).
    pub w_u: BlockWeights,
    /// Input lower bounds u_min, one per LCS input (N for end-effector forces).
    pub u_min: Vec<f64>,
    /// Input upper bounds u_max.
    pub u_max: Vec<f64>,
    /// End-effector workspace bounds lb <= q_ee <= ub (A_workspace = I).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub workspace: Option<Workspace>,
    /// Return the final QP's plan (true, Diss. 5.5.1) or take u and λ from the last projection
    /// (false, dairlib's tray yamls, c3.md §4.2). Not in the tables; default false.
    #[serde(default)]
    pub end_on_qp_step: bool,
    /// Bound λ >= 0 in C3's QP step (not in the tables nor in the reference, whose QP step
    /// leaves λ free; `C3Options::lambda_nonnegative`). Default false.
    #[serde(default)]
    pub lambda_nonnegative: bool,
    /// C3+ only: start each solve's ADMM with the gap copies η at the gaps of the current state
    /// with no contact force instead of 0 (not in the tables nor the reference;
    /// `C3Options::delta_gap_init`). Default false.
    #[serde(default)]
    pub delta_gap_init: bool,
    /// R on the input change u − ū, ū the previous solve's input at the same knot (true, the
    /// default: DAIRLab/c3 and dairlib's c3_merge), or on u itself (false: the C3 of some
    /// dissertation-era dairlib versions; c3.md §8.1). Not in the tables.
    #[serde(default = "yes")]
    pub penalize_input_change: bool,
    /// Gain k (1/s) of the target tray angular velocity k·(angle-axis orientation error) of
    /// Diss. 5.7.6 (the dissertation gives no value). None: the target velocity stays zero.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub orientation_gain: Option<f64>,
    /// The MPC model (Diss. §5.4.1, Table 5.2) the LCS is built from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model: Option<TrayLcsModel>,
}

/// The tray MPC model of Diss. §5.4.1 (Fig. 5.4): end-effector point mass, tray cylinder,
/// fixed support points and/or wall box. Friction comes from `c3.mu`: `tray_ee` for the
/// end-effector points, `tray_supports` for the support points, `tray_wall` for the wall.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrayLcsModel {
    /// End-effector mass, kg (> 0).
    pub ee_mass: f64,
    /// Tray mass, kg (> 0).
    pub tray_mass: f64,
    /// Tray cylinder radius, m (> 0).
    pub tray_radius: f64,
    /// Tray cylinder length (height with the rim), m (> 0).
    pub tray_length: f64,
    /// Tray principal inertia [Ixx, Iyy, Izz] about its centre, kg m² (default: the uniform
    /// cylinder of `tray_mass`, `tray_radius`, `tray_length`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tray_inertia: Option<[f64; 3]>,
    /// Contact-point centres on the end effector relative to its origin, m.
    pub ee_points: Vec<[f64; 3]>,
    /// Support contact-point centres (world), m.
    #[serde(default)]
    pub support_points: Vec<[f64; 3]>,
    /// Radius of the contact-point spheres, m (>= 0).
    pub point_radius: f64,
    /// A wall: an axis-aligned box.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wall: Option<WallBox>,
    /// Friction directions per contact (2 → 4 rays, Diss. 5.5.2), >= 2.
    #[serde(default = "two")]
    pub friction_directions: u32,
    /// `anitescu` (default) or `stewart_trinkle`.
    #[serde(default)]
    pub contact_model: ContactModelName,
    /// Gravity, m/s² (> 0).
    #[serde(default = "gravity")]
    pub gravity: f64,
    /// Contacts farther apart than this signed distance (m, positive) at the state a plan
    /// starts from carry no force in that plan (default: every contact can carry force at any
    /// distance, as in the reference code).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub contact_cutoff: Option<f64>,
}

fn yes() -> bool {
    true
}

fn two() -> u32 {
    2
}

fn gravity() -> f64 {
    9.81
}

/// An axis-aligned box: centre and full size, m.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallBox {
    /// Centre (world).
    pub center: [f64; 3],
    /// Size along x, y, z (> 0).
    pub size: [f64; 3],
}

/// The LCS contact formulation.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ContactModelName {
    /// Anitescu's pyramid (Diss. 5.5.2).
    #[default]
    Anitescu,
    /// Stewart–Trinkle.
    StewartTrinkle,
}

/// Names of the LCS coordinates (positions, velocities, inputs), in LCS order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LcsCoordinates {
    /// Position coordinate names (e.g. `ee_x .. tray_z`).
    pub positions: Vec<String>,
    /// Velocity coordinate names.
    pub velocities: Vec<String>,
    /// Input names.
    pub inputs: Vec<String>,
}

/// A diagonal written as `scale * [d1, d2, ...]`, as Tables 5.3-5.4 print Q_q, Q_v and R.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScaledDiag {
    /// Common factor, >= 0 (default 1).
    #[serde(default = "one")]
    pub scale: f64,
    /// Diagonal entries, >= 0.
    pub diag: Vec<f64>,
}

fn one() -> f64 {
    1.0
}

impl ScaledDiag {
    /// The diagonal with the scale applied.
    pub fn effective(&self) -> Vec<f64> {
        self.diag.iter().map(|d| self.scale * d).collect()
    }
}

/// Three weights for the state, contact-force and input blocks of G or U (Diss. §5.6.3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BlockWeights {
    /// State block weight (w_Gx / w_Ux), >= 0: on the positions, and on the velocities unless
    /// `v` is given.
    pub x: f64,
    /// Weight on the velocity part of the state block, >= 0; default `x`. Not in Tables
    /// 5.3/5.4: dairlib's yamls weight the velocities 0.1 x (g_x / u_x: 1 on q, 0.1 on v;
    /// shared/design/c3.md 4.2). Only the MIQP and QP projections use the state block (C3+
    /// ignores it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub v: Option<f64>,
    /// Contact-force block weight (w_Gλ / w_Uλ), >= 0.
    pub lambda: f64,
    /// Input block weight (w_Gu / w_Uu), >= 0.
    pub u: f64,
    /// Gap-copy block weight of C3+ (z = [x, λ, u, η]); not in the tables, default `lambda`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub eta: Option<f64>,
}

/// End-effector position bounds, m (Diss. Table 5.3 q_ee,min / q_ee,max).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Workspace {
    /// Lower bound [x, y, z].
    pub ee_min: [f64; 3],
    /// Upper bound [x, y, z].
    pub ee_max: [f64; 3],
}

/// Loads and checks a gains document (following its `robot` reference through `loader`).
pub(crate) fn check(
    doc: &Document,
    loader: &mut Loader,
) -> (Option<GainsConfig>, Vec<ConfigError>) {
    let decoded = doc.decode::<GainsConfig>();
    let mut issues = decoded.issues;
    let mut resolved = None;
    if let Some(mut g) = decoded.value {
        let mut c = Checker::new(decoded.poisoned);
        let mut robot_ok = true;
        let robot = match &g.robot {
            Some(rel) => {
                let shown = join_normalized(&doc.dir, rel);
                match loader.robot(&shown) {
                    Ok(r) => Some(r),
                    Err((msg, expected)) => {
                        c.value(kp!["robot"], msg, expected);
                        robot_ok = false;
                        None
                    }
                }
            }
            None => None,
        };
        let urdf = robot
            .as_ref()
            .and_then(|r| UrdfNames::parse(&r.urdf_text).ok());
        if let Some(osc) = &g.osc {
            check_osc(
                osc,
                robot.as_ref().zip(urdf.as_ref()),
                g.robot.is_none(),
                &mut c,
            );
        }
        if let Some(gait) = &g.gait {
            check_gait(gait, &mut c);
        }
        if let Some(c3) = &g.c3 {
            check_c3(c3, &mut c);
        }
        if g.osc.is_none() && g.gait.is_none() && g.c3.is_none() {
            c.value(
                KeyPath::root(),
                "no [osc], [gait] or [c3] section",
                "at least one of them",
            );
        }
        issues.extend(c.into_issues());
        if issues.is_empty() && robot_ok {
            g.source = absolute(&doc.file);
            g.robot = robot.map(|r| r.source);
            resolved = Some(g);
        }
    }
    (resolved, issues.iter().map(|i| doc.locate(i)).collect())
}

fn check_osc(
    osc: &OscGains,
    robot: Option<(&RobotConfig, &UrdfNames)>,
    no_robot_key: bool,
    c: &mut Checker,
) {
    let p = kp!["osc"];
    c.positive(p.join("mu"), osc.mu);
    for (key, v) in [
        ("w_input", osc.w_input),
        ("w_accel", osc.w_accel),
        ("w_lambda", osc.w_lambda),
        ("w_soft_constraint", osc.w_soft_constraint),
    ] {
        if let Some(v) = v {
            c.non_negative(p.join(key), v);
        }
    }
    if let Some(ii) = &osc.impact_invariance {
        c.positive(p.join("impact_invariance").join("window"), ii.window);
        c.positive(p.join("impact_invariance").join("blend_tau"), ii.blend_tau);
    }
    if !osc.objectives.is_empty() && no_robot_key {
        c.value(
            KeyPath::root(),
            "objectives name joints and frames but no `robot` file is given",
            "`robot = \"../robots/<name>.toml\"`",
        );
    }
    let list = p.join("objectives");
    c.unique(
        &list,
        "name",
        osc.objectives.iter().map(|o| o.name.as_str()),
        "objective",
    );
    for (i, o) in osc.objectives.iter().enumerate() {
        check_objective(o, &list.join(i), robot, c);
    }
}

fn check_objective(
    o: &OscObjective,
    p: &KeyPath,
    robot: Option<(&RobotConfig, &UrdfNames)>,
    c: &mut Checker,
) {
    let kind = match o.kind {
        ObjectiveKind::Translational => "translational",
        ObjectiveKind::Rotational => "rotational",
        ObjectiveKind::Joint => "joint",
        ObjectiveKind::Com => "com",
    };
    let unused = |c: &mut Checker, key: &str, present: bool| {
        if present {
            c.error(
                p.join(key),
                At::Key,
                format!("`{key}` is not used by {kind} objectives"),
                Some("expected it only where the objective kind uses it".to_owned()),
            );
        }
    };
    // With a repaired (placeholder) kind, kind-dependent checks would only mislead.
    if c.is_poisoned(&p.join("kind")) {
        gain_ranges(o, p, c);
        return;
    }
    let needs_frame = matches!(
        o.kind,
        ObjectiveKind::Translational | ObjectiveKind::Rotational
    );
    unused(c, "frame", o.frame.is_some() && !needs_frame);
    unused(
        c,
        "point",
        o.point.is_some() && o.kind != ObjectiveKind::Translational,
    );
    unused(
        c,
        "relative_to",
        o.relative_to.is_some()
            && matches!(o.kind, ObjectiveKind::Rotational | ObjectiveKind::Joint),
    );
    unused(
        c,
        "joints",
        !o.joints.is_empty() && o.kind != ObjectiveKind::Joint,
    );
    if needs_frame && o.frame.is_none() {
        c.value(
            p.clone(),
            format!("{kind} objective `{}` has no `frame`", o.name),
            "`frame = \"<link or named frame>\"`",
        );
    }
    if o.kind == ObjectiveKind::Joint {
        if o.joints.is_empty() {
            c.value(
                p.clone(),
                format!("joint objective `{}` lists no `joints`", o.name),
                "`joints = [\"<URDF joint>\", ...]`",
            );
        }
        c.unique(
            &p.join("joints"),
            "",
            o.joints.iter().map(String::as_str),
            "joint",
        );
    }
    if let Some(point) = &o.point {
        c.all_finite(&p.join("point"), point);
    }

    // Names against the robot.
    if let Some((robot, urdf)) = robot {
        let frames: Vec<&str> = urdf
            .link_names()
            .chain(robot.frames.iter().map(|f| f.name.as_str()))
            .collect();
        if let (Some(f), true) = (&o.frame, needs_frame) {
            c.known_name(
                p.join("frame"),
                At::Value,
                f,
                frames.iter().copied(),
                ("frame", "a URDF link or a [[frames]] name of the robot"),
            );
        }
        if let Some(rel) = &o.relative_to {
            let many = matches!(rel, RelativeTo::Mean(_));
            for (i, r) in rel.names().into_iter().enumerate() {
                if r != STANCE_FOOT {
                    let at = if many {
                        p.join("relative_to").join(i)
                    } else {
                        p.join("relative_to")
                    };
                    c.known_name(
                        at,
                        At::Value,
                        r,
                        frames.iter().copied().chain([STANCE_FOOT]),
                        (
                            "frame",
                            "a URDF link, a [[frames]] name of the robot or \"stance_foot\"",
                        ),
                    );
                }
            }
        }
        if o.kind == ObjectiveKind::Joint {
            for (j, name) in o.joints.iter().enumerate() {
                c.known_name(
                    p.join("joints").join(j),
                    At::Value,
                    name,
                    urdf.movable_joints(),
                    ("joint", "a movable joint of the URDF"),
                );
            }
        }
    }

    // Gains: one number or one per output dimension, all >= 0.
    let dim = o.dim();
    for (key, d) in [("w", &o.w), ("kp", &o.kp), ("kd", &o.kd)] {
        let path = p.join(key);
        if dim > 0 && d.expand(dim).is_none() {
            let what = if o.kind == ObjectiveKind::Joint {
                "joint in `joints`"
            } else {
                "axis (x, y, z)"
            };
            c.value(
                path,
                format!("{key} has {} entries", d.0.len()),
                format!("1 (for all) or {dim}, one per {what}"),
            );
        }
    }
    gain_ranges(o, p, c);
}

/// Requires W, K_p and K_d of an objective to be >= 0.
fn gain_ranges(o: &OscObjective, p: &KeyPath, c: &mut Checker) {
    for (key, d) in [("w", &o.w), ("kp", &o.kp), ("kd", &o.kd)] {
        let path = p.join(key);
        if d.0.len() == 1 {
            c.non_negative(path, d.0[0]);
        } else {
            c.all_non_negative(&path, &d.0);
        }
    }
}

fn check_gait(g: &RunningGait, c: &mut Checker) {
    let p = kp!["gait"];
    c.positive(p.join("pelvis_height"), g.pelvis_height);
    c.positive(p.join("stance_duration"), g.stance_duration);
    c.positive(p.join("flight_duration"), g.flight_duration);
    c.non_negative(
        p.join("stance_duration_variance"),
        g.stance_duration_variance,
    );
    c.non_negative(
        p.join("flight_duration_variance"),
        g.flight_duration_variance,
    );
    c.non_negative(p.join("footstep_lateral_offset"), g.footstep_lateral_offset);
    c.non_negative(p.join("foot_clearance"), g.foot_clearance);
    c.non_negative(p.join("raibert_kx"), g.raibert_kx);
    c.non_negative(p.join("raibert_ky"), g.raibert_ky);
}

fn check_c3(g: &C3Gains, c: &mut Checker) {
    let p = kp!["c3"];
    if g.n < 1 {
        c.value(p.join("n"), "n = 0 knot points", "n >= 1");
    }
    c.positive(p.join("dt"), g.dt);
    c.positive(p.join("rho"), g.rho);
    if g.admm_iterations < 1 {
        c.value(
            p.join("admm_iterations"),
            "admm_iterations = 0",
            "admm_iterations >= 1",
        );
    }
    if g.mu.is_empty() {
        c.value(
            p.join("mu"),
            "no friction coefficients",
            "one per contact group, e.g. { tray_ee = 0.6 }",
        );
    }
    for (pair, &mu) in &g.mu {
        c.positive(p.join("mu").join(pair), mu);
    }

    // LCS names.
    let lcs = p.join("lcs");
    for (key, names) in [
        ("positions", &g.lcs.positions),
        ("velocities", &g.lcs.velocities),
        ("inputs", &g.lcs.inputs),
    ] {
        if names.is_empty() {
            c.value(lcs.join(key), format!("no LCS {key}"), "at least one name");
        }
        c.unique(&lcs.join(key), "", names.iter().map(String::as_str), "name");
    }

    // Cost diagonals: one entry per LCS coordinate they weight (Diss. §5.6.3).
    for (key, d, n, what) in [
        (
            "q_q",
            &g.q_q,
            g.lcs.positions.len(),
            "LCS position in c3.lcs.positions",
        ),
        (
            "q_v",
            &g.q_v,
            g.lcs.velocities.len(),
            "LCS velocity in c3.lcs.velocities",
        ),
        ("r", &g.r, g.lcs.inputs.len(), "LCS input in c3.lcs.inputs"),
    ] {
        let path = p.join(key);
        c.non_negative(path.join("scale"), d.scale);
        c.length(path.join("diag"), d.diag.len(), n, what);
        c.all_non_negative(&path.join("diag"), &d.diag);
    }
    for (key, w) in [("w_g", &g.w_g), ("w_u", &g.w_u)] {
        c.non_negative(p.join(key).join("x"), w.x);
        if let Some(v) = w.v {
            c.non_negative(p.join(key).join("v"), v);
        }
        c.non_negative(p.join(key).join("lambda"), w.lambda);
        c.non_negative(p.join(key).join("u"), w.u);
        if let Some(eta) = w.eta {
            c.non_negative(p.join(key).join("eta"), eta);
        }
    }
    if let Some(k) = g.orientation_gain {
        c.non_negative(p.join("orientation_gain"), k);
    }
    if let Some(m) = &g.model {
        let mp = p.join("model");
        for (key, v) in [
            ("ee_mass", m.ee_mass),
            ("tray_mass", m.tray_mass),
            ("tray_radius", m.tray_radius),
            ("tray_length", m.tray_length),
            ("gravity", m.gravity),
        ] {
            c.positive(mp.join(key), v);
        }
        c.non_negative(mp.join("point_radius"), m.point_radius);
        if let Some(d) = m.contact_cutoff {
            c.positive(mp.join("contact_cutoff"), d);
        }
        if let Some(i) = &m.tray_inertia {
            for (k, &v) in i.iter().enumerate() {
                c.positive(mp.join("tray_inertia").join(k), v);
            }
        }
        for (key, pts) in [
            ("ee_points", &m.ee_points),
            ("support_points", &m.support_points),
        ] {
            for (k, pt) in pts.iter().enumerate() {
                c.all_finite(&mp.join(key).join(k), pt);
            }
        }
        if let Some(w) = &m.wall {
            c.all_finite(&mp.join("wall").join("center"), &w.center);
            for (k, &v) in w.size.iter().enumerate() {
                c.positive(mp.join("wall").join("size").join(k), v);
            }
        }
        if m.friction_directions < 2 {
            c.value(
                mp.join("friction_directions"),
                format!("friction_directions = {}", m.friction_directions),
                "friction_directions >= 2",
            );
        }
        if m.ee_points.is_empty() && m.support_points.is_empty() && m.wall.is_none() {
            c.value(
                mp.clone(),
                "the model has no contacts",
                "ee_points, support_points or wall",
            );
        }
        for (group, used) in [
            ("tray_ee", !m.ee_points.is_empty()),
            ("tray_supports", !m.support_points.is_empty()),
            ("tray_wall", m.wall.is_some()),
        ] {
            if used && !g.mu.contains_key(group) {
                c.value(
                    p.join("mu"),
                    format!("no friction coefficient `{group}` for the model's contacts"),
                    format!("mu = {{ {group} = ... }}"),
                );
            }
        }
    }

    // Input bounds.
    let n_u = g.lcs.inputs.len();
    c.length(
        p.join("u_min"),
        g.u_min.len(),
        n_u,
        "LCS input in c3.lcs.inputs",
    );
    c.length(
        p.join("u_max"),
        g.u_max.len(),
        n_u,
        "LCS input in c3.lcs.inputs",
    );
    c.all_finite(&p.join("u_min"), &g.u_min);
    c.all_finite(&p.join("u_max"), &g.u_max);
    for (i, (lo, hi)) in g.u_min.iter().zip(&g.u_max).enumerate() {
        if lo > hi {
            c.value(
                p.join("u_min").join(i),
                format!("u_min[{i}] = {lo} is above u_max[{i}] = {hi}"),
                "u_min <= u_max",
            );
        }
    }

    // Workspace bounds.
    if let Some(ws) = &g.workspace {
        let wp = p.join("workspace");
        c.all_finite(&wp.join("ee_min"), &ws.ee_min);
        c.all_finite(&wp.join("ee_max"), &ws.ee_max);
        for i in 0..3 {
            if ws.ee_min[i] > ws.ee_max[i] {
                c.value(
                    wp.join("ee_min").join(i),
                    format!(
                        "ee_min[{i}] = {} is above ee_max[{i}] = {}",
                        ws.ee_min[i], ws.ee_max[i]
                    ),
                    "ee_min <= ee_max",
                );
            }
        }
    }
}
