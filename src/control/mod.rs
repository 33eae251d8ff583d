//! Controllers: the operational space controller ([`osc`]) with impact-invariant projection,
//! its dense warm-started QP solver ([`qp`]), the time-based finite state machine ([`fsm`]) and
//! the contact-implicit MPC C3 ([`c3`]).
//! Controllers see only the model and measured states, never the simulator (layering).

pub mod c3;
pub mod fsm;
pub mod osc;
pub mod qp;
