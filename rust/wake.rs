//! The wake store: free point vortices shed from the trailing edges, and their convection.
//!
//! Structure of arrays so that the kernels read contiguous slices. Each vortex remembers the plate that
//! shed it and the step at which it was shed (for plots, per-plate Kelvin checks and restarts).

use crate::fmm::SourceTree;
use crate::kernel;

/// Vortices shed since the step's tree was built get their velocity from a direct sum over the
/// tree's sources up to this many (measured: one new vortex by traversal took 0.2–0.4 ms at 9,000
/// wake vortices, against microseconds directly).
const DIRECT_NEW_MAX: usize = 64;

/// Free vortices of all plates' wakes.
#[derive(Clone, Debug, Default)]
pub struct Wake {
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    /// Circulation (m²/s, clockwise positive).
    pub gamma: Vec<f64>,
    /// Index of the plate that shed the vortex.
    pub plate: Vec<u32>,
    /// Step at which it was shed (1 = the starting vortex).
    pub step: Vec<u32>,
    /// Scratch velocities, kept to avoid reallocating every step.
    u: Vec<f64>,
    v: Vec<f64>,
}

impl Wake {
    pub fn len(&self) -> usize {
        self.x.len()
    }

    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// A wake from its arrays (all of one length, checked by the caller).
    pub fn from_parts(
        x: Vec<f64>,
        y: Vec<f64>,
        gamma: Vec<f64>,
        plate: Vec<u32>,
        step: Vec<u32>,
    ) -> Self {
        Wake {
            x,
            y,
            gamma,
            plate,
            step,
            u: Vec::new(),
            v: Vec::new(),
        }
    }

    pub fn push(&mut self, x: f64, y: f64, gamma: f64, plate: u32, step: u32) {
        self.x.push(x);
        self.y.push(y);
        self.gamma.push(gamma);
        self.plate.push(plate);
        self.step.push(step);
    }

    /// Total circulation shed by `plate`, summed in shedding order.
    pub fn circulation_of(&self, plate: u32) -> f64 {
        self.gamma
            .iter()
            .zip(&self.plate)
            .filter(|(_, &p)| p == plate)
            .map(|(g, _)| *g)
            .sum()
    }

    /// Velocity at every wake vortex: free stream + wake self-induction + the bound vortices
    /// (bx, by, bg), all with Krasny core `delta`. Returns (u, v) borrowed from the scratch buffers.
    pub fn velocities(
        &mut self,
        u_inf: f64,
        bx: &[f64],
        by: &[f64],
        bg: &[f64],
        delta: f64,
    ) -> (&[f64], &[f64]) {
        let m = self.len();
        self.u.resize(m, 0.0);
        self.v.resize(m, 0.0);
        kernel::self_induced_velocity(
            &self.x,
            &self.y,
            &self.gamma,
            delta,
            &mut self.u,
            &mut self.v,
        );
        if !bx.is_empty() {
            let mut ub = vec![0.0; m];
            let mut vb = vec![0.0; m];
            kernel::induced_velocity(&self.x, &self.y, bx, by, bg, delta, &mut ub, &mut vb);
            for i in 0..m {
                self.u[i] += ub[i];
                self.v[i] += vb[i];
            }
        }
        for ui in self.u.iter_mut() {
            *ui += u_inf;
        }
        (&self.u, &self.v)
    }

    /// As [`Wake::convect`], with the velocities by the FMM: `tree` is a source tree of the first
    /// `m_old` wake vortices followed by any further sources (the far vortices), as built for the
    /// step's plate evaluations. Its velocities at those vortices come from one self-evaluation with
    /// core `delta`; the vortices shed since (m_old.., a few) are its targets too, and the sources not
    /// in it (those shed since, and the bound vortices bx, by, bg) are summed directly.
    #[allow(clippy::too_many_arguments)]
    pub fn convect_with_tree(
        &mut self,
        dt: f64,
        u_inf: f64,
        tree: &SourceTree,
        m_old: usize,
        bx: &[f64],
        by: &[f64],
        bg: &[f64],
        delta: f64,
    ) {
        let m = self.len();
        assert!(m_old <= m && tree.len() >= m_old);
        // The sources outside the tree: vortices shed since it was built, and the bound vortices.
        // Their direct sum runs beside the tree's self-evaluation, whose serial traversal would
        // otherwise leave a thread idle; the two results are added afterwards as before.
        let mut sx = self.x[m_old..].to_vec();
        let mut sy = self.y[m_old..].to_vec();
        let mut sg = self.gamma[m_old..].to_vec();
        sx.extend_from_slice(bx);
        sy.extend_from_slice(by);
        sg.extend_from_slice(bg);
        let (mut tu, mut tv) = (vec![0.0; tree.len()], vec![0.0; tree.len()]);
        let (mut ub, mut vb) = (vec![0.0; m], vec![0.0; m]);
        let (x, y) = (&self.x, &self.y);
        rayon::join(
            || tree.eval_self_core(delta, &mut tu, &mut tv),
            || {
                if !sx.is_empty() {
                    kernel::induced_velocity(x, y, &sx, &sy, &sg, delta, &mut ub, &mut vb);
                }
            },
        );
        self.u.clear();
        self.v.clear();
        self.u.extend_from_slice(&tu[..m_old]);
        self.v.extend_from_slice(&tv[..m_old]);
        self.u.resize(m, 0.0);
        self.v.resize(m, 0.0);
        if m > m_old {
            let (nu, nv) = (&mut self.u[m_old..], &mut self.v[m_old..]);
            let (nx, ny) = (&self.x[m_old..], &self.y[m_old..]);
            // One vortex per plate and step: a traversal (and the core correction's moments) would
            // cost far more than summing the tree's sources directly.
            if m - m_old <= DIRECT_NEW_MAX {
                tree.eval_direct_core(delta, nx, ny, nu, nv);
            } else {
                tree.eval_core(delta, nx, ny, nu, nv);
            }
        }
        if !sx.is_empty() {
            for i in 0..m {
                self.u[i] += ub[i];
                self.v[i] += vb[i];
            }
        }
        for i in 0..m {
            self.x[i] += (self.u[i] + u_inf) * dt;
            self.y[i] += self.v[i] * dt;
        }
    }

    /// Explicit-Euler convection over `dt` (MODEL.md, eq. 16): every velocity is computed at the old
    /// positions before any vortex moves.
    pub fn convect(&mut self, dt: f64, u_inf: f64, bx: &[f64], by: &[f64], bg: &[f64], delta: f64) {
        self.velocities(u_inf, bx, by, bg, delta);
        for i in 0..self.len() {
            self.x[i] += self.u[i] * dt;
            self.y[i] += self.v[i] * dt;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lone_vortex_drifts_with_free_stream() {
        let mut w = Wake::default();
        w.push(1.0, 2.0, 3.0, 0, 1);
        w.convect(0.1, 5.0, &[], &[], &[], 0.01);
        assert!((w.x[0] - 1.5).abs() < 1e-15 && (w.y[0] - 2.0).abs() < 1e-15);
    }

    #[test]
    fn opposite_pair_translates_together() {
        // Γ at (0, 0.5) and −Γ at (0, −0.5), clockwise positive: the pair moves along −x at Γ/(2π d).
        let mut w = Wake::default();
        w.push(0.0, 0.5, 1.0, 0, 1);
        w.push(0.0, -0.5, -1.0, 0, 1);
        let (u, v) = w.velocities(0.0, &[], &[], &[], 0.0);
        let expect = -kernel::INV_TWO_PI;
        assert!((u[0] - expect).abs() < 1e-15 && (u[1] - expect).abs() < 1e-15);
        assert!(v[0].abs() < 1e-15 && v[1].abs() < 1e-15);
    }
}
