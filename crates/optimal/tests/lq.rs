//! A linear-quadratic problem with a known optimum, transcribed as the optimal
//! control problems are (states and controls both variables, the dynamics as
//! equality constraints): its optimal cost must equal `x0' P_N x0` and its first
//! control `-K x0`, from the finite-horizon Riccati recursion
//! (`motodyn_control::riccati::recursion`), with the exact Hessian and with the
//! limited-memory quasi-Newton one.

use motodyn_control::riccati::recursion;
use motodyn_optimal::{Eval, Nlp, Options, solve};
use nalgebra::{DMatrix, DVector};

/// min sum_{k<N} (x_k' Q x_k + u_k' R u_k) + x_N' Q x_N,  x_{k+1} = A x_k + B u_k.
/// Variables: u_0..u_{N-1}, then x_1..x_N.
struct Lq {
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    q: DMatrix<f64>,
    r: DMatrix<f64>,
    x0: DVector<f64>,
    steps: usize,
    exact_hessian: bool,
}

impl Lq {
    fn nx(&self) -> usize {
        self.a.nrows()
    }
    fn nu(&self) -> usize {
        self.b.ncols()
    }
    fn u(&self, z: &[f64], k: usize) -> DVector<f64> {
        DVector::from_column_slice(&z[k * self.nu()..(k + 1) * self.nu()])
    }
    /// x_k (k = 0 is the fixed start).
    fn x(&self, z: &[f64], k: usize) -> DVector<f64> {
        if k == 0 {
            return self.x0.clone();
        }
        let o = self.steps * self.nu() + (k - 1) * self.nx();
        DVector::from_column_slice(&z[o..o + self.nx()])
    }
    fn x_index(&self, k: usize, i: usize) -> usize {
        self.steps * self.nu() + (k - 1) * self.nx() + i
    }
}

impl Nlp for Lq {
    fn num_variables(&self) -> usize {
        self.steps * (self.nu() + self.nx())
    }
    fn num_constraints(&self) -> usize {
        self.steps * self.nx()
    }
    fn bounds(&self, l: &mut [f64], u: &mut [f64]) {
        l.fill(-1e20);
        u.fill(1e20);
    }
    fn constraint_bounds(&self, l: &mut [f64], u: &mut [f64]) {
        l.fill(0.0);
        u.fill(0.0);
    }
    fn initial_point(&self, z: &mut [f64]) {
        z.fill(0.0);
    }
    fn objective(&mut self, z: &[f64], _: bool) -> Eval<f64> {
        let mut j = 0.0;
        for k in 0..self.steps {
            let (x, u) = (self.x(z, k), self.u(z, k));
            j += (x.transpose() * &self.q * &x)[0] + (u.transpose() * &self.r * &u)[0];
        }
        let x = self.x(z, self.steps);
        Ok(j + (x.transpose() * &self.q * &x)[0])
    }
    fn gradient(&mut self, z: &[f64], _: bool, g: &mut [f64]) -> Eval {
        for k in 0..self.steps {
            let gu = 2.0 * &self.r * self.u(z, k);
            g[k * self.nu()..(k + 1) * self.nu()].copy_from_slice(gu.as_slice());
            let gx = 2.0 * &self.q * self.x(z, k + 1);
            let o = self.x_index(k + 1, 0);
            g[o..o + self.nx()].copy_from_slice(gx.as_slice());
        }
        Ok(())
    }
    fn constraints(&mut self, z: &[f64], _: bool, c: &mut [f64]) -> Eval {
        for k in 0..self.steps {
            let d = self.x(z, k + 1) - &self.a * self.x(z, k) - &self.b * self.u(z, k);
            c[k * self.nx()..(k + 1) * self.nx()].copy_from_slice(d.as_slice());
        }
        Ok(())
    }
    fn jacobian_structure(&self) -> Vec<(usize, usize)> {
        let (nx, nu) = (self.nx(), self.nu());
        let mut s = Vec::new();
        for k in 0..self.steps {
            for i in 0..nx {
                let row = k * nx + i;
                s.push((row, self.x_index(k + 1, i)));
                if k > 0 {
                    s.extend((0..nx).map(|j| (row, self.x_index(k, j))));
                }
                s.extend((0..nu).map(|j| (row, k * nu + j)));
            }
        }
        s
    }
    fn jacobian_values(&mut self, _: &[f64], _: bool, v: &mut [f64]) -> Eval {
        let (nx, nu) = (self.nx(), self.nu());
        let mut n = 0;
        for k in 0..self.steps {
            for i in 0..nx {
                v[n] = 1.0;
                n += 1;
                if k > 0 {
                    for j in 0..nx {
                        v[n] = -self.a[(i, j)];
                        n += 1;
                    }
                }
                for j in 0..nu {
                    v[n] = -self.b[(i, j)];
                    n += 1;
                }
            }
        }
        Ok(())
    }
    fn hessian_structure(&self) -> Option<Vec<(usize, usize)>> {
        if !self.exact_hessian {
            return None;
        }
        let (nx, nu) = (self.nx(), self.nu());
        let mut s = Vec::new();
        for k in 0..self.steps {
            for i in 0..nu {
                s.extend((0..=i).map(|j| (k * nu + i, k * nu + j)));
            }
            for i in 0..nx {
                s.extend((0..=i).map(|j| (self.x_index(k + 1, i), self.x_index(k + 1, j))));
            }
        }
        Some(s)
    }
    fn hessian_values(&mut self, _: &[f64], _: bool, sigma: f64, _: &[f64], v: &mut [f64]) -> Eval {
        let (nx, nu) = (self.nx(), self.nu());
        let mut n = 0;
        for _ in 0..self.steps {
            for i in 0..nu {
                for j in 0..=i {
                    v[n] = 2.0 * sigma * self.r[(i, j)];
                    n += 1;
                }
            }
            for i in 0..nx {
                for j in 0..=i {
                    v[n] = 2.0 * sigma * self.q[(i, j)];
                    n += 1;
                }
            }
        }
        Ok(())
    }
}

/// An unstable, coupled system: a double integrator beside a divergent mode
/// (a capsize-like pole outside the unit circle), two inputs.
fn problem(exact_hessian: bool) -> Lq {
    let dt = 0.05;
    #[rustfmt::skip]
    let a = DMatrix::from_row_slice(4, 4, &[
        1.0, dt, 0.0, 0.0,
        0.0, 1.0, 0.02, 0.0,
        0.0, 0.0, 1.08, dt,
        0.0, 0.0, 0.3, 0.97,
    ]);
    #[rustfmt::skip]
    let b = DMatrix::from_row_slice(4, 2, &[
        0.0, 0.0,
        dt, 0.0,
        0.0, 0.01,
        0.01, dt,
    ]);
    let q = DMatrix::from_diagonal(&DVector::from_vec(vec![4.0, 1.0, 10.0, 0.5]));
    #[rustfmt::skip]
    let r = DMatrix::from_row_slice(2, 2, &[0.3, 0.05, 0.05, 0.2]);
    let x0 = DVector::from_vec(vec![1.0, -0.5, 0.2, 0.1]);
    Lq {
        a,
        b,
        q,
        r,
        x0,
        steps: 40,
        exact_hessian,
    }
}

fn riccati_optimum(p: &Lq) -> (f64, DVector<f64>) {
    let pn = recursion(&p.a, &p.b, &p.q, &p.r, p.steps).unwrap();
    let cost = (p.x0.transpose() * &pn * &p.x0)[0];
    // The first control sees the cost-to-go of the N - 1 steps after it.
    let next = recursion(&p.a, &p.b, &p.q, &p.r, p.steps - 1).unwrap();
    let s = &p.r + p.b.transpose() * &next * &p.b;
    let k = s.lu().solve(&(p.b.transpose() * &next * &p.a)).unwrap();
    (cost, -k * &p.x0)
}

#[test]
fn the_lq_optimum_is_the_finite_horizon_riccati_solution() {
    for exact in [true, false] {
        let mut p = problem(exact);
        let (cost, u0) = riccati_optimum(&p);
        let s = solve(&mut p, &Options::default()).unwrap();
        let what = if exact {
            "exact Hessian"
        } else {
            "limited-memory BFGS"
        };
        assert!(
            (s.objective - cost).abs() <= 1e-7 * cost,
            "{what}: cost {} against Riccati's {cost}",
            s.objective
        );
        let got = p.u(&s.x, 0);
        assert!(
            (&got - &u0).amax() < 1e-5,
            "{what}: u0 {got} against -K x0 = {u0}"
        );
        assert!(
            s.kkt_residual < 1e-6,
            "{what}: KKT residual {}",
            s.kkt_residual
        );
        assert!(
            s.max_violation < 1e-8,
            "{what}: violation {}",
            s.max_violation
        );
        // A quadratic program with its exact Hessian: Newton's steps, few of them.
        if exact {
            assert!(s.iterations <= 5, "{} iterations", s.iterations);
        }
        assert!(s.iterations >= 1 && s.solve_s > 0.0);
    }
}
