//! One aerodynamic evaluation of K plates over a frozen wake: circulations from the no-penetration and
//! Kelvin conditions, then unsteady-Bernoulli loads (MODEL.md, "Shedding", "Loads").
//!
//! The system keeps the committed state of the last time level t_n (bound circulations, trailing-edge
//! positions, poses and the wake). `evaluate` solves a trial state at t_n + τ without changing it;
//! `commit` makes the last evaluation the new time level and sheds its vortices into the wake.

use crate::fmm::{self, SourceTree};
use crate::kernel;
use crate::lattice::{self, Frame, Plate, Pose};
use crate::wake::Wake;
use nalgebra::{DMatrix, DVector};

/// How velocities induced by the wake are summed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WakeSolver {
    Direct,
    Fmm,
    /// The FMM where it is cheaper at the tolerance (fmm::auto_uses_fmm), else direct.
    Auto,
}

/// Wake size from which "auto" evaluates the wake at the plate points with the FMM: that of the
/// convection with a core ([`fmm::AUTO_CROSSOVER_CORE`]), so that from there on one tree serves
/// the whole step.
pub const PLATE_FMM_FROM: usize = fmm::AUTO_CROSSOVER_CORE;

/// Physical and numerical settings of the flow.
#[derive(Clone, Copy, Debug)]
pub struct Flow {
    /// Free-stream speed U∞ (m/s) along +x.
    pub u_inf: f64,
    /// Air density ρ (kg/m³).
    pub rho: f64,
    /// Core at points on the plates (m); 0 is the singular kernel (MODEL.md default).
    pub delta_plate: f64,
    /// Krasny core for velocities at wake vortices (m).
    pub delta_wake: f64,
    /// Summation of wake-induced velocities, and the FMM's relative tolerance.
    pub solver: WakeSolver,
    pub tol: f64,
    /// Optional far-wake cutoff (m downstream of a plate's reference point). Vortices beyond it are
    /// merged into one fixed far vortex per plate at (x_ref + cutoff, y_ref), so each plate's total
    /// circulation is kept. None (the default of MODEL.md) keeps the whole wake.
    pub cutoff: Option<f64>,
}

impl Flow {
    fn use_fmm(&self, targets: usize, sources: usize, delta: f64, extent: f64) -> bool {
        match self.solver {
            WakeSolver::Direct => false,
            WakeSolver::Fmm => sources > 0,
            WakeSolver::Auto => fmm::auto_uses_fmm(targets, sources, delta, self.tol, extent),
        }
    }
}

/// The outcome of one evaluation at t_n + τ.
#[derive(Clone, Debug, Default)]
pub struct Evaluation {
    pub tau: f64,
    pub poses: Vec<Pose>,
    /// Bound circulations, plate after plate (m²/s).
    pub gamma: Vec<f64>,
    /// Circulation and position of the vortex each plate sheds.
    pub shed_gamma: Vec<f64>,
    pub shed_x: Vec<f64>,
    pub shed_y: Vec<f64>,
    /// Pressure jump of every element (Pa).
    pub dp: Vec<f64>,
    /// Lift (N/m, +y) and moment about the reference point (N m/m, nose-up) per plate.
    pub lift: Vec<f64>,
    pub moment: Vec<f64>,
}

/// Errors that the bindings turn into Python exceptions.
#[derive(Debug)]
pub enum AeroError {
    Singular,
    Shape(String),
}

pub struct AeroSystem {
    pub plates: Vec<Plate>,
    pub flow: Flow,
    pub wake: Wake,
    diag: Vec<Vec<f64>>,
    offs: Vec<usize>,
    /// Committed state at t_n.
    pub step: u32,
    pub gamma_prev: Vec<f64>,
    pub poses_prev: Vec<Pose>,
    te_prev: Vec<(f64, f64)>,
    pub last: Option<Evaluation>,
    /// Far vortex of each plate (only with a cutoff): position and accumulated circulation.
    pub far: Vec<(f64, f64, f64)>,
    /// The frozen wake (plus far vortices) as a source tree, and how many wake vortices it holds,
    /// built once per step when the FMM is used
    /// for the plate points, and reused by every coupling iteration of the step.
    frozen: Option<(SourceTree, usize)>,
    /// After a commit: the step's frozen-wake tree and how many wake vortices it holds (the far
    /// vortices follow them in it), for the convection that comes next.
    frozen_for_convect: Option<(SourceTree, usize)>,
}

impl AeroSystem {
    /// A system at rest-state t = 0 with the plates at `poses`, no circulation and an empty wake.
    pub fn new(plates: Vec<Plate>, flow: Flow, poses: Vec<Pose>) -> Result<Self, AeroError> {
        if poses.len() != plates.len() {
            return Err(AeroError::Shape(format!(
                "{} poses for {} plates",
                poses.len(),
                plates.len()
            )));
        }
        let diag = plates
            .iter()
            .map(|p| p.self_influence(flow.delta_plate))
            .collect();
        let mut offs = Vec::with_capacity(plates.len());
        let mut acc = 0;
        for p in &plates {
            offs.push(acc);
            acc += p.n;
        }
        let te_prev = plates
            .iter()
            .zip(&poses)
            .map(|(p, q)| p.frame(q).point(p.s_te))
            .collect();
        Ok(AeroSystem {
            diag,
            offs,
            gamma_prev: vec![0.0; acc],
            poses_prev: poses,
            te_prev,
            step: 0,
            wake: Wake::default(),
            last: None,
            far: plates
                .iter()
                .map(|p| (p.x_ref + flow.cutoff.unwrap_or(0.0), p.y_ref, 0.0))
                .collect(),
            frozen: None,
            frozen_for_convect: None,
            plates,
            flow,
        })
    }

    pub fn n_bound(&self) -> usize {
        self.gamma_prev.len()
    }

    pub fn frames(&self, poses: &[Pose]) -> Vec<Frame> {
        self.plates
            .iter()
            .zip(poses)
            .map(|(p, q)| p.frame(q))
            .collect()
    }

    /// Bound vortex positions at the committed poses, with their circulations.
    pub fn bound_vortices(&self) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let frames = self.frames(&self.poses_prev);
        let mut x = Vec::with_capacity(self.n_bound());
        let mut y = Vec::with_capacity(self.n_bound());
        for (p, f) in self.plates.iter().zip(&frames) {
            for &s in &p.s_vp {
                let (a, b) = f.point(s);
                x.push(a);
                y.push(b);
            }
        }
        (x, y, self.gamma_prev.clone())
    }

    /// Where each plate sheds its vortex at t_n + τ: 25 % of the way from the new trailing edge to
    /// the fluid that left the old trailing edge, r_TE(t_n) + U∞ τ x̂.
    fn shed_positions(&self, frames: &[Frame], tau: f64) -> Vec<(f64, f64)> {
        self.plates
            .iter()
            .zip(frames)
            .zip(&self.te_prev)
            .map(|((p, f), &(xo, yo))| {
                let (xt, yt) = f.point(p.s_te);
                (
                    xt + 0.25 * (xo + self.flow.u_inf * tau - xt),
                    yt + 0.25 * (yo - yt),
                )
            })
            .collect()
    }

    /// The influence matrix at `poses` and time offset τ (for tests and the NumPy oracle).
    pub fn influence_matrix(&self, poses: &[Pose], tau: f64) -> (usize, Vec<f64>) {
        let frames = self.frames(poses);
        let shed = self.shed_positions(&frames, tau);
        lattice::assemble(
            &self.plates,
            &frames,
            &self.diag,
            &shed,
            self.flow.delta_plate,
        )
    }

    /// Solve the circulations and loads at t_n + τ for trial `poses`, over the frozen wake.
    pub fn evaluate(&mut self, poses: &[Pose], tau: f64) -> Result<&Evaluation, AeroError> {
        let kp = self.plates.len();
        if poses.len() != kp {
            return Err(AeroError::Shape(format!(
                "{} poses for {} plates",
                poses.len(),
                kp
            )));
        }
        let nb = self.n_bound();
        let frames = self.frames(poses);
        let shed = self.shed_positions(&frames, tau);

        // Control points, then vortex points, of every plate: one kernel call for the wake's velocity.
        let mut tx = Vec::with_capacity(2 * nb);
        let mut ty = Vec::with_capacity(2 * nb);
        for (p, f) in self.plates.iter().zip(&frames) {
            for &s in &p.s_cp {
                let (a, b) = f.point(s);
                tx.push(a);
                ty.push(b);
            }
        }
        for (p, f) in self.plates.iter().zip(&frames) {
            for &s in &p.s_vp {
                let (a, b) = f.point(s);
                tx.push(a);
                ty.push(b);
            }
        }
        let mut uw = vec![0.0; 2 * nb];
        let mut vw = vec![0.0; 2 * nb];
        self.frozen_wake_velocity(&tx, &ty, &mut uw, &mut vw);

        // No-penetration at every CP, Kelvin per plate.
        let (size, a) = lattice::assemble(
            &self.plates,
            &frames,
            &self.diag,
            &shed,
            self.flow.delta_plate,
        );
        let mut rhs = DVector::<f64>::zeros(size);
        for (p, (plate, f)) in self.plates.iter().zip(&frames).enumerate() {
            for j in 0..plate.n {
                let i = self.offs[p] + j;
                let (vpx, vpy) = f.velocity(plate.s_cp[j]);
                let ux = self.flow.u_inf + uw[i] - vpx;
                let uy = vw[i] - vpy;
                rhs[i] = -(ux * f.nx + uy * f.ny);
            }
            rhs[nb + p] = self.gamma_prev[self.offs[p]..self.offs[p] + plate.n]
                .iter()
                .sum();
        }
        let amat = DMatrix::from_row_slice(size, size, &a);
        let sol = amat.lu().solve(&rhs).ok_or(AeroError::Singular)?;
        let gamma: Vec<f64> = sol.as_slice()[..nb].to_vec();
        let shed_gamma: Vec<f64> = sol.as_slice()[nb..].to_vec();

        // Loads. V_m at VP_k: free stream + wake + other plates' bound vortices + all shed vortices.
        // The plate's own other vortices induce a velocity normal to the plate (they are collinear with
        // VP_k), so they add nothing to V_m·t̂ and are left out.
        let d2 = self.flow.delta_plate * self.flow.delta_plate;
        let mut dp = vec![0.0; nb];
        let mut lift = vec![0.0; kp];
        let mut moment = vec![0.0; kp];
        let mut bx = Vec::with_capacity(nb);
        let mut by = Vec::with_capacity(nb);
        for k in 0..nb {
            bx.push(tx[nb + k]);
            by.push(ty[nb + k]);
        }
        let sx: Vec<f64> = shed.iter().map(|s| s.0).collect();
        let sy: Vec<f64> = shed.iter().map(|s| s.1).collect();
        for (p, (plate, f)) in self.plates.iter().zip(&frames).enumerate() {
            let o = self.offs[p];
            let mut phi = 0.0;
            let mut phi_prev = 0.0;
            for k in 0..plate.n {
                let i = o + k;
                let (x, y) = (bx[i], by[i]);
                let mut um = self.flow.u_inf + uw[nb + i];
                let mut vm = vw[nb + i];
                for (q, other) in self.plates.iter().enumerate() {
                    if q != p {
                        let oq = self.offs[q];
                        let (du, dv) = kernel::velocity_at(
                            x,
                            y,
                            &bx[oq..oq + other.n],
                            &by[oq..oq + other.n],
                            &gamma[oq..oq + other.n],
                            d2,
                        );
                        um += du;
                        vm += dv;
                    }
                }
                let (du, dv) = kernel::velocity_at(x, y, &sx, &sy, &shed_gamma, d2);
                um += du;
                vm += dv;
                let (vpx, vpy) = f.velocity(plate.s_vp[k]);
                let tang = (um - vpx) * f.tx + (vm - vpy) * f.ty;
                phi += gamma[i];
                phi_prev += self.gamma_prev[i];
                let dpk = self.flow.rho * (tang * gamma[i] / plate.dx + (phi - phi_prev) / tau);
                dp[i] = dpk;
                lift[p] += dpk * plate.dx * f.ny;
                moment[p] -= plate.s_vp[k] * dpk * plate.dx;
            }
        }
        self.last = Some(Evaluation {
            tau,
            poses: poses.to_vec(),
            gamma,
            shed_gamma,
            shed_x: sx,
            shed_y: sy,
            dp,
            lift,
            moment,
        });
        Ok(self.last.as_ref().unwrap())
    }

    /// The frozen wake of a step as an FMM source tree: the first `m` wake vortices, then the far
    /// vortices (if a cutoff is set), with leaves sized for the wake's core (the convection at the
    /// end of the step evaluates it with δ_wake). Deterministic: the same state gives the same tree.
    fn frozen_tree(&self, m: usize) -> SourceTree {
        let mut x = self.wake.x[..m].to_vec();
        let mut y = self.wake.y[..m].to_vec();
        let mut g = self.wake.gamma[..m].to_vec();
        if self.flow.cutoff.is_some() {
            for &(fx, fy, fg) in &self.far {
                x.push(fx);
                y.push(fy);
                g.push(fg);
            }
        }
        let params = fmm::FmmParams {
            leaf_size: if self.flow.delta_wake != 0.0 {
                fmm::DEFAULT_LEAF_SIZE_CORE
            } else {
                fmm::DEFAULT_LEAF_SIZE
            },
            ..fmm::FmmParams::default()
        };
        SourceTree::with_params(&x, &y, &g, self.flow.delta_plate, self.flow.tol, params)
    }

    /// Velocity of the frozen wake at plate points (core δ_plate). With the FMM, the source tree is
    /// built on the first call of a step and reused by the later coupling iterations.
    fn frozen_wake_velocity(&mut self, tx: &[f64], ty: &[f64], u: &mut [f64], v: &mut [f64]) {
        let n = self.wake.len()
            + if self.flow.cutoff.is_some() {
                self.far.len()
            } else {
                0
            };
        if n == 0 {
            return;
        }
        let d = self.flow.delta_plate;
        if self.frozen.is_none() {
            let ext = fmm::extent(&[&self.wake.x, tx], &[&self.wake.y, ty]);
            // The tree is reused by ~5 evaluations per step, so the plain cost model of a one-shot
            // sum undersells it; measured: worth it from a few thousand wake vortices on.
            let fmm = match self.flow.solver {
                WakeSolver::Auto => n >= PLATE_FMM_FROM && self.flow.use_fmm(n, n, d, ext),
                _ => self.flow.use_fmm(tx.len(), n, d, ext),
            };
            if fmm {
                let m = self.wake.len();
                self.frozen = Some((self.frozen_tree(m), m));
            }
        }
        match &self.frozen {
            Some((tree, _)) => tree.eval(tx, ty, u, v),
            None => {
                let w = &self.wake;
                kernel::induced_velocity(tx, ty, &w.x, &w.y, &w.gamma, d, u, v);
                if self.flow.cutoff.is_some() {
                    // The few far vortices are added to the sum rather than copying the wake per call.
                    let fx: Vec<f64> = self.far.iter().map(|f| f.0).collect();
                    let fy: Vec<f64> = self.far.iter().map(|f| f.1).collect();
                    let fg: Vec<f64> = self.far.iter().map(|f| f.2).collect();
                    for i in 0..tx.len() {
                        let (du, dv) = kernel::velocity_at(tx[i], ty[i], &fx, &fy, &fg, d * d);
                        u[i] += du;
                        v[i] += dv;
                    }
                }
            }
        }
    }

    /// Merge the vortices beyond the cutoff into their plate's far vortex (Kelvin is kept).
    fn apply_cutoff(&mut self) {
        let Some(cut) = self.flow.cutoff else { return };
        let w = &mut self.wake;
        let mut keep = 0;
        for i in 0..w.x.len() {
            let p = w.plate[i] as usize;
            if w.x[i] > self.plates[p].x_ref + cut {
                self.far[p].2 += w.gamma[i];
            } else {
                w.x[keep] = w.x[i];
                w.y[keep] = w.y[i];
                w.gamma[keep] = w.gamma[i];
                w.plate[keep] = w.plate[i];
                w.step[keep] = w.step[i];
                keep += 1;
            }
        }
        w.x.truncate(keep);
        w.y.truncate(keep);
        w.gamma.truncate(keep);
        w.plate.truncate(keep);
        w.step.truncate(keep);
    }

    /// Make the last evaluation the new time level: shed its vortices and keep its circulations,
    /// poses and trailing edges.
    pub fn commit(&mut self) -> Result<(), AeroError> {
        // Vortices carry their shedding step as u32: 4.3e9 steps is the most a run can take.
        let next = self
            .step
            .checked_add(1)
            .ok_or_else(|| AeroError::Shape(format!("a run cannot exceed {} steps", u32::MAX)))?;
        let ev = self
            .last
            .take()
            .ok_or_else(|| AeroError::Shape("commit before any evaluate".into()))?;
        self.step = next;
        for p in 0..self.plates.len() {
            self.wake.push(
                ev.shed_x[p],
                ev.shed_y[p],
                ev.shed_gamma[p],
                p as u32,
                self.step,
            );
        }
        let frames = self.frames(&ev.poses);
        self.te_prev = self
            .plates
            .iter()
            .zip(&frames)
            .map(|(p, f)| f.point(p.s_te))
            .collect();
        self.gamma_prev = ev.gamma;
        self.poses_prev = ev.poses;
        // The new vortices are not in the frozen tree: it only serves the convection now.
        self.frozen_for_convect = self.frozen.take();
        Ok(())
    }

    /// Convect the wake over `dt` with the velocity at t_n (free stream, wake, committed bound
    /// vortices; Krasny core δ_wake), then it stays frozen for the step.
    pub fn convect(&mut self, dt: f64) {
        self.frozen = None;
        let frozen = self.frozen_for_convect.take();
        if self.wake.is_empty() {
            return;
        }
        let (mut bx, mut by, mut bg) = self.bound_vortices();
        let m = self.wake.len();
        let ext = fmm::extent(&[&self.wake.x], &[&self.wake.y]);
        let (u, d) = (self.flow.u_inf, self.flow.delta_wake);
        let n_far = if self.flow.cutoff.is_some() {
            self.far.len()
        } else {
            0
        };
        if self.flow.use_fmm(m, m + n_far + bx.len(), d, ext) {
            // The tree of the wake before this step's shedding (and the far vortices): the one the
            // plate evaluations built, or the same tree rebuilt (after a restore, or when they
            // summed directly), so the result depends only on the state.
            let shed = self
                .wake
                .step
                .iter()
                .rev()
                .take_while(|&&s| s == self.step)
                .count();
            let m_old = m - shed;
            let tree = match frozen {
                Some((tree, mo)) if mo == m_old && tree.len() == m_old + n_far => tree,
                _ => self.frozen_tree(m_old),
            };
            self.wake
                .convect_with_tree(dt, u, &tree, m_old, &bx, &by, &bg, d);
        } else {
            if self.flow.cutoff.is_some() {
                for &(fx, fy, fg) in &self.far {
                    bx.push(fx);
                    by.push(fy);
                    bg.push(fg);
                }
            }
            self.wake.convect(dt, u, &bx, &by, &bg, d);
        }
        self.apply_cutoff();
    }

    /// The far vortices' circulations were changed from outside (restarts): no tree may keep the
    /// old ones.
    pub fn far_changed(&mut self) {
        self.frozen = None;
        self.frozen_for_convect = None;
    }

    /// Replace the committed state (for restarts): the wake, bound circulations, poses and step count.
    /// The trailing-edge positions follow from the poses.
    pub fn restore(
        &mut self,
        wake: Wake,
        gamma_prev: Vec<f64>,
        poses_prev: Vec<Pose>,
        step: u32,
    ) -> Result<(), AeroError> {
        if gamma_prev.len() != self.n_bound() || poses_prev.len() != self.plates.len() {
            return Err(AeroError::Shape(format!(
                "restore: {} circulations and {} poses for {} bound vortices on {} plates",
                gamma_prev.len(),
                poses_prev.len(),
                self.n_bound(),
                self.plates.len()
            )));
        }
        let frames = self.frames(&poses_prev);
        self.te_prev = self
            .plates
            .iter()
            .zip(&frames)
            .map(|(p, f)| f.point(p.s_te))
            .collect();
        self.wake = wake;
        self.gamma_prev = gamma_prev;
        self.poses_prev = poses_prev;
        self.step = step;
        self.last = None;
        self.frozen = None;
        self.frozen_for_convect = None;
        Ok(())
    }

    /// Bound circulation of each plate at t_n.
    pub fn bound_circulation(&self) -> Vec<f64> {
        self.plates
            .iter()
            .enumerate()
            .map(|(p, pl)| {
                self.gamma_prev[self.offs[p]..self.offs[p] + pl.n]
                    .iter()
                    .sum()
            })
            .collect()
    }

    /// Smallest distance between any two plates at `poses`, with the pair.
    pub fn min_plate_distance(&self, poses: &[Pose]) -> (f64, usize, usize) {
        let frames = self.frames(poses);
        let seg: Vec<_> = self
            .plates
            .iter()
            .zip(&frames)
            .map(|(p, f)| (f.point(p.s_le), f.point(p.s_te)))
            .collect();
        let mut best = (f64::INFINITY, 0, 0);
        for i in 0..seg.len() {
            for j in i + 1..seg.len() {
                let d = lattice::segment_distance(seg[i].0, seg[i].1, seg[j].0, seg[j].1);
                if d < best.0 {
                    best = (d, i, j);
                }
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn one_plate(n: usize, alpha: f64) -> AeroSystem {
        one_plate_with(n, alpha, WakeSolver::Direct, None)
    }

    fn one_plate_with(n: usize, alpha: f64, solver: WakeSolver, cutoff: Option<f64>) -> AeroSystem {
        let plate = Plate::new(0.5, -0.5, n, 0.0, 0.0);
        let flow = Flow {
            u_inf: 1.0,
            rho: 1.0,
            delta_plate: 0.0,
            delta_wake: 0.1,
            solver,
            tol: 1e-10,
            cutoff,
        };
        AeroSystem::new(
            vec![plate],
            flow,
            vec![Pose {
                theta: alpha,
                ..Default::default()
            }],
        )
        .unwrap()
    }

    #[test]
    fn kelvin_holds_each_step() {
        let mut s = one_plate(10, 0.05);
        let dt = s.plates[0].dx;
        for _ in 0..20 {
            s.convect(dt);
            let poses = s.poses_prev.clone();
            s.evaluate(&poses, dt).unwrap();
            s.commit().unwrap();
            let total = s.bound_circulation()[0] + s.wake.circulation_of(0);
            assert!(total.abs() < 1e-13, "total circulation {total}");
        }
    }

    #[test]
    fn cutoff_merges_the_far_wake_and_keeps_kelvin() {
        let mut s = one_plate_with(10, 0.05, WakeSolver::Direct, Some(2.0));
        let dt = s.plates[0].dx;
        for _ in 0..60 {
            s.convect(dt);
            let poses = s.poses_prev.clone();
            s.evaluate(&poses, dt).unwrap();
            s.commit().unwrap();
        }
        assert!(s.wake.x.iter().all(|&x| x <= 2.0 + 1e-12));
        assert!(
            s.far[0].2 != 0.0,
            "the starting vortex has passed the cutoff"
        );
        let total = s.bound_circulation()[0] + s.wake.circulation_of(0) + s.far[0].2;
        assert!(total.abs() < 1e-13, "total circulation {total}");
    }

    #[test]
    fn fmm_and_direct_loads_agree() {
        // Long enough (2,000 wake vortices, five leaves of fmm::DEFAULT_LEAF_SIZE_CORE) that the
        // FMM's far field and core correction serve both the plate and the convection.
        let mut a = one_plate_with(10, 0.05, WakeSolver::Direct, None);
        let mut b = one_plate_with(10, 0.05, WakeSolver::Fmm, None);
        let dt = a.plates[0].dx;
        let (mut worst, mut scale) = (0.0f64, 0.0f64);
        for _ in 0..2000 {
            let mut loads = Vec::new();
            for s in [&mut a, &mut b] {
                s.convect(dt);
                let poses = s.poses_prev.clone();
                let ev = s.evaluate(&poses, dt).unwrap();
                loads.push((ev.lift[0], ev.moment[0]));
                s.commit().unwrap();
            }
            let ((la, ma), (lb, mb)) = (loads[0], loads[1]);
            scale = scale.max(la.abs()).max(ma.abs());
            worst = worst.max((la - lb).abs()).max((ma - mb).abs());
        }
        assert!(
            worst <= 1e-9 * scale,
            "lift and moment differ by {worst:e} (scale {scale:e})"
        );
        let (ga, gb) = (a.bound_circulation()[0], b.bound_circulation()[0]);
        assert!((ga - gb).abs() <= 1e-9 * ga.abs(), "{ga} vs {gb}");
    }

    #[test]
    fn fmm_convection_depends_only_on_the_state() {
        // A restart between commit and convect must convect exactly as the uninterrupted run, which
        // reuses the step's plate tree: the restored system rebuilds the same tree. A huge dt turns
        // any difference in the velocities' last bits into a difference of positions.
        for cutoff in [None, Some(3.0)] {
            let mut a = one_plate_with(10, 0.05, WakeSolver::Fmm, cutoff);
            let dt = a.plates[0].dx;
            // Enough vortices (≈ 4 leaves of fmm::DEFAULT_LEAF_SIZE_CORE = 384) for far pairs and
            // the core correction.
            for _ in 0..1600 {
                a.convect(dt);
                let poses = a.poses_prev.clone();
                a.evaluate(&poses, dt).unwrap();
                a.commit().unwrap();
            }
            let mut b = one_plate_with(10, 0.05, WakeSolver::Fmm, cutoff);
            b.restore(
                a.wake.clone(),
                a.gamma_prev.clone(),
                a.poses_prev.clone(),
                a.step,
            )
            .unwrap();
            b.far = a.far.clone();
            b.far_changed();
            assert!(a.frozen_for_convect.is_some() && b.frozen_for_convect.is_none());
            a.convect(1e6);
            b.convect(1e6);
            let bits =
                |w: &Wake| -> Vec<u64> { w.x.iter().chain(&w.y).map(|v| v.to_bits()).collect() };
            let (ba, bb) = (bits(&a.wake), bits(&b.wake));
            let differ = ba.iter().zip(&bb).filter(|(p, q)| p != q).count();
            assert_eq!(
                differ,
                0,
                "cutoff {cutoff:?}: {differ} of {} differ",
                ba.len()
            );
        }
    }
}
