//! `launch report` and `launch run --report` on real runs: every figure is a
//! PNG (or SVG) of 1600x900 with content, the page links them all, a second
//! run overlays, and a bad directory is an error.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};

use crate::common;
use common::{launch, scratch, text};

const TAG: &str = "report";

const FIGURES: [&str; 11] = [
    "01_speed",
    "02_engine_torque",
    "03_soc",
    "04_mg2_speed",
    "05_mg1_speed",
    "06_modes",
    "07_engine_mg1_speed",
    "08_engine_bsfc",
    "09_mg2_efficiency",
    "10_mg1_efficiency",
    "11_energy",
];

/// A 120 s run (the engine starts in it) with its report.
fn run_with_report(d: &Path, vehicle: &str) -> PathBuf {
    let out = d.join(vehicle);
    let v = format!("vehicles/{vehicle}.toml");
    let o = launch(&[
        "run",
        "networks/udds.toml",
        "--in-process",
        "--duration",
        "120",
        "--vehicle",
        &v,
        "--report",
        "--out",
        out.to_str().unwrap(),
        "-q",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    // the Prius's friction clutch releases as the engine starts: its jerk's figure too
    let prius = vehicle == "prius-2010";
    assert!(text(&o).contains(if prius { "12 figures" } else { "11 figures" }), "{}", text(&o));
    assert_eq!(out.join("figures/13_clutch_jerk.png").exists(), prius);
    out
}

#[test]
fn every_figure_is_a_1600x900_png_with_content_and_the_page_shows_them() {
    let _g = common::shared();
    let d = scratch(TAG, "png");
    let out = run_with_report(&d, "seed-2013");
    for name in FIGURES {
        let p = out.join("figures").join(format!("{name}.png"));
        let img = image::open(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display())).to_rgb8();
        assert_eq!(img.dimensions(), (1600, 900), "{name}");
        // not blank: a good share of the pixels are drawn, in many colours
        let drawn = img.pixels().filter(|p| p.0 != [255, 255, 255]).count();
        assert!(drawn > 1600 * 900 / 50, "{name}: only {drawn} pixels drawn");
        let mut colours: Vec<[u8; 3]> = img.pixels().map(|p| p.0).collect();
        colours.sort_unstable();
        colours.dedup();
        assert!(colours.len() > 20, "{name}: {} colours", colours.len());
    }
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    for name in FIGURES {
        assert!(html.contains(&format!("src=\"figures/{name}.png\"")), "{name} not on the page");
    }
    assert!(html.contains("SOC-corrected") && html.contains("seed-2013, udds, hvc_ecu 0.1.0 (in launch)"));
}

#[test]
fn svg_figures_and_a_second_run_overlaid() {
    let _g = common::shared();
    let d = scratch(TAG, "svg");
    let a = run_with_report(&d, "seed-2013");
    let b = run_with_report(&d, "prius-2010");
    let o = launch(&["report", a.to_str().unwrap(), "--vs", b.to_str().unwrap(), "--format", "svg"]);
    assert!(o.status.success(), "{}", text(&o));
    for name in FIGURES {
        let svg = std::fs::read_to_string(a.join("figures").join(format!("{name}.svg"))).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("width=\"1600\"") && svg.contains("height=\"900\""), "{name}");
        // both runs are named: in the title, and in the legend of every x-y figure
        assert!(svg.contains("seed-2013, udds") && svg.contains("prius-2010, udds"), "{name}: one run missing");
    }
}

#[test]
fn a_directory_without_a_run_is_an_error() {
    let _g = common::shared();
    let d = scratch(TAG, "bad");
    let o = launch(&["report", d.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("record.mf4"), "{}", text(&o));
    let o = launch(&["report", d.to_str().unwrap(), "--format", "jpeg"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
}
