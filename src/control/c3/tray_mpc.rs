//! One MPC cycle of the tray tasks (Diss. §5.5, c3.md §6.1): the LCS is re-linearised at the
//! measured state ([`TrayModel::lcs`]), the target is updated with the quaternion handling of
//! Diss. 5.7.6 ([`tray_target`]) and C3 solves from the measured state.

use super::lcs::Lcs;
use super::solver::{C3Costs, C3Options, C3Plan, C3};
use super::tray::{tray_target, TrayModel, NX};
use super::C3Error;
use nalgebra::DVector;

/// The tray MPC: model, C3 solver, target.
#[derive(Debug)]
pub struct TrayMpc {
    model: TrayModel,
    c3: C3,
    horizon: usize,
    dt: f64,
    x_des: DVector<f64>,
    orientation_gain: Option<f64>,
}

impl TrayMpc {
    /// An MPC for `model` with horizon and step, costs (their targets are replaced by `x_des`)
    /// and options; the LCS is first linearised at `x_des`.
    pub fn new(
        model: TrayModel,
        horizon: usize,
        dt: f64,
        costs: C3Costs,
        options: C3Options,
        x_des: DVector<f64>,
        orientation_gain: Option<f64>,
    ) -> Result<Self, C3Error> {
        model.check()?;
        if x_des.len() != NX {
            return Err(C3Error::Setting(format!(
                "tray target must have {NX} entries, got {}",
                x_des.len()
            )));
        }
        let lcs = model.lcs(&x_des, horizon, dt)?;
        let c3 = C3::new(lcs, costs, options)?;
        Ok(Self {
            model,
            c3,
            horizon,
            dt,
            x_des,
            orientation_gain,
        })
    }

    /// Replaces the desired state.
    pub fn set_target(&mut self, x_des: DVector<f64>) -> Result<(), C3Error> {
        if x_des.len() != NX {
            return Err(C3Error::Setting(format!(
                "tray target must have {NX} entries, got {}",
                x_des.len()
            )));
        }
        self.x_des = x_des;
        Ok(())
    }

    /// The LCS linearised at `x` (unscaled).
    pub fn lcs_at(&self, x: &DVector<f64>) -> Result<Lcs, C3Error> {
        self.model.lcs(x, self.horizon, self.dt)
    }

    /// One cycle from the measured state x: re-linearise, update the target, solve.
    pub fn solve(&mut self, x: &DVector<f64>) -> Result<&C3Plan, C3Error> {
        let lcs = self.lcs_at(x)?;
        self.c3.update_lcs(lcs)?;
        let t = tray_target(x, &self.x_des, self.orientation_gain);
        self.c3.set_target(vec![t; self.horizon + 1])?;
        self.c3.solve(x)
    }

    /// The C3 solver (plan, statistics, options).
    pub fn c3(&self) -> &C3 {
        &self.c3
    }

    /// The model.
    pub fn model(&self) -> &TrayModel {
        &self.model
    }
}
