//! Controllers: the operational space controller ([`osc`]) with impact-invariant projection,
//! its dense warm-started QP solver ([`qp`]) and the time-based finite state machine ([`fsm`]).
//! Controllers see only the model and measured states, never the simulator (layering).

pub mod fsm;
pub mod osc;
pub mod qp;
