//! The LCM messages `ctl` speaks, byte-compatible with dairlib (ecosystem.md §1.4, §1.6, §1.7):
//! [`RobotOutput`] (`lcmt_robot_output`, the robot's state), [`RobotInput`]
//! (`lcmt_robot_input`, torques), [`OscOutput`] (`lcmt_osc_output`, the OSC's diagnostics) and
//! [`SupervisorCommand`] (`ctl.lcmt_supervisor_command`, the safety supervisor's control and
//! e-stop channels).
//!
//! Counts (`num_positions`, ...) are not stored: they are the lengths of the vectors, and
//! encoding fails with [`EncodeError::Lengths`] when a names vector and its values differ in
//! length (the Python encoder would truncate silently; ecosystem.md §1.4). Decoding checks the
//! fingerprint, every count and string, and rejects trailing bytes. `decode_into` reuses the
//! message's allocations, so a receive loop does not allocate once the names are known.

use super::codec::{count, DecodeError, EncodeError, Reader, Writer};
use super::schema::{self, TypeDef};
use std::sync::OnceLock;

/// An LCM message type.
pub trait LcmMessage: Default {
    /// Its definition (the fingerprint is computed from it).
    fn type_def() -> &'static TypeDef;
    /// The fingerprint, computed once from [`Self::type_def`].
    fn fingerprint() -> u64;
    /// Appends the encoded message (fingerprint first) to `buf`.
    fn encode_into(&self, buf: &mut Vec<u8>) -> Result<(), EncodeError>;
    /// Decodes `bytes` into `self`, reusing allocations; on error `self` is unspecified.
    fn decode_into(&mut self, bytes: &[u8]) -> Result<(), DecodeError>;

    /// The encoded message.
    fn encode(&self) -> Result<Vec<u8>, EncodeError> {
        let mut buf = Vec::new();
        self.encode_into(&mut buf)?;
        Ok(buf)
    }
    /// Decodes a message.
    fn decode(bytes: &[u8]) -> Result<Self, DecodeError> {
        let mut m = Self::default();
        m.decode_into(bytes)?;
        Ok(m)
    }
}

macro_rules! fingerprint {
    ($def:expr) => {
        fn type_def() -> &'static TypeDef {
            &$def
        }
        fn fingerprint() -> u64 {
            static FP: OnceLock<u64> = OnceLock::new();
            *FP.get_or_init(|| $def.fingerprint())
        }
    };
}

fn fp_check<M: LcmMessage>(r: &mut Reader<'_>) -> Result<(), DecodeError> {
    r.fingerprint(M::type_def().name, M::fingerprint())
}

/// `dairlib.lcmt_robot_output`: the robot's measured state.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RobotOutput {
    /// Time stamp (µs).
    pub utime: i64,
    /// Position coordinate names.
    pub position_names: Vec<String>,
    /// Positions (m, rad).
    pub position: Vec<f64>,
    /// Velocity coordinate names.
    pub velocity_names: Vec<String>,
    /// Velocities (m/s, rad/s).
    pub velocity: Vec<f64>,
    /// Actuator names.
    pub effort_names: Vec<String>,
    /// Measured actuator efforts (N m, N).
    pub effort: Vec<f64>,
    /// IMU acceleration (m/s²).
    pub imu_accel: [f64; 3],
}

impl LcmMessage for RobotOutput {
    fingerprint!(schema::ROBOT_OUTPUT);

    fn encode_into(&self, buf: &mut Vec<u8>) -> Result<(), EncodeError> {
        let np = count(&[
            ("position_names", self.position_names.len()),
            ("position", self.position.len()),
        ])?;
        let nv = count(&[
            ("velocity_names", self.velocity_names.len()),
            ("velocity", self.velocity.len()),
        ])?;
        let ne = count(&[
            ("effort_names", self.effort_names.len()),
            ("effort", self.effort.len()),
        ])?;
        let mut w = Writer { buf };
        w.u64(Self::fingerprint());
        w.i64(self.utime);
        w.i32(np);
        w.i32(nv);
        w.i32(ne);
        w.strings("position_names", &self.position_names)?;
        w.f64s(&self.position);
        w.strings("velocity_names", &self.velocity_names)?;
        w.f64s(&self.velocity);
        w.strings("effort_names", &self.effort_names)?;
        w.f64s(&self.effort);
        w.f64s(&self.imu_accel);
        Ok(())
    }

    fn decode_into(&mut self, bytes: &[u8]) -> Result<(), DecodeError> {
        let mut r = Reader::new(bytes);
        fp_check::<Self>(&mut r)?;
        self.utime = r.i64("utime")?;
        let np = r.i32("num_positions")?;
        let nv = r.i32("num_velocities")?;
        let ne = r.i32("num_efforts")?;
        // Each coordinate takes a string (>= 5 bytes) and a double.
        let np = r.check_count("num_positions", np, 13)?;
        let nv = r.check_count("num_velocities", nv, 13)?;
        let ne = r.check_count("num_efforts", ne, 13)?;
        r.strings("position_names", np, &mut self.position_names)?;
        r.f64s("position", np, &mut self.position)?;
        r.strings("velocity_names", nv, &mut self.velocity_names)?;
        r.f64s("velocity", nv, &mut self.velocity)?;
        r.strings("effort_names", ne, &mut self.effort_names)?;
        r.f64s("effort", ne, &mut self.effort)?;
        for a in &mut self.imu_accel {
            *a = r.f64("imu_accel")?;
        }
        r.finish()
    }
}

/// `dairlib.lcmt_robot_input`: actuator torques.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RobotInput {
    /// Time stamp (µs).
    pub utime: i64,
    /// Actuator names.
    pub effort_names: Vec<String>,
    /// Torques (N m) or forces (N).
    pub efforts: Vec<f64>,
}

impl LcmMessage for RobotInput {
    fingerprint!(schema::ROBOT_INPUT);

    fn encode_into(&self, buf: &mut Vec<u8>) -> Result<(), EncodeError> {
        let n = count(&[
            ("effort_names", self.effort_names.len()),
            ("efforts", self.efforts.len()),
        ])?;
        let mut w = Writer { buf };
        w.u64(Self::fingerprint());
        w.i64(self.utime);
        w.i32(n);
        w.strings("effort_names", &self.effort_names)?;
        w.f64s(&self.efforts);
        Ok(())
    }

    fn decode_into(&mut self, bytes: &[u8]) -> Result<(), DecodeError> {
        let mut r = Reader::new(bytes);
        fp_check::<Self>(&mut r)?;
        self.utime = r.i64("utime")?;
        let n = r.count("num_efforts", 13)?;
        r.strings("effort_names", n, &mut self.effort_names)?;
        r.f64s("efforts", n, &mut self.efforts)?;
        r.finish()
    }
}

/// `dairlib.lcmt_osc_qp_output` (nested in [`OscOutput`]).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct OscQpOutput {
    /// QP solve time (s).
    pub solve_time: f64,
    /// Input solution u (N m).
    pub u_sol: Vec<f64>,
    /// Contact forces λ_c (N).
    pub lambda_c_sol: Vec<f64>,
    /// Holonomic constraint forces λ_h (N).
    pub lambda_h_sol: Vec<f64>,
    /// Accelerations v̇.
    pub dv_sol: Vec<f64>,
    /// Soft-constraint slacks ε.
    pub epsilon_sol: Vec<f64>,
}

impl OscQpOutput {
    fn encode(&self, w: &mut Writer<'_>) -> Result<(), EncodeError> {
        let dims = [
            ("u_sol", self.u_sol.len()),
            ("lambda_c_sol", self.lambda_c_sol.len()),
            ("lambda_h_sol", self.lambda_h_sol.len()),
            ("dv_sol", self.dv_sol.len()),
            ("epsilon_sol", self.epsilon_sol.len()),
        ];
        for d in dims {
            w.i32(count(&[d])?);
        }
        w.f64(self.solve_time);
        for v in [
            &self.u_sol,
            &self.lambda_c_sol,
            &self.lambda_h_sol,
            &self.dv_sol,
            &self.epsilon_sol,
        ] {
            w.f64s(v);
        }
        Ok(())
    }

    fn decode(&mut self, r: &mut Reader<'_>) -> Result<(), DecodeError> {
        let names = [
            "u_dim",
            "lambda_c_dim",
            "lambda_h_dim",
            "v_dim",
            "epsilon_dim",
        ];
        let mut n = [0i32; 5];
        for (k, name) in names.iter().enumerate() {
            n[k] = r.i32(name)?;
        }
        self.solve_time = r.f64("solve_time")?;
        let fields = [
            "u_sol",
            "lambda_c_sol",
            "lambda_h_sol",
            "dv_sol",
            "epsilon_sol",
        ];
        let outs = [
            &mut self.u_sol,
            &mut self.lambda_c_sol,
            &mut self.lambda_h_sol,
            &mut self.dv_sol,
            &mut self.epsilon_sol,
        ];
        for ((out, field), (ni, name)) in outs.into_iter().zip(fields).zip(n.iter().zip(names)) {
            let ni = r.check_count(name, *ni, 8)?;
            r.f64s(field, ni, out)?;
        }
        Ok(())
    }
}

/// `dairlib.lcmt_osc_tracking_data` (nested in [`OscOutput`]).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct OscTrackingData {
    /// Objective name.
    pub name: String,
    /// Whether it was active this tick.
    pub is_active: bool,
    /// y (`y_dim`).
    pub y: Vec<f64>,
    /// y_des (`y_dim`).
    pub y_des: Vec<f64>,
    /// Error in y (`ydot_dim`).
    pub error_y: Vec<f64>,
    /// ẏ (`ydot_dim`).
    pub ydot: Vec<f64>,
    /// ẏ_des (`ydot_dim`).
    pub ydot_des: Vec<f64>,
    /// Error in ẏ (`ydot_dim`).
    pub error_ydot: Vec<f64>,
    /// ÿ_des (`ydot_dim`).
    pub yddot_des: Vec<f64>,
    /// Commanded ÿ (`ydot_dim`).
    pub yddot_command: Vec<f64>,
    /// ÿ of the QP solution (`ydot_dim`).
    pub yddot_command_sol: Vec<f64>,
}

impl OscTrackingData {
    fn encode(&self, w: &mut Writer<'_>) -> Result<(), EncodeError> {
        let y_dim = count(&[("y", self.y.len()), ("y_des", self.y_des.len())])?;
        let ydot_dim = count(&[
            ("error_y", self.error_y.len()),
            ("ydot", self.ydot.len()),
            ("ydot_des", self.ydot_des.len()),
            ("error_ydot", self.error_ydot.len()),
            ("yddot_des", self.yddot_des.len()),
            ("yddot_command", self.yddot_command.len()),
            ("yddot_command_sol", self.yddot_command_sol.len()),
        ])?;
        w.i32(y_dim);
        w.i32(ydot_dim);
        w.string("name", &self.name)?;
        w.bool(self.is_active);
        for v in [
            &self.y,
            &self.y_des,
            &self.error_y,
            &self.ydot,
            &self.ydot_des,
            &self.error_ydot,
            &self.yddot_des,
            &self.yddot_command,
            &self.yddot_command_sol,
        ] {
            w.f64s(v);
        }
        Ok(())
    }

    fn decode(&mut self, r: &mut Reader<'_>) -> Result<(), DecodeError> {
        let y_dim = r.i32("y_dim")?;
        let ydot_dim = r.i32("ydot_dim")?;
        r.string_into("name", &mut self.name)?;
        self.is_active = r.bool("is_active")?;
        let y_dim = r.check_count("y_dim", y_dim, 16)?;
        let ydot_dim = r.check_count("ydot_dim", ydot_dim, 56)?;
        r.f64s("y", y_dim, &mut self.y)?;
        r.f64s("y_des", y_dim, &mut self.y_des)?;
        let rest = [
            ("error_y", &mut self.error_y),
            ("ydot", &mut self.ydot),
            ("ydot_des", &mut self.ydot_des),
            ("error_ydot", &mut self.error_ydot),
            ("yddot_des", &mut self.yddot_des),
            ("yddot_command", &mut self.yddot_command),
            ("yddot_command_sol", &mut self.yddot_command_sol),
        ];
        for (field, out) in rest {
            r.f64s(field, ydot_dim, out)?;
        }
        Ok(())
    }
}

/// `dairlib.lcmt_osc_output`: one OSC tick's diagnostics.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct OscOutput {
    /// Time stamp (µs).
    pub utime: i64,
    /// FSM state.
    pub fsm_state: i32,
    /// The QP's solution.
    pub qp_output: OscQpOutput,
    /// Names of the tracking objectives.
    pub tracking_data_names: Vec<String>,
    /// Cost of each objective.
    pub tracking_costs: Vec<f64>,
    /// Regularization costs.
    pub regularization_costs: Vec<f64>,
    /// Their names.
    pub regularization_cost_names: Vec<String>,
    /// Per objective: its data.
    pub tracking_data: Vec<OscTrackingData>,
}

impl LcmMessage for OscOutput {
    fingerprint!(schema::OSC_OUTPUT);

    fn encode_into(&self, buf: &mut Vec<u8>) -> Result<(), EncodeError> {
        let nt = count(&[
            ("tracking_data_names", self.tracking_data_names.len()),
            ("tracking_costs", self.tracking_costs.len()),
            ("tracking_data", self.tracking_data.len()),
        ])?;
        let nr = count(&[
            ("regularization_costs", self.regularization_costs.len()),
            (
                "regularization_cost_names",
                self.regularization_cost_names.len(),
            ),
        ])?;
        let mut w = Writer { buf };
        w.u64(Self::fingerprint());
        w.i64(self.utime);
        w.i32(self.fsm_state);
        w.i32(nt);
        w.i32(nr);
        self.qp_output.encode(&mut w)?;
        w.strings("tracking_data_names", &self.tracking_data_names)?;
        w.f64s(&self.tracking_costs);
        w.f64s(&self.regularization_costs);
        w.strings("regularization_cost_names", &self.regularization_cost_names)?;
        for t in &self.tracking_data {
            t.encode(&mut w)?;
        }
        Ok(())
    }

    fn decode_into(&mut self, bytes: &[u8]) -> Result<(), DecodeError> {
        let mut r = Reader::new(bytes);
        fp_check::<Self>(&mut r)?;
        self.utime = r.i64("utime")?;
        self.fsm_state = r.i32("fsm_state")?;
        let nt = r.i32("num_tracking_data")?;
        let nr = r.i32("num_regularization_costs")?;
        self.qp_output.decode(&mut r)?;
        // A tracking datum takes a name (5), a cost (8) and >= 14 bytes of data.
        let nt = r.check_count("num_tracking_data", nt, 27)?;
        let nr = r.check_count("num_regularization_costs", nr, 13)?;
        r.strings("tracking_data_names", nt, &mut self.tracking_data_names)?;
        r.f64s("tracking_costs", nt, &mut self.tracking_costs)?;
        r.f64s("regularization_costs", nr, &mut self.regularization_costs)?;
        r.strings(
            "regularization_cost_names",
            nr,
            &mut self.regularization_cost_names,
        )?;
        self.tracking_data.resize_with(nt, Default::default);
        for t in &mut self.tracking_data {
            t.decode(&mut r)?;
        }
        r.finish()
    }
}

/// `dairlib.lcmt_object_state`: one object's pose and twist (free-body order, see
/// [`schema::OBJECT_STATE`]).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ObjectState {
    /// Time stamp of the measurement (µs).
    pub utime: i64,
    /// Which object (`[[world.objects]]` name).
    pub object_name: String,
    /// `[qw, qx, qy, qz, x, y, z]` (m).
    pub position: Vec<f64>,
    /// `[wx, wy, wz, vx, vy, vz]` (rad/s, m/s), world frame.
    pub velocity: Vec<f64>,
}

impl LcmMessage for ObjectState {
    fingerprint!(schema::OBJECT_STATE);

    fn encode_into(&self, buf: &mut Vec<u8>) -> Result<(), EncodeError> {
        let np = count(&[("position", self.position.len())])?;
        let nv = count(&[("velocity", self.velocity.len())])?;
        let mut w = Writer { buf };
        w.u64(Self::fingerprint());
        w.i64(self.utime);
        w.string("object_name", &self.object_name)?;
        w.i32(np);
        w.i32(nv);
        w.f64s(&self.position);
        w.f64s(&self.velocity);
        Ok(())
    }

    fn decode_into(&mut self, bytes: &[u8]) -> Result<(), DecodeError> {
        let mut r = Reader::new(bytes);
        fp_check::<Self>(&mut r)?;
        self.utime = r.i64("utime")?;
        r.string_into("object_name", &mut self.object_name)?;
        let np = r.i32("num_positions")?;
        let nv = r.i32("num_velocities")?;
        let np = r.check_count("num_positions", np, 8)?;
        let nv = r.check_count("num_velocities", nv, 8)?;
        r.f64s("position", np, &mut self.position)?;
        r.f64s("velocity", nv, &mut self.velocity)?;
        r.finish()
    }
}

/// `ctl.lcmt_supervisor_command`: `command` is `"clear"` (leave safe mode) on the control
/// channel, anything on the e-stop channel.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SupervisorCommand {
    /// Time stamp (µs).
    pub utime: i64,
    /// The command (`"clear"`, `"estop"`).
    pub command: String,
    /// Free text for the log.
    pub reason: String,
}

impl LcmMessage for SupervisorCommand {
    fingerprint!(schema::SUPERVISOR_COMMAND);

    fn encode_into(&self, buf: &mut Vec<u8>) -> Result<(), EncodeError> {
        let mut w = Writer { buf };
        w.u64(Self::fingerprint());
        w.i64(self.utime);
        w.string("command", &self.command)?;
        w.string("reason", &self.reason)
    }

    fn decode_into(&mut self, bytes: &[u8]) -> Result<(), DecodeError> {
        let mut r = Reader::new(bytes);
        fp_check::<Self>(&mut r)?;
        self.utime = r.i64("utime")?;
        r.string_into("command", &mut self.command)?;
        r.string_into("reason", &mut self.reason)?;
        r.finish()
    }
}
