//! Rigid-body model: spatial algebra, URDF loading, kinematics and dynamics.
