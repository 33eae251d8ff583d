//! One MPC cycle of the tray tasks (Diss. §5.5, c3.md §6.1): the LCS is re-linearised at the
//! measured state ([`TrayModel::lcs`]), the target is updated with the quaternion handling of
//! Diss. 5.7.6 ([`tray_target`]) and C3 solves from the measured state.
//!
//! A task may give some of its targets another C3 (e.g. another projection, c3.md §3): the MPC
//! then keeps one solver per setting, each with its own warm starts (Diss. 5.5.3), and solves
//! with the one selected.

use super::lcs::Lcs;
use super::solver::{C3Costs, C3Options, C3Plan, C3};
use super::tray::{tray_target, TrayModel, NX};
use super::C3Error;
use nalgebra::DVector;

/// The tray MPC: model, C3 solvers (one selected), target.
#[derive(Debug)]
pub struct TrayMpc {
    model: TrayModel,
    solvers: Vec<C3>,
    active: usize,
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
            solvers: vec![c3],
            active: 0,
            horizon,
            dt,
            x_des,
            orientation_gain,
        })
    }

    /// Adds another C3 solver over the same model and horizon (with its own costs, whose
    /// targets are replaced as [`Self::solve`] does, and options); returns its index for
    /// [`Self::select`]. The solver in use does not change.
    pub fn add_solver(&mut self, costs: C3Costs, options: C3Options) -> Result<usize, C3Error> {
        let lcs = self.model.lcs(&self.x_des, self.horizon, self.dt)?;
        self.solvers.push(C3::new(lcs, costs, options)?);
        Ok(self.solvers.len() - 1)
    }

    /// Selects the solver `index` (0: the one given to [`Self::new`]) for the next solves.
    pub fn select(&mut self, index: usize) -> Result<(), C3Error> {
        if index >= self.solvers.len() {
            return Err(C3Error::Setting(format!(
                "solver {index} of {}",
                self.solvers.len()
            )));
        }
        self.active = index;
        Ok(())
    }

    /// Index of the solver in use.
    pub fn selected(&self) -> usize {
        self.active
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
        let c3 = &mut self.solvers[self.active];
        c3.update_lcs(lcs)?;
        let t = tray_target(x, &self.x_des, self.orientation_gain);
        c3.set_target(vec![t; self.horizon + 1])?;
        c3.solve(x)
    }

    /// The C3 solver in use (plan, statistics, options).
    pub fn c3(&self) -> &C3 {
        &self.solvers[self.active]
    }

    /// The model.
    pub fn model(&self) -> &TrayModel {
        &self.model
    }
}
