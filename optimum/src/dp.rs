//! Dynamic programming over time and SOC (Bellman's backward recursion):
//! the state is the battery's SOC on a grid and whether the engine runs
//! (a start costs its start fuel and the energy to spin the engine up);
//! between grid points the cost to go is interpolated linearly; an SOC
//! outside the battery's window, or a final SOC below the start, is
//! infeasible. The recursion runs the grid's states on two threads per
//! step; the optimal controls are then found forward from the start, with
//! the SOC continuous.

use crate::model::{Choice, Model, Step};

/// The SOC grid: `lo`, `lo + step`, ..., containing the start SOC.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SocGrid {
    pub lo: f64,
    pub step: f64,
    pub n: usize,
}

impl SocGrid {
    /// The grid of `step` over `[min, max]` with `start` on a point.
    pub fn around(start: f64, step: f64, min: f64, max: f64) -> SocGrid {
        let below = ((start - min) / step + 1e-9).floor().max(0.0);
        let above = ((max - start) / step + 1e-9).floor().max(0.0);
        SocGrid { lo: start - below * step, step, n: (below + above) as usize + 1 }
    }

    pub fn soc(&self, i: usize) -> f64 {
        self.lo + i as f64 * self.step
    }

    /// The start's index (a grid made by [`SocGrid::around`] has it on a point).
    pub fn index_of(&self, soc: f64) -> usize {
        (((soc - self.lo) / self.step).round().max(0.0) as usize).min(self.n.saturating_sub(1))
    }

    /// `values` (one per point) at `soc`, linearly between points; infinite
    /// outside the grid or next to an infeasible point.
    #[inline]
    pub fn interpolate(&self, values: &[f64], soc: f64) -> f64 {
        let x = (soc - self.lo) / self.step;
        if x.is_nan() || x < -1e-9 || x > (self.n - 1) as f64 + 1e-9 {
            return f64::INFINITY;
        }
        let j = (x.max(0.0).floor() as usize).min(self.n - 1);
        let w = x - j as f64;
        if w <= 1e-9 || j + 1 >= self.n {
            return values[j];
        }
        let (a, b) = (values[j], values[j + 1]);
        if a.is_infinite() || b.is_infinite() {
            return f64::INFINITY;
        }
        a + w * (b - a)
    }
}

/// What one step offers: EV choices and engine-on choices.
#[derive(Debug, Clone)]
pub struct StepChoices {
    pub ev: Vec<Choice>,
    pub on: Vec<Choice>,
}

/// The costs to go: `[step][engine on][SOC point]` in g, step 0 to N.
#[derive(Debug, Clone)]
pub struct CostToGo {
    pub grid: SocGrid,
    values: Vec<f64>,
}

impl CostToGo {
    fn at(&self, k: usize, on: bool) -> &[f64] {
        let n = self.grid.n;
        let base = (2 * k + on as usize) * n;
        &self.values[base..base + n]
    }

    /// The last step from which no state reaches the end (every cost to
    /// go infinite), when the start cannot: the step no run gets past.
    pub fn dead_end(&self) -> Option<usize> {
        let steps = self.values.len() / (2 * self.grid.n);
        let dead = |k: usize| [false, true].iter().all(|on| self.at(k, *on).iter().all(|v| v.is_infinite()));
        (0..steps).rev().find(|k| dead(*k))
    }
}

/// A state: the SOC (with its open-circuit voltage) and whether the engine runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State {
    pub soc: f64,
    pub ocv_v: f64,
    pub was_on: bool,
}

/// The best of a step's choices from a state against the costs to go of
/// the next step (engine off, on): (total cost, the choice, the next SOC).
#[inline]
pub fn best_choice(
    m: &Model,
    s: &Step,
    cs: &StepChoices,
    State { soc, ocv_v, was_on }: State,
    next: (&[f64], &[f64]),
    grid: &SocGrid,
) -> Option<(f64, Choice, f64)> {
    let mut best: Option<(f64, Choice, f64)> = None;
    let mut consider = |cost: f64, c: &Choice, soc1: f64| {
        if cost < best.as_ref().map_or(f64::INFINITY, |b| b.0) {
            best = Some((cost, *c, soc1));
        }
    };
    for c in &cs.ev {
        if let Some(soc1) = m.battery_step(soc, ocv_v, c, 0.0, s.dt_s) {
            consider(grid.interpolate(next.0, soc1), c, soc1);
        }
    }
    let (start_g, start_w) = if was_on { (0.0, 0.0) } else { (m.start_fuel_g, m.start_energy_j / s.dt_s) };
    for c in cs.on.iter().filter(|c| m.shell.allows(s, c, was_on, soc)) {
        if let Some(soc1) = m.battery_step(soc, ocv_v, c, start_w, s.dt_s) {
            consider(c.fuel_g + start_g + grid.interpolate(next.1, soc1), c, soc1);
        }
    }
    best.filter(|b| b.0.is_finite())
}

/// The backward recursion over every step; `progress(k)` after each.
pub fn backward(
    m: &Model,
    steps: &[Step],
    choices: &[StepChoices],
    grid: SocGrid,
    soc_end_min: f64,
    progress: &(dyn Fn(usize) + Sync),
) -> CostToGo {
    let n = grid.n;
    let ns = steps.len();
    let mut values = vec![f64::INFINITY; 2 * (ns + 1) * n];
    let ocv: Vec<f64> = (0..n).map(|i| m.battery.ocv.eval(grid.soc(i))).collect();
    // the end: charge sustaining, engine either way
    for i in 0..n {
        if grid.soc(i) >= soc_end_min - 1e-12 {
            values[2 * ns * n + i] = 0.0;
            values[(2 * ns + 1) * n + i] = 0.0;
        }
    }
    for k in (0..ns).rev() {
        let (head, tail) = values.split_at_mut(2 * (k + 1) * n);
        let next = (&tail[..n], &tail[n..2 * n]);
        let here = &mut head[2 * k * n..];
        let (off, on) = here.split_at_mut(n);
        let (s, cs) = (&steps[k], &choices[k]);
        let fill = |out: &mut [f64], from: usize, was_on: bool| {
            for (j, v) in out.iter_mut().enumerate() {
                let i = from + j;
                let st = State { soc: grid.soc(i), ocv_v: ocv[i], was_on };
                *v = best_choice(m, s, cs, st, next, &grid).map_or(f64::INFINITY, |b| b.0);
            }
        };
        // two threads: the engine-off states and the engine-on states
        std::thread::scope(|sc| {
            sc.spawn(|| fill(off, 0, false));
            fill(on, 0, true);
        });
        progress(ns - k);
    }
    CostToGo { grid, values }
}

/// One step of the optimal run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decision {
    pub choice: Choice,
    pub soc_before: f64,
    pub soc_after: f64,
    pub start: bool,
}

/// The optimal controls forward from `soc0` with the engine off: `None` if
/// no run from there ends charge sustaining.
pub fn forward(
    m: &Model,
    steps: &[Step],
    choices: &[StepChoices],
    j: &CostToGo,
    soc0: f64,
) -> Option<(f64, Vec<Decision>)> {
    let grid = j.grid;
    let mut soc = soc0;
    let mut on = false;
    let mut out = Vec::with_capacity(steps.len());
    let mut total = 0.0;
    for (k, (s, cs)) in steps.iter().zip(choices).enumerate() {
        let ocv = m.battery.ocv.eval(soc);
        let st = State { soc, ocv_v: ocv, was_on: on };
        let (_, c, soc1) = best_choice(m, s, cs, st, (j.at(k + 1, false), j.at(k + 1, true)), &grid)?;
        let start = c.engine_on && !on;
        total += c.fuel_g + if start { m.start_fuel_g } else { 0.0 };
        out.push(Decision { choice: c, soc_before: soc, soc_after: soc1, start });
        soc = soc1;
        on = c.engine_on;
    }
    Some((total, out))
}

/// The co-state of step `k` at `soc` (engine `on` before it): what a unit
/// of SOC is worth in fuel (g), `-dJ/dSOC`, over ten grid steps either
/// side; `None` where the cost to go is not finite around it.
pub fn costate_g_per_frac(j: &CostToGo, k: usize, on: bool, soc: f64) -> Option<f64> {
    let h = 10.0 * j.grid.step;
    let v = j.at(k, on);
    let (lo, hi) = (j.grid.interpolate(v, soc - h), j.grid.interpolate(v, soc + h));
    let c = (lo - hi) / (2.0 * h);
    c.is_finite().then_some(c)
}

/// The optimum's cost from the start state (the backward pass's value).
pub fn value_at(j: &CostToGo, soc0: f64) -> f64 {
    j.grid.interpolate(j.at(0, false), soc0)
}
