//! Controllers: the operational space controller ([`osc`]) with impact-invariant projection.
//! Controllers see only the model and measured states, never the simulator (layering).

pub mod osc;
