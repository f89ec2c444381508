//! The arguments of the commands that work on results rather than run a
//! network: `launch report` (a run's figures) and `launch optimize` (a
//! cycle's optimum).

use std::path::PathBuf;

use clap::Args;

#[derive(Debug, Args)]
pub struct ReportArgs {
    /// A run directory (what `launch run` wrote: record.mf4, summary.json).
    pub dir: PathBuf,
    /// Overlay a second run directory in another colour.
    #[arg(long, value_name = "OTHER_DIR")]
    pub vs: Option<PathBuf>,
    /// Image format of the figures.
    #[arg(long, value_enum, default_value_t = FormatArg::Png)]
    pub format: FormatArg,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum FormatArg {
    Png,
    Svg,
}

impl From<FormatArg> for report::Format {
    fn from(f: FormatArg) -> report::Format {
        match f {
            FormatArg::Png => report::Format::Png,
            FormatArg::Svg => report::Format::Svg,
        }
    }
}

#[derive(Debug, Args)]
pub struct OptimizeArgs {
    /// The network whose vehicle, cycle and start SOC are used.
    #[arg(long, default_value = "networks/udds.toml")]
    pub network: PathBuf,
    /// Vehicle file, instead of the network's.
    #[arg(long, value_name = "PATH")]
    pub vehicle: Option<PathBuf>,
    /// Drive cycle: `udds`, `hwfet` or a CSV file, instead of the network's.
    #[arg(long, value_name = "NAME|PATH")]
    pub cycle: Option<String>,
    /// Start SOC (fraction), instead of the network's `initial_soc_frac`;
    /// the run ends at least there.
    #[arg(long, value_name = "F")]
    pub soc_start: Option<f64>,
    /// Time step (s): 1 or finer.
    #[arg(long, default_value_t = optimum::DEFAULT_DT_S, value_name = "S")]
    pub dt_s: f64,
    /// SOC grid step (fraction).
    #[arg(long, default_value_t = optimum::DEFAULT_SOC_STEP_FRAC, value_name = "F")]
    pub soc_step: f64,
    /// Skip solving again on grids of half the step (the check that the grid is fine enough).
    #[arg(long)]
    pub no_check: bool,
    /// Weigh the optimal UDDS as the FTP's bags (40 CFR 600: 0.43 cold,
    /// 0.57 hot, every bag SOC-corrected), beside `launch run --ftp`'s
    /// figure. The optimum knows no engine warm-up, so its bag 3 is its
    /// bag 1: a bound for every strategy's FTP, whose cold bag costs more.
    #[arg(long)]
    pub ftp: bool,
    /// A run of the same vehicle and cycle to draw beside the optimum
    /// (repeat it for more): SOC trajectories, engine on, operating points
    /// on the BSFC map, in DIR/figures.
    #[arg(long, value_name = "RUN_DIR")]
    pub vs: Vec<PathBuf>,
    /// The figures' format.
    #[arg(long, value_enum, default_value_t = FormatArg::Png)]
    pub format: FormatArg,
    /// Where optimum.json goes [default: out/optimum-<vehicle>-<cycle>].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Replace what --out holds.
    #[arg(long)]
    pub force: bool,
    /// No progress bar.
    #[arg(short, long)]
    pub quiet: bool,
}
