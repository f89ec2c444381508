//! `launch compare`: the same network run twice, as the network file has it
//! (the baseline) and with units swapped for other builds, side by side.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use record::Summary;
use serde::{Deserialize, Serialize};

use crate::failure::Failure;
use crate::spec::{Output, Overrides, RunSpec};

/// One figure of both runs.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Delta {
    pub baseline: f64,
    pub swapped: f64,
    /// `swapped - baseline`.
    pub diff: f64,
    /// `100 * diff / |baseline|`; none when the baseline is 0.
    pub pct: Option<f64>,
}

impl Delta {
    fn of(baseline: f64, swapped: f64) -> Delta {
        let diff = swapped - baseline;
        let pct = (baseline != 0.0 && baseline.is_finite()).then(|| 100.0 * diff / baseline.abs());
        Delta { baseline, swapped, diff, pct }
    }
}

/// What `compare.json` holds.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Comparison {
    /// The swaps, `UNIT=BINARY`.
    pub swaps: Vec<String>,
    pub baseline: Summary,
    pub swapped: Summary,
    /// Every figure of the table, by key (`soc_corrected_mpg`, ...).
    pub delta: BTreeMap<String, Delta>,
}

/// A row of the table: key, label, the figure, digits, whether higher is better.
struct Figure {
    key: &'static str,
    label: &'static str,
    get: fn(&Summary) -> Option<f64>,
    digits: usize,
    better: Better,
}

#[derive(Clone, Copy, PartialEq)]
enum Better {
    Higher,
    Lower,
    Neither,
}

const FIGURES: &[Figure] = &[
    Figure { key: "fuel_g", label: "fuel g", get: |s| Some(s.fuel_g), digits: 1, better: Better::Lower },
    Figure {
        key: "fuel_l_per_100km",
        label: "fuel L/100km",
        get: |s| s.fuel_l_per_100km,
        digits: 3,
        better: Better::Lower,
    },
    Figure { key: "mpg", label: "mpg", get: |s| s.mpg, digits: 1, better: Better::Higher },
    Figure {
        key: "soc_corrected_mpg",
        label: "SOC-corrected mpg",
        get: |s| s.soc_corrected_mpg,
        digits: 1,
        better: Better::Higher,
    },
    Figure {
        key: "soc_start_pct",
        label: "SOC start %",
        get: |s| Some(100.0 * s.soc_start_frac),
        digits: 2,
        better: Better::Neither,
    },
    Figure {
        key: "soc_end_pct",
        label: "SOC end %",
        get: |s| Some(100.0 * s.soc_end_frac),
        digits: 2,
        better: Better::Neither,
    },
    Figure {
        key: "soc_min_pct",
        label: "SOC min %",
        get: |s| Some(100.0 * s.soc_min_frac),
        digits: 2,
        better: Better::Neither,
    },
    Figure {
        key: "soc_max_pct",
        label: "SOC max %",
        get: |s| Some(100.0 * s.soc_max_frac),
        digits: 2,
        better: Better::Neither,
    },
    Figure {
        key: "speed_error_rms_mph",
        label: "tracking rms mph",
        get: |s| Some(s.speed_error_rms_mph),
        digits: 3,
        better: Better::Lower,
    },
    Figure {
        key: "speed_error_max_mph",
        label: "tracking max mph",
        get: |s| Some(s.speed_error_max_mph),
        digits: 2,
        better: Better::Lower,
    },
    Figure {
        key: "trace_violation_ticks",
        label: "trace violations",
        get: |s| Some(s.trace_violation_ticks as f64),
        digits: 0,
        better: Better::Lower,
    },
    Figure {
        key: "engine_start_count",
        label: "engine starts",
        get: |s| Some(s.engine_start_count as f64),
        digits: 0,
        better: Better::Lower,
    },
    Figure {
        key: "ev_pct",
        label: "EV mode %",
        get: |s| Some(100.0 * s.time_share.ev_frac),
        digits: 1,
        better: Better::Neither,
    },
    Figure {
        key: "hybrid_pct",
        label: "hybrid mode %",
        get: |s| Some(100.0 * s.time_share.hybrid_frac),
        digits: 1,
        better: Better::Neither,
    },
    Figure {
        key: "engine_off_pct",
        label: "engine off %",
        get: |s| Some(100.0 * s.time_share.engine_off_frac),
        digits: 1,
        better: Better::Neither,
    },
    Figure {
        key: "engine_idle_pct",
        label: "engine idle %",
        get: |s| Some(100.0 * s.time_share.engine_idle_frac),
        digits: 1,
        better: Better::Neither,
    },
    Figure {
        key: "engine_power_pct",
        label: "engine power %",
        get: |s| Some(100.0 * s.time_share.engine_power_frac),
        digits: 1,
        better: Better::Neither,
    },
    Figure { key: "wall_time_s", label: "wall time s", get: |s| Some(s.wall_time_s), digits: 2, better: Better::Lower },
];

impl Comparison {
    pub fn new(swaps: Vec<String>, baseline: Summary, swapped: Summary) -> Comparison {
        let delta = FIGURES
            .iter()
            .filter_map(|f| Some((f.key.to_string(), Delta::of((f.get)(&baseline)?, (f.get)(&swapped)?))))
            .collect();
        Comparison { swaps, baseline, swapped, delta }
    }

    pub fn get(&self, key: &str) -> Option<&Delta> {
        self.delta.get(key)
    }

    /// The side-by-side table.
    pub fn table(&self) -> String {
        let build = |s: &Summary| {
            s.processes.iter().filter(|p| p.unit != "plant").map(|p| p.build.clone()).collect::<Vec<_>>().join(", ")
        };
        let mut s = String::new();
        s.push_str(&format!(
            "  {} on {} over {} ({:.1} s)\n",
            self.baseline.network, self.baseline.vehicle, self.baseline.cycle, self.baseline.sim_time_s
        ));
        s.push_str(&format!("  baseline: {}\n", build(&self.baseline)));
        s.push_str(&format!("  swapped:  {}  ({})\n", build(&self.swapped), self.swaps.join(", ")));
        s.push_str(&format!("  {:<20} {:>12} {:>12} {:>12} {:>9}\n", "", "baseline", "swapped", "delta", "%"));
        for f in FIGURES {
            let Some(d) = self.get(f.key) else {
                s.push_str(&format!("  {:<20} {:>12} {:>12}\n", f.label, "-", "-"));
                continue;
            };
            let n = f.digits;
            let pct = d.pct.map(|p| format!("{p:+.1} %")).unwrap_or_else(|| "-".into());
            let mark = match f.better {
                Better::Neither => "",
                // a change under 0.5 % is noise, not better or worse
                _ if d.diff == 0.0 || d.pct.is_some_and(|p| p.abs() < 0.5) => "",
                Better::Higher if d.diff > 0.0 => "  better",
                Better::Lower if d.diff < 0.0 => "  better",
                _ => "  worse",
            };
            s.push_str(&format!(
                "  {:<20} {:>12.n$} {:>12.n$} {:>+12.n$} {pct:>9}{mark}\n",
                f.label, d.baseline, d.swapped, d.diff
            ));
        }
        s
    }
}

/// Runs the baseline into `dir/baseline` and the swapped network into
/// `dir/swapped`, writes `dir/compare.json`.
pub fn compare(
    network: &Path,
    o: &Overrides,
    dir: &Path,
    progress: bool,
    stop: &Arc<AtomicBool>,
) -> Result<Comparison, Failure> {
    if o.swaps.is_empty() {
        return Err(Failure::Input("nothing to compare: give at least one --swap UNIT=BINARY".into()));
    }
    let baseline_spec = RunSpec::resolve(network, &Overrides { swaps: Vec::new(), ..o.clone() })?;
    let swapped_spec = RunSpec::resolve(network, o)?;
    let run = |spec: &RunSpec, name: &str| -> Result<Summary, Failure> {
        let out = Output { dir: dir.join(name), progress };
        std::fs::create_dir_all(&out.dir)
            .map_err(|e| Failure::Input(format!("cannot create {}: {e}", out.dir.display())))?;
        if progress {
            tracing::info!("running the {name} network into {}", out.dir.display());
        }
        crate::supervise::run_network(spec, &out, stop)
    };
    let baseline = run(&baseline_spec, "baseline")?;
    let swapped = run(&swapped_spec, "swapped")?;
    let swaps = o.swaps.iter().map(|(u, b)| format!("{}={}", u.name(), b.display())).collect();
    let c = Comparison::new(swaps, baseline, swapped);
    let json = serde_json::to_string_pretty(&c).map_err(|e| Failure::Runtime(e.into()))?;
    let path = dir.join("compare.json");
    std::fs::write(&path, json + "\n").map_err(|e| Failure::runtime(format!("writing {}: {e}", path.display())))?;
    Ok(c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn delta_and_percentage() {
        let d = Delta::of(80.0, 88.0);
        assert_eq!(d.diff, 8.0);
        assert_eq!(d.pct, Some(10.0));
        let d = Delta::of(-2.0, -1.0);
        assert_eq!(d.pct, Some(50.0));
        assert_eq!(Delta::of(0.0, 3.0).pct, None);
    }
}
