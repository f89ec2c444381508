//! `launch monitor RUN_DIR` (and `launch run ... --monitor`): a terminal
//! view of a running network, refreshed at 20 Hz from the plant's
//! snapshots (`transport::monitor`): speed against the trace, SOC, the
//! vehicle and engine modes, the engine's and machines' speeds and torques,
//! each unit's answer time and misses, the latest events. It only
//! subscribes: `q` quits and the run goes on untouched.

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use ratatui::Frame;
use ratatui::layout::{Constraint, Layout};
use ratatui::style::{Modifier, Style};
use ratatui::text::Line;
use ratatui::widgets::{Block, Borders, Paragraph};
pub use transport::monitor::Watch;
use transport::monitor::{Snapshot, engine_mode_name, hvc_state_name};

/// Why a view could not be shown (not a run's directory, or no terminal
/// to draw on: exit 2; watching failed while it went).
pub use transport::monitor::WatchFailure as Failure;

fn runtime(m: impl Into<String>) -> Failure {
    Failure::Runtime(m.into())
}

/// How often the view is drawn.
pub const REFRESH: Duration = Duration::from_millis(50);

const MPS_TO_MPH: f64 = 2.236_936_292;
const RADPS_TO_RPM: f64 = 60.0 / std::f64::consts::TAU;

/// The lines of the view (also what a test reads).
pub fn lines(network: &str, s: Option<&Snapshot>) -> Vec<Line<'static>> {
    let Some(s) = s else {
        return vec![Line::from(format!("{network}: waiting for the run's first tick (q quits)..."))];
    };
    let (x, d, h) = (&s.row.sensors, &s.row.driver, &s.row.hvc);
    let (e, m1, m2) = (&s.row.engine, &s.row.mg1, &s.row.mg2);
    let sim = x.tick as f64 * 1e-3;
    let how = if s.realtime_flag != 0 { "real time" } else { "lockstep" };
    let state = if s.final_flag != 0 { "  -- run over; q quits" } else { "" };
    let mut v = vec![
        Line::styled(format!("{network}  {how}{state}"), Style::default().add_modifier(Modifier::BOLD)),
        Line::from(format!(
            "tick {} / {}  ({sim:.1} s simulated, {:.1} s wall)",
            x.tick,
            s.ticks_total,
            s.wall_ns as f64 * 1e-9
        )),
        Line::from(""),
        Line::from(format!(
            "speed  {:8.2} m/s ({:5.1} mph)   trace {:8.2} m/s   error {:+.2} m/s",
            x.vehicle_speed_mps,
            x.vehicle_speed_mps * MPS_TO_MPH,
            d.ref_speed_mps,
            x.vehicle_speed_mps - d.ref_speed_mps
        )),
        Line::from(format!(
            "SOC    {:8.1} %   battery {:6.1} V {:+7.1} A   bus {:5.0} V",
            100.0 * x.battery_soc_frac,
            x.battery_voltage_v,
            x.battery_current_a,
            x.dc_bus_voltage_v
        )),
        Line::from(format!(
            "HVC    {}   engine {}   vehicle {}   clutch {}",
            hvc_state_name(h.hvc_state_enum),
            engine_mode_name(h.engine_mode_enum),
            if h.vehicle_mode_enum == 1 { "hybrid" } else { "EV" },
            if x.clutch_engaged_flag != 0 { "engaged" } else { "released" }
        )),
        Line::from(""),
        Line::from(format!(
            "engine {:8.0} rpm {:8.1} Nm   throttle {:5.1} %   coolant {:5.1} degC",
            x.engine_speed_radps * RADPS_TO_RPM,
            x.engine_torque_nm,
            100.0 * e.throttle_frac,
            x.engine_coolant_temperature_degc
        )),
        Line::from(format!("MG1    {:8.0} rpm {:8.1} Nm", x.mg1_speed_radps * RADPS_TO_RPM, x.mg1_torque_nm)),
        Line::from(format!("MG2    {:8.0} rpm {:8.1} Nm", x.mg2_speed_radps * RADPS_TO_RPM, x.mg2_torque_nm)),
        Line::from(""),
        Line::styled("unit        answer    misses", Style::default().add_modifier(Modifier::BOLD)),
    ];
    let _ = (m1, m2);
    for (i, u) in bus::UnitId::CONTROLLERS.iter().enumerate() {
        let answer = match s.response_ns[i] {
            0 => "     -   ".to_string(),
            ns => format!("{:6.1} us", ns as f64 * 1e-3),
        };
        let lost = if s.lost_bits & (1 << i) != 0 { "  LOST" } else { "" };
        let misses = if s.realtime_flag != 0 { s.misses[i].to_string() } else { "-".into() };
        v.push(Line::from(format!("{:<10} {answer} {misses:>8}{lost}", u.name())));
    }
    v.push(Line::from(""));
    v.push(Line::styled(format!("events ({} so far)", s.events_count), Style::default().add_modifier(Modifier::BOLD)));
    v.extend(s.events().into_iter().map(Line::from));
    v
}

/// Draws the view.
pub fn render(f: &mut Frame, network: &str, s: Option<&Snapshot>) {
    let [body, help] = Layout::vertical([Constraint::Min(1), Constraint::Length(1)]).areas(f.area());
    let p = Paragraph::new(lines(network, s)).block(Block::default().borders(Borders::ALL).title(" launch monitor "));
    f.render_widget(p, body);
    f.render_widget(Paragraph::new("q quits (the run goes on)"), help);
}

/// The terminal view until `q` (or, given `done`, the run's end or `done` set).
pub fn run_tui(dir: &Path, done: Option<&AtomicBool>) -> Result<(), Failure> {
    let exit_when_over = done.is_some();
    use ratatui::crossterm::event::{self, Event, KeyCode, KeyModifiers};
    use std::io::IsTerminal;
    if !std::io::stdout().is_terminal() {
        return Err(Failure::Input(
            "the monitor draws in a terminal, and stdout is not one: run it in a terminal".into(),
        ));
    }
    let mut watch = Watch::attach(dir, Duration::from_secs(30))?;
    let mut terminal = ratatui::init();
    let result = (|| -> Result<(), Failure> {
        loop {
            watch.poll();
            let network = watch.network.clone();
            terminal.draw(|f| render(f, &network, watch.latest.as_ref())).map_err(|e| runtime(e.to_string()))?;
            if exit_when_over && (watch.over() || done.is_some_and(|d| d.load(Ordering::Relaxed))) {
                return Ok(());
            }
            if event::poll(REFRESH).map_err(|e| runtime(e.to_string()))?
                && let Event::Key(k) = event::read().map_err(|e| runtime(e.to_string()))?
            {
                let ctrl_c = k.code == KeyCode::Char('c') && k.modifiers.contains(KeyModifiers::CONTROL);
                if matches!(k.code, KeyCode::Char('q') | KeyCode::Esc) || ctrl_c {
                    return Ok(());
                }
            }
        }
    })();
    ratatui::restore();
    result
}
