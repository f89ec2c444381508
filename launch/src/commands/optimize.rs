//! `launch optimize`: the optimal fuel of a cycle by dynamic programming
//! (the `optimum` crate), checked against the same problem on grids of half
//! the step, written to DIR/optimum.json.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use optimum::{Optimum, Settings};
use rig::Failure;
use rig::spec::{Overrides, RunSpec};

use crate::cli::OptimizeArgs;

/// What `optimum.json` holds: the optimum, and the check on halved grids.
#[derive(Debug, serde::Serialize)]
struct Written<'a> {
    #[serde(flatten)]
    optimum: &'a Optimum,
    mpg: f64,
    soc_corrected_fuel_g: f64,
    soc_corrected_mpg: f64,
    solve_s: f64,
    /// The fuel on grids of half the step (SOC, engine speed and torque,
    /// EV splits), and its change from `fuel_g`.
    halved_grids_fuel_g: Option<f64>,
    halved_grids_change_frac: Option<f64>,
    /// The optimal UDDS weighed as the FTP's bags (`--ftp`).
    #[serde(skip_serializing_if = "Option::is_none")]
    ftp: Option<record::summary::Ftp>,
}

pub fn optimize(a: OptimizeArgs) -> Result<ExitCode, Failure> {
    let o = Overrides {
        vehicle: a.vehicle.clone(),
        cycle: a.cycle.clone(),
        initial_soc_frac: a.soc_start,
        ..Overrides::default()
    };
    let spec = RunSpec::resolve(&a.network, &o)?;
    if a.ftp {
        super::run::check_ftp(&spec)?;
    }
    if !(a.dt_s > 0.0 && a.dt_s <= 1.0) {
        return Err(Failure::Input(format!("--dt-s {} is not in (0, 1]: the steps are 1 s or finer", a.dt_s)));
    }
    let v = &spec.vehicle;
    let cycle = &spec.cycle;
    // the runs to draw beside it, read before the solve (a wrong one is refused at once)
    let runs = if a.vs.is_empty() {
        Vec::new()
    } else {
        report::runs_of(v.name(), &cycle.name, &a.vs).map_err(|e| Failure::Input(format!("--vs {e:#}")))?
    };
    let dir =
        a.out.clone().unwrap_or_else(|| PathBuf::from("out").join(format!("optimum-{}-{}", v.name(), cycle.name)));
    super::shared::fresh_dir(&dir, a.out.is_some(), a.force)?;
    let st = Settings { dt_s: a.dt_s, soc_step_frac: a.soc_step, ..Settings::from_soc(spec.initial_soc_frac) };
    let show = super::shared::show_progress(a.quiet);
    let solve = |st: &Settings, what: &str| -> Result<(Optimum, f64), Failure> {
        let bar = rig::progress::bar(1, show);
        bar.set_message(what.to_string());
        let t0 = Instant::now();
        let r = optimum::optimize(v, &cycle.name, &cycle.times_s, &cycle.speeds_mps, st, &|k, n| {
            bar.set_length(n as u64);
            bar.set_position(k as u64);
        });
        bar.finish_and_clear();
        r.map(|o| (o, t0.elapsed().as_secs_f64())).map_err(|e| Failure::Input(format!("{}: {e}", cycle.name)))
    };
    let (opt, solve_s) = solve(&st, "solving (backward over the cycle)")?;
    let check = if a.no_check { None } else { Some(solve(&st.halved(), "solving again on halved grids")?) };
    let e = &v.spec.engine;
    let corrected_g = optimum::summary::corrected_g(v, &opt.part(0.0, f64::INFINITY));
    let mi = opt.distance_m / record::summary::M_PER_MILE;
    let mpg = |g: f64| record::summary::us_mpg(g, mi, e.fuel_density_kg_per_l);
    let ftp = a.ftp.then(|| {
        let bag1 = opt.part(0.0, super::run::FTP_BAG_S);
        let bag = (optimum::summary::corrected_g(v, &bag1), bag1.distance_m / record::summary::M_PER_MILE);
        record::summary::Ftp::from_fuel([bag, (corrected_g, mi), bag], e.fuel_density_kg_per_l)
    });
    let change = check.as_ref().map(|(h, _)| (h.fuel_g - opt.fuel_g) / opt.fuel_g.max(1e-9));
    let w = Written {
        optimum: &opt,
        mpg: mpg(opt.fuel_g),
        soc_corrected_fuel_g: corrected_g,
        soc_corrected_mpg: mpg(corrected_g),
        solve_s,
        halved_grids_fuel_g: check.as_ref().map(|(h, _)| h.fuel_g),
        halved_grids_change_frac: change,
        ftp,
    };
    let path = dir.join("optimum.json");
    let text = serde_json::to_string_pretty(&w).map_err(Failure::runtime)?;
    std::fs::write(&path, text).map_err(|e| Failure::runtime(format!("writing {}: {e}", path.display())))?;
    let schedule = dir.join("schedule.csv");
    std::fs::write(&schedule, opt.schedule_csv())
        .map_err(|e| Failure::runtime(format!("writing {}: {e}", schedule.display())))?;
    print_result(&w, &st, check.as_ref().map(|c| c.1));
    println!("  wrote {} and {} (the follower's, hvc_ecu_follow)", path.display(), schedule.display());
    if !runs.is_empty() {
        let figures = report::render_optimum(&dir.join("figures"), &optimal_run(&opt), &runs, a.format.into())
            .map_err(Failure::Runtime)?;
        for f in figures {
            println!("  figure       {}", f.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// The optimum as its figures take it.
fn optimal_run(o: &Optimum) -> report::figures::optimum::OptimalRun {
    let p = &o.points;
    report::figures::optimum::OptimalRun {
        label: "optimum (dynamic programming)".into(),
        time_s: p.iter().map(|q| q.t_s).collect(),
        soc_frac: p.iter().map(|q| q.soc_frac).collect(),
        engine_on: p.iter().map(|q| q.engine_on).collect(),
        engine_speed_rpm: p.iter().map(|q| q.engine_speed_rpm).collect(),
        engine_torque_nm: p.iter().map(|q| q.engine_torque_nm).collect(),
    }
}

fn print_result(w: &Written, st: &Settings, check_s: Option<f64>) {
    let o = w.optimum;
    println!(
        "optimum: {} over {} ({:.0} s, {:.2} km), SOC {:.3} -> {:.4} (charge sustaining)",
        o.vehicle,
        o.cycle,
        o.points.len() as f64 * o.dt_s,
        o.distance_m / 1000.0,
        o.soc_start_frac,
        o.soc_end_frac
    );
    println!(
        "  grids        {} s steps, SOC {}, engine {} rpm x {} N*m, {} EV splits",
        st.dt_s,
        st.soc_step_frac,
        st.control.engine_speed_step_rpm,
        st.control.engine_torque_step_nm,
        st.control.ev_splits
    );
    println!(
        "  fuel         {:.1} g ({} starts, {:.1} g of it)   {:.1} mpg   SOC-corrected {:.1} g, {:.1} mpg",
        o.fuel_g, o.starts, o.start_fuel_g, w.mpg, w.soc_corrected_fuel_g, w.soc_corrected_mpg
    );
    println!("  engine on    {:.1} % of the time", 100.0 * o.engine_on_frac);
    if let Some(f) = &w.ftp {
        println!(
            "  FTP          {:.1} mpg (bag 1 {:.1} g over {:.2} mi, bag 2 {:.1} g over {:.2} mi; \
             the optimum's engine is warm throughout, so bag 3 is bag 1 and cold = hot)",
            f.ftp_mpg, f.bag1_fuel_g, f.bag1_mi, f.bag2_fuel_g, f.bag2_mi
        );
    }
    match (w.halved_grids_fuel_g, w.halved_grids_change_frac) {
        (Some(h), Some(c)) => println!(
            "  grid check   {h:.1} g on grids of half the step: {:+.2} % ({} 0.5 %)",
            100.0 * c,
            if c.abs() < 0.005 { "within" } else { "NOT within" }
        ),
        _ => println!("  grid check   skipped (--no-check)"),
    }
    let more = check_s.map_or(String::new(), |s| format!(", {s:.1} s on the halved grids"));
    println!("  solved in    {:.1} s{more}, on both cores", w.solve_s);
}
