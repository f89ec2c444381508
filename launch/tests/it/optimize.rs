//! `launch optimize`: the optimum of a cycle is at most what any strategy
//! we ship burns on it, its grid is fine enough (halving it moves the fuel
//! by under 0.5 %), the follower build plays its schedule through the
//! plant, and bad values are refused.

use crate::common::{self, launch, scratch, text};

#[test]
fn the_optimum_burns_at_most_what_every_shipped_strategy_does_and_its_grid_is_fine_enough() {
    let _g = common::shared();
    let s = scratch("optimize", "hwfet");
    let out = s.join("opt");
    let o = launch(&[
        "optimize",
        "--vehicle",
        "vehicles/prius-2010.toml",
        "--cycle",
        "hwfet",
        "--out",
        out.to_str().unwrap(),
        "-q",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("within 0.5 %"), "{}", text(&o));
    let j = common::json(&out.join("optimum.json"));
    let fuel = j["fuel_g"].as_f64().unwrap();
    let change = j["halved_grids_change_frac"].as_f64().unwrap();
    assert!(change.abs() < 0.005, "halving the grids moves the optimum by {:.2} %", 100.0 * change);
    assert!(j["soc_end_frac"].as_f64().unwrap() >= j["soc_start_frac"].as_f64().unwrap(), "charge sustaining");
    let points = j["points"].as_array().unwrap();
    assert_eq!(points.len(), 765, "one point a second of the HWFET");
    let fuel_sum: f64 = points.iter().map(|p| p["fuel_g"].as_f64().unwrap()).sum();
    assert!((fuel_sum - fuel).abs() < 1e-6 * fuel, "the points add up to the fuel: {fuel_sum} vs {fuel}");
    let corrected = j["soc_corrected_fuel_g"].as_f64().unwrap();
    for network in ["networks/udds.toml", "networks/udds-ecms.toml", "networks/udds-adaptive.toml"] {
        let dir = s.join(network.replace(['/', '.'], "_"));
        let o = launch(&[
            "run",
            network,
            "--vehicle",
            "vehicles/prius-2010.toml",
            "--cycle",
            "hwfet",
            "--in-process",
            "-q",
            "--out",
            dir.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", text(&o));
        let run = common::summary(&dir);
        assert!(
            corrected <= run.soc_corrected_fuel_g,
            "{network}: the optimum {corrected:.1} g is above the strategy's {:.1} g (SOC-corrected)",
            run.soc_corrected_fuel_g
        );
    }
    figures_beside_a_run(&s);
    follower_plays_the_schedule(&s, &out, &j);
}

/// `--vs RUN`: the optimum's figures beside a run of its cycle, and a run
/// of another cycle refused before any solving.
fn figures_beside_a_run(s: &std::path::Path) {
    let run = s.join("networks_udds_toml");
    let (r, figs) = (run.to_str().unwrap(), s.join("figs"));
    let args = ["optimize", "--vehicle", "vehicles/prius-2010.toml", "--no-check", "-q", "--vs", r];
    let o = launch(&[&args[..], &["--cycle", "hwfet", "--out", figs.to_str().unwrap()]].concat());
    assert!(o.status.success(), "{}", text(&o));
    for f in ["optimum_soc", "optimum_engine_on", "optimum_engine_bsfc"] {
        let png = std::fs::read(figs.join("figures").join(format!("{f}.png"))).unwrap();
        assert!(png.starts_with(b"\x89PNG") && png.len() > 20_000, "{f}: {} bytes", png.len());
    }
    let o = launch(&[&args[..], &["--cycle", "udds", "--out", s.join("figs2").to_str().unwrap()]].concat());
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("not of this optimum's prius-2010 over udds"), "{}", text(&o));
    assert!(!s.join("figs2").join("optimum.json").exists());
}

/// The follower build plays `schedule.csv` through the full plant: it
/// starts the engine as often as the optimum does, keeps most of its fuel
/// economy, and refuses another cycle's schedule.
fn follower_plays_the_schedule(s: &std::path::Path, opt: &std::path::Path, j: &serde_json::Value) {
    let root = common::root();
    let body = |cycle: &str| {
        format!(
            "vehicle = \"{}\"\ncycle = \"{cycle}\"\ninitial_soc_frac = 0.65\n[units.hvc_ecu]\nbinary = \"{}\"\n\
             params = {{ schedule_file = \"{}\" }}\n",
            root.join("vehicles/prius-2010.toml").display(),
            common::unit_binary("hvc_ecu_follow").display(),
            opt.join("schedule.csv").display()
        )
    };
    let net = s.join("follow.toml");
    std::fs::write(&net, body("hwfet")).unwrap();
    let dir = s.join("follow");
    let o = launch(&["run", net.to_str().unwrap(), "--in-process", "-q", "--out", dir.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    let run = common::summary(&dir);
    let starts = j["starts"].as_u64().unwrap();
    assert!(
        run.engine_start_count.abs_diff(starts) <= 1,
        "the follower started the engine {} times, the optimum {starts}",
        run.engine_start_count
    );
    let corrected = j["soc_corrected_fuel_g"].as_f64().unwrap();
    let gap = run.soc_corrected_fuel_g / corrected - 1.0;
    assert!(
        (-0.01..0.06).contains(&gap),
        "the follower burns {:.1} g (SOC-corrected), the optimum {corrected:.1} g: {:+.1} %",
        run.soc_corrected_fuel_g,
        100.0 * gap
    );
    std::fs::write(&net, body("udds")).unwrap();
    let o = launch(&["run", net.to_str().unwrap(), "--in-process", "-q", "--out", s.join("wrong").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("is the optimum of prius-2010 over hwfet"), "{}", text(&o));
}

#[test]
fn bad_optimize_values_are_refused_with_what_is_wrong() {
    let _g = common::shared();
    let s = scratch("optimize", "bad");
    let dir = s.join("o");
    let d = dir.to_str().unwrap();
    for (args, says) in [
        (vec!["--soc-start", "0.95"], "initial SOC 0.95"),
        (vec!["--dt-s", "2"], "--dt-s 2 is not in (0, 1]"),
        (vec!["--soc-step", "0"], "SOC grid step 0"),
        (vec!["--cycle", "nonesuch.csv"], "nonesuch.csv"),
        (vec!["--vs", "no/such/run"], "--vs no/such/run"),
    ] {
        let mut all = vec!["optimize", "--no-check", "-q", "--out", d, "--force"];
        all.extend(args.iter().copied());
        let o = launch(&all);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", text(&o));
        assert!(text(&o).contains(says), "{args:?}: {}", text(&o));
    }
}
