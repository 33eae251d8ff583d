//! LCM type definitions as data, and their fingerprints by lcm-gen's hash rules
//! (ecosystem.md §1.5; lcm-proj/lcm:lcmgen/lcmgen.c `hash_update`, `hash_string_update`,
//! `lcm_struct_hash`).
//!
//! A [`TypeDef`] is the content of a `.lcm` file: members in declaration order, each with a
//! primitive or struct type and its dimensions (a constant or an earlier integer member). The
//! fingerprint is never written by hand: [`TypeDef::fingerprint`] computes it from the definition,
//! so a changed definition changes the wire hash exactly as `lcm-gen` would.
//!
//! Base hash `K_T`: `v = 0x12345678`; per member: `hsu(name)`, `hsu(type name)` for primitives
//! only, `hu(ndims)`, then per dimension `hu(mode)` (0 const, 1 variable) and `hsu(size text)`;
//! `hu(v, c) = ((v << 8) ^ (v >> 55)) + c` on i64 with an arithmetic shift and wrapping add.
//! Recursive fingerprint: `F(T, parents) = rotl1(K_T + Σ F(member struct, parents + T))`, one
//! term per struct member occurrence, and 0 for a type already among the parents.

/// A primitive LCM type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Prim {
    /// `int8_t`
    Int8,
    /// `int16_t`
    Int16,
    /// `int32_t`
    Int32,
    /// `int64_t`
    Int64,
    /// `byte`
    Byte,
    /// `boolean`
    Boolean,
    /// `float`
    Float,
    /// `double`
    Double,
    /// `string`
    String,
}

impl Prim {
    /// The type name as written in `.lcm` files (and hashed).
    pub fn lcm_name(self) -> &'static str {
        match self {
            Prim::Int8 => "int8_t",
            Prim::Int16 => "int16_t",
            Prim::Int32 => "int32_t",
            Prim::Int64 => "int64_t",
            Prim::Byte => "byte",
            Prim::Boolean => "boolean",
            Prim::Float => "float",
            Prim::Double => "double",
            Prim::String => "string",
        }
    }
}

/// A member's type.
#[derive(Debug, Clone, Copy)]
pub enum Ty {
    /// A primitive.
    Prim(Prim),
    /// A nested struct (encoded inline, no fingerprint of its own).
    Struct(&'static TypeDef),
}

/// One array dimension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dim {
    /// A constant size, as its literal text (e.g. `"3"`).
    Const(&'static str),
    /// The name of an earlier integer member holding the size.
    Var(&'static str),
}

/// A member of a struct.
#[derive(Debug, Clone, Copy)]
pub struct Member {
    /// Member name.
    pub name: &'static str,
    /// Element type.
    pub ty: Ty,
    /// Dimensions (empty: a scalar).
    pub dims: &'static [Dim],
}

/// An LCM struct definition (`package.name { members }`); `const` members are left out: they
/// are neither encoded nor hashed.
#[derive(Debug)]
pub struct TypeDef {
    /// Package (`dairlib`); not hashed.
    pub package: &'static str,
    /// Struct name; not hashed.
    pub name: &'static str,
    /// Members in declaration order.
    pub members: &'static [Member],
}

fn hu(v: i64, c: i64) -> i64 {
    ((v << 8) ^ (v >> 55)).wrapping_add(c)
}

fn hsu(mut v: i64, s: &str) -> i64 {
    v = hu(v, s.len() as i64);
    for b in s.bytes() {
        // lcmgen.c hashes `char` values, signed on the platforms lcm-gen is built for.
        v = hu(v, i64::from(b as i8));
    }
    v
}

impl TypeDef {
    /// The base hash `K_T` of this struct alone.
    pub fn base_hash(&self) -> u64 {
        let mut v: i64 = 0x1234_5678;
        for m in self.members {
            v = hsu(v, m.name);
            if let Ty::Prim(p) = m.ty {
                v = hsu(v, p.lcm_name());
            }
            v = hu(v, m.dims.len() as i64);
            for d in m.dims {
                let (mode, text) = match d {
                    Dim::Const(t) => (0, *t),
                    Dim::Var(t) => (1, *t),
                };
                v = hu(v, mode);
                v = hsu(v, text);
            }
        }
        v as u64
    }

    fn hash_with(&'static self, parents: &mut Vec<&'static TypeDef>) -> u64 {
        if parents.iter().any(|p| std::ptr::eq(*p, self)) {
            return 0;
        }
        parents.push(self);
        let mut v = self.base_hash();
        for m in self.members {
            if let Ty::Struct(t) = m.ty {
                v = v.wrapping_add(t.hash_with(parents));
            }
        }
        parents.pop();
        v.rotate_left(1)
    }

    /// The fingerprint sent as the first 8 bytes of an encoded message.
    pub fn fingerprint(&'static self) -> u64 {
        self.hash_with(&mut Vec::new())
    }

    /// Full name `package.name`.
    pub fn full_name(&self) -> String {
        if self.package.is_empty() {
            self.name.to_string()
        } else {
            format!("{}.{}", self.package, self.name)
        }
    }

    /// The definition as `.lcm` source text (for logs and for `lcm-gen` in interop tests).
    pub fn lcm_text(&self) -> String {
        let mut s = String::new();
        if !self.package.is_empty() {
            s.push_str(&format!("package {};\n\n", self.package));
        }
        s.push_str(&format!("struct {}\n{{\n", self.name));
        for m in self.members {
            let ty = match m.ty {
                Ty::Prim(p) => p.lcm_name().to_string(),
                Ty::Struct(t) => t.name.to_string(),
            };
            s.push_str(&format!("  {ty} {}", m.name));
            for d in m.dims {
                let (Dim::Const(t) | Dim::Var(t)) = d;
                s.push_str(&format!("[{t}]"));
            }
            s.push_str(";\n");
        }
        s.push_str("}\n");
        s
    }
}

const fn scalar(name: &'static str, p: Prim) -> Member {
    Member {
        name,
        ty: Ty::Prim(p),
        dims: &[],
    }
}

const fn array(name: &'static str, p: Prim, dims: &'static [Dim]) -> Member {
    Member {
        name,
        ty: Ty::Prim(p),
        dims,
    }
}

/// `dairlib.lcmt_robot_output` (DAIRLab/dairlib:lcmtypes/lcmt_robot_output.lcm, ecosystem.md §1.7).
pub static ROBOT_OUTPUT: TypeDef = TypeDef {
    package: "dairlib",
    name: "lcmt_robot_output",
    members: &[
        scalar("utime", Prim::Int64),
        scalar("num_positions", Prim::Int32),
        scalar("num_velocities", Prim::Int32),
        scalar("num_efforts", Prim::Int32),
        array("position_names", Prim::String, &[Dim::Var("num_positions")]),
        array("position", Prim::Double, &[Dim::Var("num_positions")]),
        array(
            "velocity_names",
            Prim::String,
            &[Dim::Var("num_velocities")],
        ),
        array("velocity", Prim::Double, &[Dim::Var("num_velocities")]),
        array("effort_names", Prim::String, &[Dim::Var("num_efforts")]),
        array("effort", Prim::Double, &[Dim::Var("num_efforts")]),
        array("imu_accel", Prim::Double, &[Dim::Const("3")]),
    ],
};

/// `dairlib.lcmt_robot_input` (DAIRLab/dairlib:lcmtypes/lcmt_robot_input.lcm).
pub static ROBOT_INPUT: TypeDef = TypeDef {
    package: "dairlib",
    name: "lcmt_robot_input",
    members: &[
        scalar("utime", Prim::Int64),
        scalar("num_efforts", Prim::Int32),
        array("effort_names", Prim::String, &[Dim::Var("num_efforts")]),
        array("efforts", Prim::Double, &[Dim::Var("num_efforts")]),
    ],
};

/// `dairlib.lcmt_osc_qp_output`.
pub static OSC_QP_OUTPUT: TypeDef = TypeDef {
    package: "dairlib",
    name: "lcmt_osc_qp_output",
    members: &[
        scalar("u_dim", Prim::Int32),
        scalar("lambda_c_dim", Prim::Int32),
        scalar("lambda_h_dim", Prim::Int32),
        scalar("v_dim", Prim::Int32),
        scalar("epsilon_dim", Prim::Int32),
        scalar("solve_time", Prim::Double),
        array("u_sol", Prim::Double, &[Dim::Var("u_dim")]),
        array("lambda_c_sol", Prim::Double, &[Dim::Var("lambda_c_dim")]),
        array("lambda_h_sol", Prim::Double, &[Dim::Var("lambda_h_dim")]),
        array("dv_sol", Prim::Double, &[Dim::Var("v_dim")]),
        array("epsilon_sol", Prim::Double, &[Dim::Var("epsilon_dim")]),
    ],
};

/// `dairlib.lcmt_osc_tracking_data`.
pub static OSC_TRACKING_DATA: TypeDef = TypeDef {
    package: "dairlib",
    name: "lcmt_osc_tracking_data",
    members: &[
        scalar("y_dim", Prim::Int32),
        scalar("ydot_dim", Prim::Int32),
        scalar("name", Prim::String),
        scalar("is_active", Prim::Boolean),
        array("y", Prim::Double, &[Dim::Var("y_dim")]),
        array("y_des", Prim::Double, &[Dim::Var("y_dim")]),
        array("error_y", Prim::Double, &[Dim::Var("ydot_dim")]),
        array("ydot", Prim::Double, &[Dim::Var("ydot_dim")]),
        array("ydot_des", Prim::Double, &[Dim::Var("ydot_dim")]),
        array("error_ydot", Prim::Double, &[Dim::Var("ydot_dim")]),
        array("yddot_des", Prim::Double, &[Dim::Var("ydot_dim")]),
        array("yddot_command", Prim::Double, &[Dim::Var("ydot_dim")]),
        array("yddot_command_sol", Prim::Double, &[Dim::Var("ydot_dim")]),
    ],
};

/// `dairlib.lcmt_osc_output`: the OSC's per-tick diagnostics (ecosystem.md §1.7).
pub static OSC_OUTPUT: TypeDef = TypeDef {
    package: "dairlib",
    name: "lcmt_osc_output",
    members: &[
        scalar("utime", Prim::Int64),
        scalar("fsm_state", Prim::Int32),
        scalar("num_tracking_data", Prim::Int32),
        scalar("num_regularization_costs", Prim::Int32),
        Member {
            name: "qp_output",
            ty: Ty::Struct(&OSC_QP_OUTPUT),
            dims: &[],
        },
        array(
            "tracking_data_names",
            Prim::String,
            &[Dim::Var("num_tracking_data")],
        ),
        array(
            "tracking_costs",
            Prim::Double,
            &[Dim::Var("num_tracking_data")],
        ),
        array(
            "regularization_costs",
            Prim::Double,
            &[Dim::Var("num_regularization_costs")],
        ),
        array(
            "regularization_cost_names",
            Prim::String,
            &[Dim::Var("num_regularization_costs")],
        ),
        Member {
            name: "tracking_data",
            ty: Ty::Struct(&OSC_TRACKING_DATA),
            dims: &[Dim::Var("num_tracking_data")],
        },
    ],
};

/// `dairlib.lcmt_object_state` (DAIRLab/dairlib:lcmtypes/lcmt_object_state.lcm): the pose and
/// twist of one tracked object (the tray of Diss. ch. 5, from its AprilTags, 5.6.1). No names:
/// a free body's coordinates in Drake's order, `position = [qw, qx, qy, qz, x, y, z]`,
/// `velocity = [wx, wy, wz, vx, vy, vz]`, angular and linear velocity in the world frame.
pub static OBJECT_STATE: TypeDef = TypeDef {
    package: "dairlib",
    name: "lcmt_object_state",
    members: &[
        scalar("utime", Prim::Int64),
        scalar("object_name", Prim::String),
        scalar("num_positions", Prim::Int32),
        scalar("num_velocities", Prim::Int32),
        array("position", Prim::Double, &[Dim::Var("num_positions")]),
        array("velocity", Prim::Double, &[Dim::Var("num_velocities")]),
    ],
};

/// `ctl.lcmt_supervisor_command`: a command to the safety supervisor, on its control channel
/// (`command = "clear"` leaves safe mode) or its e-stop channel (any valid message trips it).
/// Not a dairlib type.
pub static SUPERVISOR_COMMAND: TypeDef = TypeDef {
    package: "ctl",
    name: "lcmt_supervisor_command",
    members: &[
        scalar("utime", Prim::Int64),
        scalar("command", Prim::String),
        scalar("reason", Prim::String),
    ],
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fingerprints_match_lcm_gen() {
        // ecosystem.md §1.5, computed by lcm-gen 1.5.3.
        assert_eq!(ROBOT_OUTPUT.base_hash(), 0xaa78_0c82_226a_c6e0);
        assert_eq!(ROBOT_OUTPUT.fingerprint(), 0x54f0_1904_44d5_8dc1);
        assert_eq!(ROBOT_INPUT.base_hash(), 0x5ed0_a620_7a35_72ae);
        assert_eq!(ROBOT_INPUT.fingerprint(), 0xbda1_4c40_f46a_e55c);
        assert_eq!(OSC_OUTPUT.base_hash(), 0x46bc_88e6_2875_043d);
        assert_eq!(OSC_OUTPUT.fingerprint(), 0xe42e_3e7e_a77f_7000);
        assert_eq!(OSC_QP_OUTPUT.base_hash(), 0xe159_9548_e123_53db);
        assert_eq!(OSC_QP_OUTPUT.fingerprint(), 0xc2b3_2a91_c246_a7b7);
        assert_eq!(OSC_TRACKING_DATA.base_hash(), 0x3453_b5e3_b482_0606);
        assert_eq!(OSC_TRACKING_DATA.fingerprint(), 0x68a7_6bc7_6904_0c0c);
        // lcm-gen 1.5.3 (`--python`) of DAIRLab/dairlib:lcmtypes/lcmt_object_state.lcm.
        assert_eq!(OBJECT_STATE.base_hash(), 0x0327_0ae9_abb3_a1c9);
        assert_eq!(OBJECT_STATE.fingerprint(), 0x064e_15d3_5767_4392);
    }

    #[test]
    fn lcm_text_lists_members_in_order() {
        let t = ROBOT_INPUT.lcm_text();
        assert!(t.contains("package dairlib;"));
        assert!(t.contains("  string effort_names[num_efforts];\n  double efforts[num_efforts];"));
    }
}
