//! Operational space control (Diss. 3.3) and the impact-invariant projection of its feedback
//! (Diss. 4.2).

pub mod impact_invariant;
