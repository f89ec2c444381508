use super::*;
use std::path::Path;

fn prius() -> Vehicle {
    Vehicle::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../vehicles/prius-2010.toml")).unwrap()
}

/// Every sequence of choices the statechart allows, the SOC continuous: the
/// least fuel that ends at or above the start SOC, and its engine states.
fn brute_force(m: &Model, steps: &[Step], choices: &[dp::StepChoices], soc0: f64) -> Option<(f64, Vec<bool>)> {
    let all: Vec<Vec<&Choice>> = choices.iter().map(|c| c.ev.iter().chain(&c.on).collect()).collect();
    let n: usize = all.iter().map(Vec::len).product();
    let (lo, hi) = (m.battery.soc_min, m.battery.soc_max);
    let mut best: Option<(f64, Vec<bool>)> = None;
    'sequences: for mut idx in 0..n {
        let (mut soc, mut on, mut fuel) = (soc0, false, 0.0);
        let mut path = Vec::with_capacity(steps.len());
        for (s, cs) in steps.iter().zip(&all) {
            let c = cs[idx % cs.len()];
            idx /= cs.len();
            // the statechart's rules bind it as they bind the recursion
            if !m.shell.allows(s, c, on, soc) {
                continue 'sequences;
            }
            let start = c.engine_on && !on;
            let extra = if start { m.start_energy_j / s.dt_s } else { 0.0 };
            let ocv = m.battery.ocv.eval(soc);
            let Some(soc1) = m.battery_step(soc, ocv, c, extra, s.dt_s) else { continue 'sequences };
            if !(lo..=hi).contains(&soc1) {
                continue 'sequences;
            }
            fuel += c.fuel_g + if start { m.start_fuel_g } else { 0.0 };
            (soc, on) = (soc1, c.engine_on);
            path.push(on);
        }
        if soc >= soc0 - 1e-12 && best.as_ref().is_none_or(|b| fuel < b.0) {
            best = Some((fuel, path));
        }
    }
    best
}

fn small_problem(m: &Model) -> (Vec<Step>, Vec<dp::StepChoices>) {
    // pull away, cruise, brake: 4 steps of 1 s
    let speeds = [(0.0, 3.0), (3.0, 6.0), (6.0, 6.0), (6.0, 4.0)];
    let grid = ControlGrid { engine_speed_step_rpm: 1000.0, engine_torque_step_nm: 30.0, ev_splits: 2 };
    let steps: Vec<Step> = speeds.iter().enumerate().map(|(k, &(a, b))| m.step_demand(k as f64, 1.0, a, b)).collect();
    let choices = steps
        .iter()
        .map(|s| {
            let (ev, on) = m.choices(s, &grid, m.battery.ocv.eval(0.6));
            dp::StepChoices { ev, on }
        })
        .collect();
    (steps, choices)
}

#[test]
fn on_a_small_problem_it_equals_a_brute_force_search() {
    let m = Model::new(&prius());
    let (steps, choices) = small_problem(&m);
    let n: usize = choices.iter().map(|c| c.ev.len() + c.on.len()).product();
    assert!(n > 1000, "a search worth the name: {n} sequences");
    for soc0 in [0.45, 0.6, 0.68] {
        let (bf, bf_path) = brute_force(&m, &steps, &choices, soc0).expect("a feasible run");
        let grid = SocGrid::around(soc0, 1e-6, m.battery.soc_min, m.battery.soc_max);
        let j = dp::backward(&m, &steps, &choices, grid, soc0, &|_| ());
        let (fuel, run) = dp::forward(&m, &steps, &choices, &j, soc0).expect("dp finds it too");
        let path: Vec<bool> = run.iter().map(|d| d.choice.engine_on).collect();
        assert!(fuel >= bf - 1e-12, "below the true optimum: {fuel} < {bf}");
        assert!((fuel - bf).abs() <= 1e-9 * bf.max(1.0), "soc0 {soc0}: dp {fuel} g, brute force {bf} g");
        assert_eq!(path, bf_path, "soc0 {soc0}");
        assert!(run.last().unwrap().soc_after >= soc0, "charge sustaining");
        assert!(bf > 0.0, "this small cycle needs the engine to end where it started");
    }
}

#[test]
fn standing_still_in_ev_only_the_accessories_draw() {
    let v = prius();
    let m = Model::new(&v);
    let s = m.step_demand(0.0, 1.0, 0.0, 0.0);
    assert_eq!(s.wheel_torque_nm, 0.0);
    let (ev, _) = m.choices(&s, &ControlGrid::default(), m.battery.ocv.eval(0.6));
    let c = ev.iter().min_by(|a, b| a.bus_w.total_cmp(&b.bus_w)).unwrap();
    assert_eq!(c.bus_w, 0.0);
    let ocv = m.battery.ocv.eval(0.6);
    let soc1 = m.battery_step(0.6, ocv, c, 0.0, 1.0).unwrap();
    let i = v.spec.electrical.aux_load_w / ocv;
    let expect = i * 1.0 / m.battery.capacity_as;
    assert!(((0.6 - soc1) - expect).abs() < 0.02 * expect, "{} vs {expect}", 0.6 - soc1);
}

#[test]
fn the_demand_is_the_road_and_the_inertia() {
    let v = prius();
    let m = Model::new(&v);
    // cruising: the road load at that speed, at the wheel radius (plus drag)
    let s = m.step_demand(0.0, 1.0, 20.0, 20.0);
    let road = v.road_load_n(20.0) * v.spec.body.wheel_radius_m;
    assert!(s.wheel_torque_nm > road && s.wheel_torque_nm < 1.05 * road, "{} vs {road}", s.wheel_torque_nm);
    // accelerating at 1 m/s²: at least the body's mass
    let a = m.step_demand(0.0, 1.0, 10.0, 11.0);
    let inertia = a.wheel_torque_nm - m.step_demand(0.0, 1.0, 10.5, 10.5).wheel_torque_nm;
    let body = v.spec.body.mass_kg * v.spec.body.wheel_radius_m;
    assert!(inertia > body && inertia < 1.1 * body, "{inertia} vs {body}");
}

#[test]
fn every_engine_choice_balances_mg1_and_meets_the_wheels() {
    let v = prius();
    let m = Model::new(&v);
    let s = m.step_demand(0.0, 1.0, 15.0, 15.5);
    let (_, on) = m.choices(&s, &ControlGrid::default(), m.battery.ocv.eval(0.6));
    assert!(on.len() > 10, "{}", on.len());
    let r = &v.ratios;
    for c in &on {
        assert!((c.engine_torque_nm + r.k1 * c.mg1_torque_nm).abs() < 1e-9, "{c:?}");
        let q = c.mg2_torque_nm + r.k2 * c.mg1_torque_nm;
        let wheel = q * r.wheel_per_mg2_torque();
        assert!(wheel >= s.wheel_torque_nm && wheel < s.wheel_torque_nm * 1.1, "{wheel} vs {}", s.wheel_torque_nm);
        let full = v.engine_maps.full_load_nm.eval(c.engine_speed_radps);
        assert!(c.engine_torque_nm <= full + 1e-9);
    }
    // the Pareto set: more fuel buys less battery power (within the converter's few watts)
    let mut by_fuel = on.clone();
    by_fuel.sort_by(|a, b| a.fuel_g.total_cmp(&b.fuel_g));
    for w in by_fuel.windows(2) {
        assert!(w[1].bus_w < w[0].bus_w + 50.0, "{w:?}");
    }
    assert!(on.len() < 200, "pruned: {} of about {}", on.len(), (4200 / 100) * (130 / 4));
}

#[test]
fn a_bad_grid_or_start_is_an_error() {
    let v = prius();
    let st = Settings { dt_s: 1.0, soc_step_frac: 0.0, soc_start_frac: 0.6, control: ControlGrid::default() };
    let t = [0.0, 1.0, 2.0, 3.0];
    let sp = [0.0, 1.0, 2.0, 0.0];
    assert_eq!(optimize(&v, "x", &t, &sp, &st, &|_, _| ()).unwrap_err(), OptimizeError::BadGrid(0.0));
    let st = Settings { soc_step_frac: 0.001, soc_start_frac: 0.95, ..st };
    assert!(matches!(optimize(&v, "x", &t, &sp, &st, &|_, _| ()), Err(OptimizeError::NoFeasibleRun { .. })));
    let st = Settings { soc_start_frac: 0.6, ..st };
    assert!(matches!(optimize(&v, "x", &t[..2], &sp[..2], &st, &|_, _| ()), Err(OptimizeError::TooShort(_))));
    assert!(optimize(&v, "x", &t, &sp, &st, &|_, _| ()).is_ok());
}

#[test]
fn the_parts_of_a_run_add_up_to_it() {
    let v = prius();
    let st = Settings { dt_s: 1.0, soc_step_frac: 0.002, soc_start_frac: 0.6, control: ControlGrid::default() };
    // away to 15 m/s, cruise, brake to rest, twice
    let t: Vec<f64> = (0..=80).map(f64::from).collect();
    let sp: Vec<f64> = t.iter().map(|&t| (t % 40.0).min(15.0).min(40.0 - t % 40.0 - 5.0).max(0.0)).collect();
    let o = optimize(&v, "x", &t, &sp, &st, &|_, _| ()).unwrap();
    let (a, b, all) = (o.part(0.0, 30.0), o.part(30.0, 1e9), o.part(0.0, 1e9));
    let close = |x: f64, y: f64| (x - y).abs() <= 1e-9 * y.abs().max(1.0);
    assert!(close(all.fuel_g, o.fuel_g) && close(all.distance_m, o.distance_m), "{all:?} {o:?}");
    assert!(close(all.battery_chemical_j, o.battery_chemical_j) && close(all.engine_work_j, o.engine_work_j));
    assert!(
        close(a.fuel_g + b.fuel_g, o.fuel_g)
            && close(a.battery_chemical_j + b.battery_chemical_j, o.battery_chemical_j)
    );
    assert!(a.distance_m > 0.0 && b.distance_m > 0.0 && o.fuel_g > 0.0, "{a:?} {b:?}");
    // the battery's energy follows the SOC: charged (negative) where the SOC rose
    let soc_at = |t_s: f64| o.points.iter().find(|p| p.t_s >= t_s).map_or(o.soc_end_frac, |p| p.soc_frac);
    assert_eq!(a.battery_chemical_j < 0.0, soc_at(30.0) > o.soc_start_frac, "{a:?}");
}

#[test]
fn a_trace_the_vehicle_cannot_follow_is_named_where() {
    // the US06's last launch: 0 to 51 mph at up to 2.8 m/s², more than the
    // Prius makes at 47 mph (its driver falls behind there too)
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../cycles/us06.csv")).unwrap();
    let rows: Vec<(f64, f64)> = text
        .lines()
        .skip(1)
        .map(|l| l.split_once(',').unwrap())
        .map(|(t, v)| (t.parse().unwrap(), v.parse::<f64>().unwrap() * vehicle::MPH_TO_MPS))
        .filter(|(t, _)| *t >= 540.0 && *t <= 590.0)
        .collect();
    let (t, sp): (Vec<f64>, Vec<f64>) = rows.into_iter().unzip();
    let st = Settings { dt_s: 1.0, soc_step_frac: 0.002, soc_start_frac: 0.65, control: ControlGrid::default() };
    match optimize(&prius(), "us06", &t, &sp, &st, &|_, _| ()) {
        Err(OptimizeError::CannotFollow { t_s, .. }) => assert!((570.0..=580.0).contains(&t_s), "{t_s}"),
        other => panic!("{other:?}"),
    }
}
