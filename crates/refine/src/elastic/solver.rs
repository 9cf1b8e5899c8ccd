//! The elastic alternation (Alg. 4.1) on a checked problem: per outer iteration the P-step
//! P12 (exact projection of [√β V12 | √γ V1] onto M2 embedded as [√β V2 | √γ V21] in R^6,
//! or of V12 onto M2 in R^3 for E_inj), the V-step V12 (L-BFGS on every term holding V12),
//! then P21 and V21 likewise. Each P-step minimizes the energy exactly over its block and
//! each V-step only accepts steps that lower it, so at fixed β, γ the energy never rises
//! (up to edges entering or leaving the admissible bending set).

use std::time::Instant;

use faer::Mat;
use noniso_mesh::{PreciseMap, TriMesh};
use noniso_project::{EmbeddedMesh, ProjectionTarget};

use super::energy::{Reference, Scratch, flatten, part, unflatten};
use super::lbfgs::{LbfgsMemory, LbfgsReport, Objective, minimize, minimize_from};
use super::options::{ElasticOptions, Model};
use crate::error::{RefineError, Result};
use crate::history::{Progress, ProgressFn};

/// The two meshes, as given (the solver scales them to unit area itself unless partial).
#[derive(Debug, Clone, Copy)]
pub struct ElasticProblem<'a> {
    /// M1.
    pub mesh1: &'a TriMesh,
    /// M2.
    pub mesh2: &'a TriMesh,
}

/// Where the alternation starts: the maps and, optionally, the deformed positions (default
/// V12 = P12 V2, V21 = P21 V1, §4.4.1), in the units of the meshes given.
#[derive(Debug, Clone)]
pub struct ElasticStart {
    /// P12, M1 → M2.
    pub p12: PreciseMap,
    /// P21, M2 → M1 (required by the bijective model).
    pub p21: Option<PreciseMap>,
    /// V12 (n1 positions near M2).
    pub v12: Option<Vec<[f64; 3]>>,
    /// V21 (n2 positions near M1).
    pub v21: Option<Vec<[f64; 3]>>,
}

/// One direction's terms after an outer iteration.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DirectionTerms {
    /// W_mem (4.7) of the deformed shape against its reference, unweighted.
    pub membrane: f64,
    /// W_bnd (4.9 or 4.8) over the admissible edges, unweighted.
    pub bending: f64,
    /// ‖P V_other − V‖² in the lumped norm of the own mesh (4.3), unweighted.
    pub fit: f64,
    /// ‖P V_deformed_other − V_ref‖² (the γ term whose P is this direction's), unweighted.
    pub reversibility: f64,
    /// Fraction of interior edges in the bending sum.
    pub admissible: f64,
    /// Fraction of interior edges folded in the deformed shape (`Reference::folded_fraction`).
    pub folded: f64,
    /// L-BFGS iterations of the V-step.
    pub inner_iterations: usize,
    /// Objective evaluations of the V-step.
    pub evaluations: usize,
    /// Of those, re-evaluations after the admissible edge set changed.
    pub refreshes: usize,
    /// Line searches of the V-step that found no lower F ([`LbfgsReport::failed_line_searches`]).
    pub failed_line_searches: usize,
    /// ‖∇F‖ at the end of the V-step.
    pub grad_norm: f64,
}

/// One outer iteration's record.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ElasticIteration {
    /// 1-based.
    pub iteration: usize,
    /// β (= β̃) of this iteration.
    pub beta: f64,
    /// E_bij (4.6) or E_inj (4.4) after the iteration, with the weights of this iteration.
    pub energy: f64,
    /// Terms of M1 → M2 (V12, P12).
    pub forward: DirectionTerms,
    /// Terms of M2 → M1 (V21, P21); zero for the injective model.
    pub reverse: DirectionTerms,
    /// Seconds of this iteration.
    pub seconds: f64,
}

/// Convergence report.
#[derive(Debug, Clone, Default)]
#[non_exhaustive]
pub struct ElasticInfo {
    /// Outer iterations performed.
    pub iterations: usize,
    /// Stopped because |ΔE| ≤ tol · E after the β ramp.
    pub converged: bool,
    /// One entry per outer iteration.
    pub history: Vec<ElasticIteration>,
    /// Seconds in P-steps (refits and projections).
    pub time_p_s: f64,
    /// Seconds in V-steps (L-BFGS).
    pub time_v_s: f64,
    /// Of those, seconds in energy and gradient evaluations (the rest is the two-loop
    /// recursion, the line search's vector work and the edge masks).
    pub time_eval_s: f64,
    /// Objective evaluations in all V-steps.
    pub evaluations: usize,
    /// Of those, re-evaluations after the admissible edge set changed at an accepted step.
    pub refreshes: usize,
    /// Seconds of the whole alternation.
    pub time_total_s: f64,
}

/// Output of the elastic correspondence.
#[derive(Debug, Clone)]
pub struct ElasticResult {
    /// P12, the precise map M1 → M2.
    pub map12: PreciseMap,
    /// P21 (bijective model).
    pub map21: Option<PreciseMap>,
    /// V12: M1 deformed towards M2, in M2's units (connectivity of M1).
    pub v12: Vec<[f64; 3]>,
    /// V21 (bijective model), in M1's units.
    pub v21: Option<Vec<[f64; 3]>>,
    /// Report.
    pub info: ElasticInfo,
}

/// P X: the rows of `p` applied to flat positions `x` (on the faces `faces`), flat.
fn apply(p: &PreciseMap, faces: &[[u32; 3]], x: &[f64]) -> Vec<f64> {
    let mut out = Vec::with_capacity(3 * p.points.len());
    for sp in &p.points {
        let f = faces[sp.face as usize];
        for d in 0..3 {
            out.push((0..3).map(|k| sp.bary[k] * x[3 * f[k] as usize + d]).sum());
        }
    }
    out
}

/// Σ_i a_i |x_i − y_i|².
fn sq_norm(a: &[f64], x: &[f64], y: &[f64]) -> f64 {
    a.iter()
        .enumerate()
        .map(|(i, &w)| {
            w * (0..3)
                .map(|d| (x[3 * i + d] - y[3 * i + d]).powi(2))
                .sum::<f64>()
        })
        .sum()
}

/// The γ term seen from the deformed shape V of the mesh whose faces carry `map`'s points:
/// γ ‖map · V − target‖² in the lumped norm `mass` of the map's source.
struct RevTerm<'a> {
    map: &'a PreciseMap,
    target: &'a [f64],
    mass: &'a [f64],
    gamma: f64,
}

/// F(V) of one V-step: α W_mem + η W_bnd + β ‖V − fit‖²_A + γ ‖P_rev V − y‖²_B.
struct VObjective<'a> {
    r: &'a Reference,
    o: &'a ElasticOptions,
    alpha: f64,
    beta: f64,
    fit: &'a [f64],
    rev: Option<RevTerm<'a>>,
    mask: Vec<bool>,
    scratch: Scratch,
}

impl Objective for VObjective<'_> {
    fn eval(&mut self, x: &[f64], g: &mut [f64]) -> f64 {
        let (beta, fit, rev) = (self.beta, self.fit, self.rev.as_ref());
        let (a, faces) = (self.r.mass(), self.r.faces());
        // β ‖V − fit‖²_A and γ ‖P_rev V − y‖²_B, each part taking its share of the rows.
        let penalties = |p: usize, parts: usize, g: &mut [f64]| -> f64 {
            let mut e = 0.0;
            for i in part(a.len(), parts, p) {
                for d in 0..3 {
                    let r = x[3 * i + d] - fit[3 * i + d];
                    e += beta * a[i] * r * r;
                    g[3 * i + d] += 2.0 * beta * a[i] * r;
                }
            }
            if let Some(rv) = rev {
                for j in part(rv.map.points.len(), parts, p) {
                    let sp = &rv.map.points[j];
                    let f = faces[sp.face as usize];
                    for d in 0..3 {
                        let px: f64 = (0..3).map(|k| sp.bary[k] * x[3 * f[k] as usize + d]).sum();
                        let r = px - rv.target[3 * j + d];
                        e += rv.gamma * rv.mass[j] * r * r;
                        let s = 2.0 * rv.gamma * rv.mass[j] * r;
                        for k in 0..3 {
                            g[3 * f[k] as usize + d] += s * sp.bary[k];
                        }
                    }
                }
            }
            e
        };
        self.r.fused(
            &self.o.material,
            self.o.bending,
            x,
            Some(&self.mask),
            (self.alpha, self.o.eta),
            g,
            &mut self.scratch,
            penalties,
        )
    }

    fn accepted(&mut self, x: &[f64]) -> bool {
        if self.o.eta == 0.0 {
            return false;
        }
        self.r.update_admissible(
            x,
            self.o.degenerate,
            &mut self.scratch.faces_ok,
            &mut self.mask,
        )
    }
}

/// A P-step target: the faces of the map's target mesh embedded as [√β V_ref | √γ V_def]
/// (R^6), or as V_ref (R^3) for the injective model.
struct PTarget {
    target: ProjectionTarget,
    six: bool,
    weights: (f64, f64),
}

impl PTarget {
    fn new(
        faces: &[[u32; 3]],
        v_ref: &[f64],
        v_def: Option<&[f64]>,
        w: (f64, f64),
        o: &ElasticOptions,
    ) -> Result<Self> {
        let n = v_ref.len() / 3;
        let six = v_def.is_some();
        let k = if six { 6 } else { 3 };
        let coords = Mat::<f64>::from_fn(n, k, |r, c| {
            if c < 3 {
                v_ref[3 * r + c]
            } else {
                v_def.expect("six columns")[3 * r + c - 3]
            }
        });
        let mut emb = EmbeddedMesh::from_mat(faces, coords.as_ref())?;
        if six {
            emb = emb.with_block_weights(&[(3, w.0), (3, w.1)])?;
        }
        Ok(Self {
            target: ProjectionTarget::new(emb, &o.project),
            six,
            weights: w,
        })
    }

    fn update(&mut self, v_def: &[f64], w: (f64, f64)) -> Result<()> {
        if !self.six {
            return Ok(());
        }
        let n = v_def.len() / 3;
        let block = Mat::<f64>::from_fn(n, 3, |r, c| v_def[3 * r + c]);
        if w != self.weights {
            // During the β ramp both change every outer iteration: one refit for the two.
            self.target
                .set_weights_and_columns(&[(3, w.0), (3, w.1)], 3, block.as_ref())?;
            self.weights = w;
        } else {
            self.target.set_columns(3, block.as_ref())?;
        }
        Ok(())
    }

    /// Projects the rows [q_def | q_ref] (or q_def alone).
    fn project(&self, q_def: &[f64], q_ref: &[f64]) -> Result<PreciseMap> {
        let n = q_def.len() / 3;
        let k = if self.six { 6 } else { 3 };
        let q = Mat::<f64>::from_fn(n, k, |r, c| {
            if c < 3 {
                q_def[3 * r + c]
            } else {
                q_ref[3 * r + c - 3]
            }
        });
        Ok(PreciseMap {
            points: self.target.project_mat(q.as_ref())?.points,
        })
    }
}

/// The solver: both reference states and the problem's scales, kept across the run.
pub struct ElasticSolver<'a> {
    problem: ElasticProblem<'a>,
    opts: ElasticOptions,
    r1: Reference,
    r2: Reference,
    /// Positions of M1 and M2 as the solver uses them (unit area unless partial), flat.
    x1: Vec<f64>,
    x2: Vec<f64>,
    /// Factor from the given units to the solver's (1/√s, or 1 when partial).
    scale: (f64, f64),
    /// α, β, γ multipliers of the partial variant (1 otherwise): (1/s, 1/(s s₂)).
    partial_w: (f64, f64),
}

impl std::fmt::Debug for ElasticSolver<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ElasticSolver")
            .field("n1", &self.r1.n_vertices())
            .field("n2", &self.r2.n_vertices())
            .field("scale", &self.scale)
            .finish()
    }
}

impl<'a> ElasticSolver<'a> {
    /// Prepares the reference states of both meshes (scaled to unit area unless partial).
    ///
    /// # Errors
    /// Invalid options; `DegenerateReference` for a zero-area face.
    pub fn new(problem: ElasticProblem<'a>, opts: &ElasticOptions) -> Result<Self> {
        opts.check()?;
        let (s1, s2) = (problem.mesh1.total_area(), problem.mesh2.total_area());
        let scale = if opts.partial {
            (1.0, 1.0)
        } else {
            (1.0 / s1.sqrt(), 1.0 / s2.sqrt())
        };
        let scaled = |m: &TriMesh, s: f64| -> Result<(TriMesh, Vec<f64>)> {
            let t = if s == 1.0 {
                m.clone()
            } else {
                m.map_vertices(|p| [p[0] * s, p[1] * s, p[2] * s])?
            };
            let x = flatten(t.vertices());
            Ok((t, x))
        };
        let (m1, x1) = scaled(problem.mesh1, scale.0)?;
        let (m2, x2) = scaled(problem.mesh2, scale.1)?;
        let partial_w = if opts.partial {
            (1.0 / s1, 1.0 / (s1 * s2))
        } else {
            (1.0, 1.0)
        };
        Ok(Self {
            r1: Reference::new(&m1, opts.bending_weight)?,
            r2: Reference::new(&m2, opts.bending_weight)?,
            x1,
            x2,
            scale,
            partial_w,
            problem,
            opts: opts.clone(),
        })
    }

    /// The reference state of M1 (unit area unless partial).
    pub fn reference1(&self) -> &Reference {
        &self.r1
    }

    /// The reference state of M2.
    pub fn reference2(&self) -> &Reference {
        &self.r2
    }

    fn weights(&self, k: usize) -> (f64, f64, f64) {
        let o = &self.opts;
        (
            o.alpha * self.partial_w.0,
            o.beta.beta(k) * self.partial_w.1,
            o.gamma * self.partial_w.1,
        )
    }

    fn check_start(&self, start: &ElasticStart) -> Result<()> {
        let (m1, m2) = (self.problem.mesh1, self.problem.mesh2);
        let len = |dir, got: usize, n: usize| -> Result<()> {
            if got != n {
                return Err(RefineError::MapLength {
                    direction: dir,
                    rows: got,
                    vertices: n,
                });
            }
            Ok(())
        };
        len("forward", start.p12.points.len(), m1.n_vertices())?;
        start.p12.validate(m1, m2)?;
        if let Some(p) = &start.p21 {
            len("reverse", p.points.len(), m2.n_vertices())?;
            p.validate(m2, m1)?;
        } else if self.opts.model == Model::Bijective {
            return Err(RefineError::InvalidOption {
                name: "elastic start",
                value: "no reverse map".into(),
                expected: "a map M2 → M1 for the bijective model (or the injective model)",
            });
        }
        for (dir, v, n) in [
            ("forward", &start.v12, m1.n_vertices()),
            ("reverse", &start.v21, m2.n_vertices()),
        ] {
            if let Some(v) = v {
                len(dir, v.len(), n)?;
                if let Some((row, col)) = v
                    .iter()
                    .enumerate()
                    .find_map(|(i, p)| p.iter().position(|c| !c.is_finite()).map(|c| (i, c)))
                {
                    return Err(RefineError::NonFinite {
                        what: "deformed positions of the elastic start",
                        row,
                        col,
                        value: v[row][col],
                    });
                }
            }
        }
        Ok(())
    }

    /// Runs Alg. 4.1 from `start`, reporting every outer iteration to `progress`.
    ///
    /// # Errors
    /// A start that does not fit the meshes; projection errors.
    pub fn run(&self, start: &ElasticStart, progress: ProgressFn<'_>) -> Result<ElasticResult> {
        self.check_start(start)?;
        let t0 = Instant::now();
        let o = &self.opts;
        let bij = o.model == Model::Bijective;
        let (f1, f2) = (self.r1.faces(), self.r2.faces());
        let (a1, a2) = (self.r1.mass(), self.r2.mass());
        let (x1, x2) = (&self.x1[..], &self.x2[..]);
        let scaled = |v: &Vec<[f64; 3]>, s: f64| -> Vec<f64> {
            v.iter().flat_map(|p| p.map(|c| c * s)).collect()
        };
        let mut p12 = start.p12.clone();
        let mut v12 = match &start.v12 {
            Some(v) => scaled(v, self.scale.1),
            None => apply(&p12, f2, x2),
        };
        let mut p21 = start.p21.clone();
        let mut v21 = match (&start.v21, &p21) {
            (Some(v), _) => Some(scaled(v, self.scale.0)),
            (None, Some(p)) if bij => Some(apply(p, f1, x1)),
            _ => None,
        };
        let (_, b1, g1) = self.weights(1);
        let pw = |b: f64, g: f64| (b, g.max(f64::MIN_POSITIVE));
        let mut t12 = PTarget::new(f2, x2, v21.as_deref().filter(|_| bij), pw(b1, g1), o)?;
        let mut t21 = if bij {
            Some(PTarget::new(f1, x1, Some(&v12), pw(b1, g1), o)?)
        } else {
            None
        };
        let mut mask1 = self.r1.admissible(&v12, o.degenerate);
        let mut mask2 = v21
            .as_ref()
            .map(|v| self.r2.admissible(v, o.degenerate))
            .unwrap_or_default();
        let mut info = ElasticInfo::default();
        let (mut scratch1, mut scratch2) = (Scratch::default(), Scratch::default());
        let (mut mem12, mut mem21) = (LbfgsMemory::default(), LbfgsMemory::default());
        let count = |m: &[bool]| {
            if m.is_empty() {
                1.0
            } else {
                m.iter().filter(|&&b| b).count() as f64 / m.len() as f64
            }
        };
        for k in 1..=o.outer_iterations {
            let ti = Instant::now();
            let (alpha, beta, gamma) = self.weights(k);
            // P12.
            let t = Instant::now();
            if let Some(v) = &v21 {
                t12.update(v, pw(beta, gamma))?;
                p12 = t12.project(&v12, x1)?;
            } else {
                p12 = t12.project(&v12, x1)?;
            }
            info.time_p_s += t.elapsed().as_secs_f64();
            // V12.
            let t = Instant::now();
            let fit12 = apply(&p12, f2, x2);
            let mut obj = VObjective {
                r: &self.r1,
                o,
                alpha,
                beta,
                fit: &fit12,
                rev: p21.as_ref().filter(|_| bij).map(|p| RevTerm {
                    map: p,
                    target: x2,
                    mass: a2,
                    gamma,
                }),
                mask: std::mem::take(&mut mask1),
                scratch: std::mem::take(&mut scratch1),
            };
            if !o.warm_memory {
                mem12 = LbfgsMemory::default();
            }
            let rep12 = minimize_from(&mut obj, &mut v12, &o.lbfgs, &mut mem12);
            mask1 = obj.mask;
            scratch1 = obj.scratch;
            info.time_v_s += t.elapsed().as_secs_f64();
            info.time_eval_s += rep12.eval_s;
            info.evaluations += rep12.evaluations;
            info.refreshes += rep12.refreshes;
            let mut rep21: Option<LbfgsReport> = None;
            if let (Some(v21m), Some(t21m)) = (v21.as_mut(), t21.as_mut()) {
                // P21.
                let t = Instant::now();
                t21m.update(&v12, pw(beta, gamma))?;
                let p = t21m.project(v21m, x2)?;
                info.time_p_s += t.elapsed().as_secs_f64();
                // V21.
                let t = Instant::now();
                let fit21 = apply(&p, f1, x1);
                let mut obj = VObjective {
                    r: &self.r2,
                    o,
                    alpha,
                    beta,
                    fit: &fit21,
                    rev: Some(RevTerm {
                        map: &p12,
                        target: x1,
                        mass: a1,
                        gamma,
                    }),
                    mask: std::mem::take(&mut mask2),
                    scratch: std::mem::take(&mut scratch2),
                };
                if !o.warm_memory {
                    mem21 = LbfgsMemory::default();
                }
                let r = minimize_from(&mut obj, v21m, &o.lbfgs, &mut mem21);
                mask2 = obj.mask;
                scratch2 = obj.scratch;
                info.time_v_s += t.elapsed().as_secs_f64();
                info.time_eval_s += r.eval_s;
                info.evaluations += r.evaluations;
                info.refreshes += r.refreshes;
                rep21 = Some(r);
                p21 = Some(p);
            }
            // The record: every term at the current state.
            let terms = |r: &Reference,
                         v: &[f64],
                         mask: &[bool],
                         p: &PreciseMap,
                         other_ref: &[f64],
                         other_faces: &[[u32; 3]],
                         rev_def: Option<&[f64]>,
                         own_ref: &[f64],
                         rep: &LbfgsReport| {
                let fit = apply(p, other_faces, other_ref);
                DirectionTerms {
                    membrane: r.membrane(&o.material, v, None),
                    bending: r.bending(o.bending, v, Some(mask), None),
                    fit: sq_norm(r.mass(), v, &fit),
                    reversibility: rev_def.map_or(0.0, |vd| {
                        sq_norm(r.mass(), &apply(p, other_faces, vd), own_ref)
                    }),
                    admissible: count(mask),
                    folded: r.folded_fraction(v),
                    inner_iterations: rep.iterations,
                    evaluations: rep.evaluations,
                    refreshes: rep.refreshes,
                    failed_line_searches: rep.failed_line_searches,
                    grad_norm: rep.grad_norm,
                }
            };
            let fwd = terms(
                &self.r1,
                &v12,
                &mask1,
                &p12,
                x2,
                f2,
                v21.as_deref(),
                x1,
                &rep12,
            );
            let rev = match (&v21, &p21, &rep21) {
                (Some(v), Some(p), Some(rep)) => {
                    terms(&self.r2, v, &mask2, p, x1, f1, Some(&v12), x2, rep)
                }
                _ => DirectionTerms::default(),
            };
            let energy = alpha * (fwd.membrane + rev.membrane)
                + o.eta * (fwd.bending + rev.bending)
                + beta * (fwd.fit + rev.fit)
                + if bij {
                    gamma * (fwd.reversibility + rev.reversibility)
                } else {
                    0.0
                };
            let rec = ElasticIteration {
                iteration: k,
                beta: o.beta.beta(k),
                energy,
                forward: fwd,
                reverse: rev,
                seconds: ti.elapsed().as_secs_f64(),
            };
            progress(&Progress {
                method: "elastic",
                iteration: k,
                total: Some(o.outer_iterations),
                energy,
                elapsed_s: t0.elapsed().as_secs_f64(),
            });
            let prev = info.history.last().map(|r: &ElasticIteration| r.energy);
            info.history.push(rec);
            info.iterations = k;
            if let Some(e) = prev
                && o.beta.settled(k)
                && (e - energy).abs() <= o.tol * energy.abs()
            {
                info.converged = true;
                break;
            }
        }
        info.time_total_s = t0.elapsed().as_secs_f64();
        let back = |x: &[f64], s: f64| -> Vec<[f64; 3]> {
            unflatten(x).into_iter().map(|p| p.map(|c| c / s)).collect()
        };
        Ok(ElasticResult {
            map12: p12,
            map21: if bij { p21 } else { None },
            v12: back(&v12, self.scale.1),
            v21: v21.map(|v| back(&v, self.scale.0)),
            info,
        })
    }
}

/// Minimizes the deformation energy alone, α W_mem(V_ref, V) + η W_bnd(V_ref, V), from `x`
/// (flat positions, overwritten) by L-BFGS with `opts.lbfgs`'s settings (its iteration
/// budget applies): the restoration of a degenerated mesh of fig4.5. Only η/α matters.
pub fn relax(
    r: &Reference,
    x: &mut [f64],
    alpha: f64,
    eta: f64,
    opts: &ElasticOptions,
) -> LbfgsReport {
    let mut o = opts.clone();
    o.eta = eta;
    let zeros = vec![0.0; x.len()];
    let mut obj = VObjective {
        r,
        o: &o,
        alpha,
        beta: 0.0,
        fit: &zeros,
        rev: None,
        mask: r.admissible(x, o.degenerate),
        scratch: Scratch::default(),
    };
    minimize(&mut obj, x, &o.lbfgs)
}
