//! Controllers of the pipeline (Diss. 3.3, ch. 4): the finite state machine that schedules
//! contact modes and nominal impacts ([`fsm`]). Controllers see only [`crate::model`] and
//! [`crate::plant`].

pub mod fsm;
