#![allow(clippy::unwrap_used, clippy::expect_used)]

use super::*;

/// The plan of a sweep file with `body`, written to a directory of its own
/// (removed after).
fn plan(body: &str) -> Result<Plan, InputError> {
    static N: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let n = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("plan-test-{}-{n}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("s{}.toml", body.bytes().map(u64::from).sum::<u64>()));
    std::fs::write(&path, format!("network = \"udds.toml\"\n{body}")).unwrap();
    let p = Plan::load(&path);
    let _ = std::fs::remove_dir_all(&dir);
    p
}

fn cells(p: &Plan) -> Vec<Vec<String>> {
    p.rows.iter().map(|r| r.values.iter().map(|v| v.as_ref().map_or("-".into(), |v| v.to_string())).collect()).collect()
}

#[test]
fn axes_keep_the_files_order_and_the_last_varies_fastest() {
    let p = plan("[axes]\ncycle = [\"udds\", \"hwfet\"]\ninitial_soc_frac = [0.6, 0.65, 0.7]\n").unwrap();
    let keys: Vec<&str> = p.columns.iter().map(|c| c.key.as_str()).collect();
    assert_eq!(keys, ["cycle", "initial_soc_frac"]);
    assert_eq!(cells(&p)[..4], [["udds", "0.6"], ["udds", "0.65"], ["udds", "0.7"], ["hwfet", "0.6"]]);
    assert_eq!(p.rows.len(), 6);
    assert!(p.rows.iter().enumerate().all(|(i, r)| r.index == i));
    // the other order: the other nesting
    let q = plan("[axes]\ninitial_soc_frac = [0.6, 0.65, 0.7]\ncycle = [\"udds\", \"hwfet\"]\n").unwrap();
    assert_eq!(cells(&q)[..2], [["0.6", "udds"], ["0.6", "hwfet"]]);
}

#[test]
fn when_gives_an_axis_only_where_an_earlier_one_has_its_value() {
    let p = plan(
        "[axes]\n\"build.hvc_ecu\" = [\"hvc_ecu\", \"hvc_ecu_ecms\"]\n\"hvc_ecu.equivalence_factor\" = { from = 2.0, to = 3.5, count = 7, when = { \"build.hvc_ecu\" = \"hvc_ecu_ecms\" } }\n",
    )
    .unwrap();
    assert_eq!(p.rows.len(), 8);
    assert_eq!(cells(&p)[0], ["hvc_ecu", "-"]);
    let efs: Vec<String> = cells(&p)[1..].iter().map(|c| c[1].clone()).collect();
    assert_eq!(efs, ["2", "2.25", "2.5", "2.75", "3", "3.25", "3.5"]);
    assert_eq!(p.columns[1].when, ["build.hvc_ecu"]);
    // the rule-based row sets no parameter, and runs its own build
    let o = p.overrides(&p.rows[0]);
    assert!(o.params.is_empty() && o.swaps.is_empty());
    let o = p.overrides(&p.rows[3]);
    assert_eq!(o.params, [(UnitId::HvcEcu, "equivalence_factor".to_string(), toml::Value::Float(2.5))]);
    assert_eq!(o.swaps.len(), 1);
    assert!(o.swaps[0].1.ends_with("hvc_ecu_ecms"));
    assert_eq!(p.rows[3].name, "3-hvc_ecu_ecms_equivalence_factor=2.5".replace("3-", "003-"));
}

#[test]
fn ranges_by_step_include_the_end_without_float_noise() {
    let p = plan("[axes]\n\"driver.kp\" = { from = 0.1, to = 0.3, step = 0.1 }\n").unwrap();
    assert_eq!(cells(&p), [["0.1"], ["0.2"], ["0.3"]]);
    let p = plan("[axes]\nduration_s = { from = 10, to = 30, count = 3 }\n").unwrap();
    assert_eq!(cells(&p), [["10"], ["20"], ["30"]]);
    let p = plan("[axes]\nseed = { count = 3 }\n").unwrap();
    assert_eq!(cells(&p), [["0"], ["1"], ["2"]]);
}

#[test]
fn zip_pairs_axes_and_limit_cuts() {
    let p = plan("combine = \"zip\"\n[axes]\ncycle = [\"udds\", \"hwfet\"]\ninitial_soc_frac = [0.6, 0.7]\n").unwrap();
    assert_eq!(cells(&p), [["udds", "0.6"], ["hwfet", "0.7"]]);
    let p = plan("limit = 5\n[axes]\nseed = { count = 1000 }\ncycle = [\"udds\", \"hwfet\"]\n").unwrap();
    assert_eq!(p.rows.len(), 5);
    assert_eq!(cells(&p)[4], ["2", "udds"]);
    let e = plan("[axes]\na = { count = 1000000 }\n").unwrap_err();
    assert!(e.to_string().contains("unknown axis"), "{e}");
    let e = plan("[axes]\nseed = { count = 1000 }\n\"driver.kp\" = { from = 0, to = 1, count = 1001 }\n").unwrap_err();
    assert!(e.to_string().contains("more than 1000000 runs"), "{e}");
}

#[test]
fn draws_are_per_seed_the_same_on_every_call_and_within_their_range() {
    let body = "[axes]\nseed = { count = 200 }\n[sample]\ninitial_soc_frac = { uniform = [0.6, 0.7] }\n\"driver.kp\" = { normal = [1.0, 0.1] }\n";
    let (p, q) = (plan(body).unwrap(), plan(body).unwrap());
    assert_eq!(cells(&p), cells(&q));
    assert_eq!(p.columns.len(), 3);
    assert!(p.columns[1].sampled && p.columns[2].sampled);
    let soc: Vec<f64> = p.rows.iter().map(|r| r.values[1].as_ref().unwrap().number().unwrap()).collect();
    assert!(soc.iter().all(|s| (0.6..0.7).contains(s)));
    let mean = soc.iter().sum::<f64>() / soc.len() as f64;
    assert!((mean - 0.65).abs() < 0.01, "{mean}");
    let kp: Vec<f64> = p.rows.iter().map(|r| r.values[2].as_ref().unwrap().number().unwrap()).collect();
    let m = kp.iter().sum::<f64>() / kp.len() as f64;
    let sd = (kp.iter().map(|x| (x - m).powi(2)).sum::<f64>() / kp.len() as f64).sqrt();
    assert!((m - 1.0).abs() < 0.03 && (sd - 0.1).abs() < 0.02, "{m} {sd}");
    // another key, another stream
    assert_ne!(draw(&Draw::Uniform([0.0, 1.0]), 1, "a"), draw(&Draw::Uniform([0.0, 1.0]), 1, "b"));
    // the draws set the run's values; names carry the seed, not the draws
    let o = p.overrides(&p.rows[0]);
    assert_eq!(o.initial_soc_frac, Some(soc[0]));
    assert_eq!(p.rows[7].name, "007-seed=7");
}

#[test]
fn bad_axes_name_their_key_and_value() {
    for (body, want) in [
        ("[axes]\n", "[axes] is empty"),
        ("[axes]\ncycle = [1]\n", "key `axes.cycle` = 1"),
        ("[axes]\n\"build.plant\" = [\"x\"]\n", "the plant"),
        ("[axes]\nseed = [-1]\n", "axes.seed` = -1"),
        ("[axes]\ninitial_soc_frac = { from = 0.6, to = 0.7 }\n", "`step` or `count`"),
        ("[axes]\ninitial_soc_frac = { values = [0.6], from = 0.6 }\n", "not both"),
        ("[axes]\ninitial_soc_frac = { valuez = [0.6] }\n", "unknown key `valuez`"),
        (
            "[axes]\ncycle = [\"udds\"]\nseed = { count = 2, when = { vehicle = \"x\" } }\n",
            "`vehicle` is not an axis before",
        ),
        (
            "combine = \"zip\"\n[axes]\ncycle = [\"udds\"]\nseed = { count = 1, when = { cycle = \"udds\" } }\n",
            "`when` needs",
        ),
        ("limit = 0\n[axes]\nseed = [1]\n", "key `limit` = 0"),
        ("[axes]\nseed = [1]\n[sample]\nseed = { uniform = [0, 1] }\n", "a draw sets a number"),
        ("[axes]\nseed = [1]\n[sample]\ninitial_soc_frac = { uniform = [0.7, 0.6] }\n", "LOW below HIGH"),
        ("[axes]\nseed = [1]\n[sample]\ninitial_soc_frac = { beta = [1, 2] }\n", "unknown variant `beta`"),
        ("nonsense = 1\n[axes]\nseed = [1]\n", "unknown field `nonsense`"),
    ] {
        let e = plan(body).map(|p| p.rows.len()).unwrap_err().to_string();
        assert!(e.contains(want), "{body:?}: {e}");
    }
}
