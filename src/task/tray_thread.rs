//! The tray's C3 MPC in a thread of its own, for runs on the wall clock against a robot
//! (`ctl run --endpoint`; [`super::controller::Controller::use_wall_clock`]).
//!
//! On the simulated clock the tray controller solves inline and models the solve's latency
//! (`super::tray`, architecture.md "Time"). Against a robot the 1 kHz loop cannot wait for a
//! 1-7 ms solve, so the solves run beside it, as in dairlib's hardware setup (Diss. 5.6: the C3
//! process gives a new plan at 30-60 Hz beside the 1 kHz OSC): the control loop sends the
//! starting state and the current target, keeps ticking on the plan it has, and takes the new
//! plan at the first tick after the solve has finished. The thread owns the MPC, so its warm
//! starts (Diss. 5.5.3) carry over between solves as inline.

use crate::control::c3::tray_mpc::TrayMpc;
use nalgebra::DVector;
use std::sync::mpsc::{channel, Receiver, Sender, TryRecvError};
use std::thread::JoinHandle;
use std::time::Instant;

/// A solve request: the starting LCS state, the desired state and the solver to use.
struct Job {
    x0: DVector<f64>,
    x_des: DVector<f64>,
    solver: usize,
}

/// What the tray controller keeps of a solve.
#[derive(Debug, Clone)]
pub struct SolvedPlan {
    /// The plan's knots `z_k = [x_k, λ_k, u_k]` (c3.md 2.5's z_sol, λ unscaled).
    pub z: Vec<DVector<f64>>,
    /// The final QP's forces per knot (unscaled; with `end_on_qp_step = false` the plan's λ
    /// are the last projection's instead, and the two differ by what the consensus left).
    pub lambda_qp: Vec<DVector<f64>>,
    /// Whether C3 fell back to an earlier plan.
    pub fallback: bool,
    /// max |z − δ| of the last ADMM iteration (scaled λ).
    pub consensus_residual: f64,
}

impl SolvedPlan {
    /// The last solve of `mpc`.
    pub fn of(mpc: &TrayMpc) -> Self {
        let c3 = mpc.c3();
        let p = c3.plan();
        SolvedPlan {
            z: p.z.clone(),
            lambda_qp: p.lambda.clone(),
            fallback: p.fallback,
            consensus_residual: c3.stats().consensus_residual,
        }
    }
}

/// A solve's outcome, or the solver's error.
pub type SolveResult = Result<SolvedPlan, String>;

/// A finished solve.
#[derive(Debug)]
pub struct Solved {
    /// What it gave.
    pub result: SolveResult,
    /// Wall time of the solve (s).
    pub wall: f64,
}

/// The MPC thread and its two channels.
#[derive(Debug)]
pub struct MpcThread {
    jobs: Option<Sender<Job>>,
    done: Receiver<Solved>,
    handle: Option<JoinHandle<()>>,
    /// The plant time at which the running solve started (`None`: idle).
    started: Option<f64>,
}

impl MpcThread {
    /// Moves `mpc` into a new thread.
    pub fn spawn(mut mpc: TrayMpc) -> std::io::Result<Self> {
        let (jobs, rx) = channel::<Job>();
        let (tx, done) = channel::<Solved>();
        let handle = std::thread::Builder::new()
            .name("tray-c3".into())
            .spawn(move || {
                for job in rx {
                    let start = Instant::now();
                    let set = mpc
                        .set_target(job.x_des)
                        .and_then(|()| mpc.select(job.solver));
                    let result = match set {
                        Ok(()) => match mpc.solve(&job.x0) {
                            Ok(_) => Ok(SolvedPlan::of(&mpc)),
                            Err(e) => Err(e.to_string()),
                        },
                        Err(e) => Err(e.to_string()),
                    };
                    let wall = start.elapsed().as_secs_f64();
                    if tx.send(Solved { result, wall }).is_err() {
                        return;
                    }
                }
            })?;
        Ok(Self {
            jobs: Some(jobs),
            done,
            handle: Some(handle),
            started: None,
        })
    }

    /// Whether a solve is running.
    pub fn busy(&self) -> bool {
        self.started.is_some()
    }

    /// Starts a solve at plant time `t` from `x0` toward `x_des` with the MPC's solver `solver`
    /// ([`TrayMpc::select`]). Returns `false` (and starts
    /// nothing) if one is running or the thread has ended.
    pub fn start(&mut self, t: f64, x0: DVector<f64>, x_des: DVector<f64>, solver: usize) -> bool {
        if self.busy() {
            return false;
        }
        let sent = self
            .jobs
            .as_ref()
            .is_some_and(|j| j.send(Job { x0, x_des, solver }).is_ok());
        if sent {
            self.started = Some(t);
        }
        sent
    }

    /// The finished solve and the plant time it started at, if there is one (never blocks).
    pub fn poll(&mut self) -> Option<(f64, Solved)> {
        let started = self.started?;
        let solved = match self.done.try_recv() {
            Ok(s) => s,
            Err(TryRecvError::Empty) => return None,
            // The thread ended (a panic in the solver): reported once, as a failed solve.
            Err(TryRecvError::Disconnected) => Solved {
                result: Err("the C3 thread stopped".into()),
                wall: 0.0,
            },
        };
        self.started = None;
        Some((started, solved))
    }
}

impl Drop for MpcThread {
    fn drop(&mut self) {
        // Closing the job channel ends the thread after its current solve.
        self.jobs = None;
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}
