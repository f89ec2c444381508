//! The power-split gear train with the carrier-1 clutch, and the vehicle's
//! longitudinal dynamics, as one two-degree-of-freedom mechanical system.
//!
//! # Derivation
//!
//! The report's signs came through OCR inconsistently (Eq. 11 against Eq. 34,
//! Eq. 27 against its text), so the dynamics are derived here from its
//! kinematics and free-body diagrams, by virtual power (Lagrange's equations
//! for a system of rigid bodies with ideal, lossless gear meshes).
//!
//! Kinematics. Willis' equation for the power-split set (Eq. 1), with ring
//! radius `R_r1`, sun radius `R_s1` and `ρ1 = R_s1 / R_r1` (sun to MG1,
//! carrier 1 to the engine):
//! `ω_s1 ρ1 + ω_r = (1 + ρ1) ω_c1`. The reduction set has carrier 2 grounded,
//! so `ω_r = -ρ2 ω_m` (sun 2 to MG2). Substituting gives Eq. 15:
//!
//! ```text
//! ω_g = k1 ω_e + k2 ω_m,    k1 = (1 + ρ1) / ρ1,   k2 = ρ2 / ρ1
//! ```
//!
//! and the wheels turn at `ω_w = ω_r / G_d = -(ρ2 / G_d) ω_m`. With the clutch
//! engaged `ω_e = 0`, which is Eq. 6 (`ω_r = -ρ1 ω_g`).
//!
//! Generalised speeds `q = (ω_e, ω_m)`. Kinetic energy:
//!
//! ```text
//! 2 KE = J_e ω_e² + J_g ω_g² + J_m ω_m² + (J_r + J_v / G_d²) ω_r²
//!   J_e = I_engine + I_c1,  J_g = I_mg1 + I_s1,  J_m = I_mg2 + I_s2,
//!   J_v = m r² + I_wheels
//! ```
//!
//! so the mass matrix `M` (symmetric, positive definite) is
//!
//! ```text
//! M = | J_e + J_g k1²      J_g k1 k2                                |
//!     | J_g k1 k2          J_g k2² + J_m + (J_r + J_v / G_d²) ρ2²   |
//! ```
//!
//! Its first row is the report's Eq. 17. The generalised forces follow from
//! the power of each torque, `Σ T_i ω_i = Qᵀ q`:
//!
//! ```text
//! Q_e = T_e + k1 T_g
//! Q_m = k2 T_g + T_m + (ρ2 / G_d) T_res - c ρ2² ω_m
//! ```
//!
//! where `T_res` is the road's resisting torque at the wheels (aerodynamic
//! drag, grade, rolling resistance and friction brakes; Eq. 37-40), positive
//! when it opposes forward motion, and `c` the transaxle's viscous drag at the
//! ring. The hybrid-mode dynamics (Eq. 19-20) are `M q̇ = Q`.
//!
//! Constraints enter as generalised forces: the clutch (engaged: `ω_e = 0`)
//! and the engine's resistance to turning backwards (released: `ω_e >= 0`) as
//! a force `λ` on the engine coordinate; the friction brakes and rolling
//! resistance as Coulomb friction on the wheels that sticks at standstill. With
//! the clutch engaged the system reduces to one degree of freedom with mass
//! `M_mm` (EV mode, the report's Eq. 11 with consistent signs), and because `λ`
//! acts on the engine coordinate only, engaging at a non-zero engine speed
//! conserves the generalised momentum `M_me ω_e + M_mm ω_m` of the rest of the
//! train: the energy it costs is the clutch's loss. A friction clutch of
//! capacity `C` is the same force bounded: `λ = -C` while carrier 1 turns,
//! holding (`ω_e = 0`) when that takes `λ >= -C`.
//!
//! # Integration
//!
//! Torques are held over a tick (the actuators' zero-order hold), and
//! `q' = q + dt M⁻¹ (Q + constraint forces)`. For any force held constant over
//! the step, `KE' - KE = dt Qᵀ (q + q') / 2` exactly, so the energy audit,
//! which integrates every power at the mid-step speed, closes to rounding on
//! the mechanical side: what it checks is that every element's power is
//! booked once and with the right sign.

use nalgebra::{Matrix2, Vector2};
use vehicle::Vehicle;

/// Parameters of the mechanical system, derived once from the vehicle.
#[derive(Debug, Clone)]
pub struct GearTrainParams {
    pub k1: f64,
    pub k2: f64,
    pub rho2: f64,
    /// ρ2 / G_d: wheel speed per MG2 speed (magnitude).
    pub wheel_per_mg2: f64,
    pub mass: Matrix2<f64>,
    pub mass_inv: Matrix2<f64>,
    pub wheel_radius_m: f64,
    pub drag_nm_per_radps: f64,
    /// ½ ρ Cd A.
    pub aero_n_per_mps2: f64,
    pub grade_force_n: f64,
    pub rolling_force_n: f64,
    /// Vehicle body and wheels, about the wheel axis: m r² + I_wheels.
    pub vehicle_inertia_kgm2: f64,
    /// Efficiency of one gear stage (see [`GearTrainParams::mesh_friction_nm`]).
    pub mesh_efficiency: f64,
}

impl GearTrainParams {
    pub fn from_vehicle(v: &Vehicle) -> GearTrainParams {
        let s = &v.spec;
        let r = &v.ratios;
        let b = &s.body;
        let [[m00, m01], [m10, m11]] = v.mass_matrix_kgm2();
        let mass = Matrix2::new(m00, m01, m10, m11);
        // a validated vehicle has positive inertias, so M is positive definite
        let mass_inv = mass.try_inverse().unwrap_or_else(Matrix2::identity);
        GearTrainParams {
            k1: r.k1,
            k2: r.k2,
            rho2: r.rho2,
            wheel_per_mg2: r.rho2 / r.final_drive,
            mass,
            mass_inv,
            wheel_radius_m: b.wheel_radius_m,
            drag_nm_per_radps: s.gears.driveline_drag_nm_per_radps,
            aero_n_per_mps2: 0.5 * b.air_density_kg_per_m3 * b.drag_coef * b.frontal_area_m2,
            grade_force_n: b.mass_kg * b.gravity_mps2 * b.road_grade_rad.sin(),
            rolling_force_n: b.mass_kg * b.gravity_mps2 * b.road_grade_rad.cos() * b.rolling_resistance_coef,
            vehicle_inertia_kgm2: b.mass_kg * b.wheel_radius_m * b.wheel_radius_m + b.wheel_inertia_kgm2,
            mesh_efficiency: s.gears.mesh_efficiency_frac,
        }
    }

    /// Mesh friction as a Coulomb torque at the wheels (>= 0): each gear
    /// stage loses `1 - η` of the torque it carries: the counter gear and
    /// the final drive (two stages) the powertrain's whole torque on the
    /// ring (`k2 T_g + T_m`), the reduction set MG2's (`T_m`), the
    /// power-split set MG1's reaction, the engine's share included
    /// (`k2 T_g`), each referred to the wheels. Like all friction it opposes
    /// the motion and sticks at standstill.
    pub fn mesh_friction_nm(&self, mg1_torque_nm: f64, mg2_torque_nm: f64) -> f64 {
        let loss = 1.0 - self.mesh_efficiency;
        let ring = (self.k2 * mg1_torque_nm + mg2_torque_nm).abs();
        let planetaries = mg2_torque_nm.abs() + (self.k2 * mg1_torque_nm).abs();
        ((1.0 - self.mesh_efficiency * self.mesh_efficiency) * ring + loss * planetaries) / self.wheel_per_mg2
    }

    /// Kinetic energy of the whole system (vehicle and every rotating part).
    pub fn kinetic_energy_j(&self, q: Vector2<f64>) -> f64 {
        0.5 * q.dot(&(self.mass * q))
    }
}

/// The mechanical state: engine and MG2 speed, and whether the clutch holds
/// carrier 1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GearTrainState {
    pub engine_speed_radps: f64,
    pub mg2_speed_radps: f64,
    /// What the clutch was last told (engage or release).
    pub clutch_engaged: bool,
    /// The torque on carrier 1 the clutch can hold now: infinite or zero for
    /// an ideal clutch, its actuator's for a friction clutch.
    pub clutch_capacity_nm: f64,
}

impl GearTrainState {
    /// An ideal clutch's capacity: it holds anything, or nothing.
    pub fn ideal_capacity_nm(engaged: bool) -> f64 {
        if engaged { f64::INFINITY } else { 0.0 }
    }

    pub fn q(&self) -> Vector2<f64> {
        Vector2::new(self.engine_speed_radps, self.mg2_speed_radps)
    }
}

/// Torques applied over one step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct GearTrainInputs {
    pub engine_torque_nm: f64,
    pub mg1_torque_nm: f64,
    pub mg2_torque_nm: f64,
    /// Friction brake torque at the wheels (positive).
    pub brake_torque_nm: f64,
}

/// Energy booked over one step, each at the mid-step speed (J). Signs: work
/// done *on* the train is positive; losses are positive numbers.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepEnergy {
    pub engine_work_j: f64,
    pub mg1_work_j: f64,
    pub mg2_work_j: f64,
    pub aero_loss_j: f64,
    pub rolling_loss_j: f64,
    pub brake_loss_j: f64,
    /// Work against gravity (negative downhill).
    pub grade_work_j: f64,
    pub drag_loss_j: f64,
    /// Friction in the gear meshes.
    pub mesh_loss_j: f64,
    /// Energy the clutch or the engine's one-way resistance absorbed.
    pub clutch_loss_j: f64,
    /// Work the driveline did at the wheel hubs: the vehicle's kinetic energy
    /// change plus the road and brake losses (positive driving, negative
    /// when the driveline takes energy back).
    pub wheel_work_j: f64,
}

/// Result of one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GearTrainStep {
    pub state: GearTrainState,
    pub energy: StepEnergy,
    /// Mid-step speeds, for integrating angles.
    pub mid_engine_speed_radps: f64,
    pub mid_mg2_speed_radps: f64,
    /// Friction brake torque actually applied at the wheels (positive).
    pub brake_torque_nm: f64,
    /// The clutch's torque on carrier 1 over the step (positive opposes the
    /// engine's forward turning); what the engine's one-way resistance
    /// holds beyond the capacity is not the clutch's.
    pub clutch_torque_nm: f64,
}

impl GearTrainParams {
    /// One step of `dt_s` with the torques held.
    pub fn step(&self, s: &GearTrainState, u: &GearTrainInputs, dt_s: f64) -> GearTrainStep {
        let q = s.q();
        let wheel_speed = -self.wheel_per_mg2 * s.mg2_speed_radps;
        let v = wheel_speed * self.wheel_radius_m;
        // smooth resisting torques at the wheels (explicit in v_k)
        let aero_t = self.aero_n_per_mps2 * v * v.abs() * self.wheel_radius_m;
        let grade_t = self.grade_force_n * self.wheel_radius_m;
        let drag_t = self.drag_nm_per_radps * (-self.rho2 * s.mg2_speed_radps); // at the ring
        let q_e = u.engine_torque_nm + self.k1 * u.mg1_torque_nm;
        let q_m =
            self.k2 * u.mg1_torque_nm + u.mg2_torque_nm + self.wheel_per_mg2 * (aero_t + grade_t) + self.rho2 * drag_t;
        let forces = Vector2::new(q_e, q_m);
        // Coulomb friction at the wheels: rolling resistance and brakes
        let roll_cap = self.rolling_force_n * self.wheel_radius_m;
        let brake_cap = u.brake_torque_nm.max(0.0);
        let mesh_cap = self.mesh_friction_nm(u.mg1_torque_nm, u.mg2_torque_nm);
        let fric_cap = roll_cap + brake_cap + mesh_cap;

        let cap = s.clutch_capacity_nm;
        let (q_new, fric) = if cap == f64::INFINITY {
            self.solve(q, forces, wheel_speed, fric_cap, true, dt_s)
        } else if cap > 0.0 {
            self.slip_or_hold(q, forces, (wheel_speed, fric_cap), cap, dt_s)
        } else {
            let (q_new, fric) = self.solve(q, forces, wheel_speed, fric_cap, false, dt_s);
            if q_new[0] < 0.0 {
                // the engine does not turn backwards: hold it at rest
                self.solve(q, forces, wheel_speed, fric_cap, true, dt_s)
            } else {
                (q_new, fric)
            }
        };
        // the constraint force on the engine coordinate, from the first row of M Δq/dt = Q + λ e0 + f e1
        let dq = q_new - q;
        let lambda = (self.mass.row(0).transpose().dot(&dq)) / dt_s - q_e;
        let mid = (q + q_new) * 0.5;
        let mid_e = mid[0];
        let mid_m = mid[1];
        let mid_g = self.k1 * mid_e + self.k2 * mid_m;
        let mid_wheel = -self.wheel_per_mg2 * mid_m;
        let mid_ring = -self.rho2 * mid_m;
        let wheel_new = -self.wheel_per_mg2 * q_new[1];
        // split the friction between rolling resistance, brakes and meshes by capacity
        let (roll_t, brake_t, mesh_t) = if fric_cap > 0.0 {
            let k = fric / fric_cap;
            (k * roll_cap, k * brake_cap, k * mesh_cap)
        } else {
            (0.0, 0.0, 0.0)
        };
        let energy = StepEnergy {
            engine_work_j: u.engine_torque_nm * mid_e * dt_s,
            mg1_work_j: u.mg1_torque_nm * mid_g * dt_s,
            mg2_work_j: u.mg2_torque_nm * mid_m * dt_s,
            aero_loss_j: aero_t * mid_wheel * dt_s,
            rolling_loss_j: roll_t * mid_wheel * dt_s,
            brake_loss_j: brake_t * mid_wheel * dt_s,
            mesh_loss_j: mesh_t * mid_wheel * dt_s,
            grade_work_j: grade_t * mid_wheel * dt_s,
            drag_loss_j: drag_t * mid_ring * dt_s,
            clutch_loss_j: -lambda * mid_e * dt_s,
            wheel_work_j: 0.5 * self.vehicle_inertia_kgm2 * (wheel_new * wheel_new - wheel_speed * wheel_speed)
                + (aero_t + grade_t + fric - mesh_t) * mid_wheel * dt_s,
        };
        GearTrainStep {
            state: GearTrainState {
                engine_speed_radps: q_new[0],
                mg2_speed_radps: q_new[1],
                clutch_engaged: s.clutch_engaged,
                clutch_capacity_nm: cap,
            },
            energy,
            clutch_torque_nm: (-lambda).clamp(-cap, cap),
            mid_engine_speed_radps: mid_e,
            mid_mg2_speed_radps: mid_m,
            brake_torque_nm: brake_t,
        }
    }

    /// A friction clutch of capacity `cap` on carrier 1: turning forward it
    /// slips against `cap`; at rest (or reaching rest within the step) it
    /// holds when holding takes no more than `cap` against forward turning
    /// (any force pushing the engine backwards the engine's one-way
    /// resistance holds), else it slips forward against `cap`.
    fn slip_or_hold(
        &self,
        q: Vector2<f64>,
        forces: Vector2<f64>,
        (wheel_speed, fric_cap): (f64, f64),
        cap: f64,
        dt_s: f64,
    ) -> (Vector2<f64>, f64) {
        let slipping = forces - Vector2::new(cap, 0.0);
        if q[0] > 0.0 {
            let (q_new, fric) = self.solve(q, slipping, wheel_speed, fric_cap, false, dt_s);
            if q_new[0] > 0.0 {
                return (q_new, fric);
            }
        }
        let (held, fric) = self.solve(q, forces, wheel_speed, fric_cap, true, dt_s);
        let lambda = self.mass.row(0).transpose().dot(&(held - q)) / dt_s - forces[0];
        if lambda >= -cap {
            return (held, fric);
        }
        let (q_new, fric) = self.solve(q, slipping, wheel_speed, fric_cap, false, dt_s);
        if q_new[0] >= 0.0 { (q_new, fric) } else { (held, fric) }
    }

    /// Integrates with the wheel friction resolved (slipping at capacity, or
    /// sticking at standstill). Returns the new speeds and the friction torque
    /// at the wheels (positive opposes forward motion).
    fn solve(
        &self,
        q: Vector2<f64>,
        forces: Vector2<f64>,
        wheel_speed: f64,
        fric_cap: f64,
        engine_locked: bool,
        dt_s: f64,
    ) -> (Vector2<f64>, f64) {
        let wpm = self.wheel_per_mg2;
        // response of q' to the forces, and to a unit resisting torque at the wheels
        let (free, unit) = if engine_locked {
            // λ on the engine coordinate holds ω_e' = 0; the second row of
            // M Δq = dt Q then gives ω_m' (momentum of the rest conserved)
            let m_mm = self.mass[(1, 1)];
            let m_me = self.mass[(1, 0)];
            (Vector2::new(0.0, q[1] + (dt_s * forces[1] + m_me * q[0]) / m_mm), Vector2::new(0.0, dt_s * wpm / m_mm))
        } else {
            (q + dt_s * (self.mass_inv * forces), dt_s * (self.mass_inv * Vector2::new(0.0, wpm)))
        };
        // wheel speed is -wpm * ω_m
        let wheel_free = -wpm * free[1];
        let wheel_per_fric = -wpm * unit[1]; // < 0: resisting torque slows the wheels
        let moving = wheel_speed.abs() > 1e-9;
        let stick = |free: Vector2<f64>| {
            // exactly as much friction as holds the wheels at rest
            let f = -wheel_free / wheel_per_fric;
            let mut q_new = free + unit * f;
            q_new[1] = 0.0;
            (q_new, f)
        };
        if moving {
            let f = fric_cap * wheel_speed.signum();
            let wheel_new = wheel_free + wheel_per_fric * f;
            if wheel_new.signum() == wheel_speed.signum() {
                return (free + unit * f, f);
            }
            // it reaches rest within the step: from there as from standstill
            // (held if the friction can hold it, else through zero against
            // the friction it has: never more than its capacity, which the
            // energy books could not account for)
        }
        let needed = -wheel_free / wheel_per_fric;
        if needed.abs() <= fric_cap {
            stick(free)
        } else {
            let f = fric_cap * needed.signum();
            (free + unit * f, f)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::path::Path;

    fn params() -> (GearTrainParams, Vehicle) {
        let v = Vehicle::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../vehicles/seed-2013.toml")).unwrap();
        (GearTrainParams::from_vehicle(&v), v)
    }

    /// Without road, brakes or drag: lossless gears.
    fn lossless(mut p: GearTrainParams) -> GearTrainParams {
        p.aero_n_per_mps2 = 0.0;
        p.rolling_force_n = 0.0;
        p.grade_force_n = 0.0;
        p.drag_nm_per_radps = 0.0;
        p.mesh_efficiency = 1.0;
        p
    }

    #[test]
    fn mass_matrix_first_row_is_eq17() {
        let (p, v) = params();
        let s = &v.spec;
        let r = &v.ratios;
        let jg = s.mg1.rotor_inertia_kgm2 + s.gears.ps_sun_inertia_kgm2;
        let je = s.engine.inertia_kgm2 + s.gears.carrier_inertia_kgm2;
        let k1 = (1.0 + r.rho1) / r.rho1;
        assert!((p.mass[(0, 0)] - (je + jg * k1 * k1)).abs() < 1e-12);
        assert!((p.mass[(0, 1)] - jg * k1 * r.rho2 / r.rho1).abs() < 1e-12);
        assert_eq!(p.mass[(0, 1)], p.mass[(1, 0)]);
    }

    proptest! {
        /// Lossless gears: power in equals the rate of change of kinetic energy.
        #[test]
        fn power_in_equals_kinetic_energy_change(
            we in 0.0f64..500.0, wm in -900.0f64..0.0,
            te in -50.0f64..200.0, tg in -100.0f64..100.0, tm in -140.0f64..140.0,
            clutch in proptest::bool::ANY,
        ) {
            let p = lossless(params().0);
            let s = GearTrainState { engine_speed_radps: if clutch { 0.0 } else { we }, mg2_speed_radps: wm, clutch_engaged: clutch, clutch_capacity_nm: GearTrainState::ideal_capacity_nm(clutch) };
            let u = GearTrainInputs { engine_torque_nm: te, mg1_torque_nm: tg, mg2_torque_nm: tm, brake_torque_nm: 0.0 };
            let out = p.step(&s, &u, 0.001);
            let e = out.energy;
            let ke0 = p.kinetic_energy_j(s.q());
            let ke1 = p.kinetic_energy_j(out.state.q());
            let power_in = e.engine_work_j + e.mg1_work_j + e.mg2_work_j - e.clutch_loss_j
                - (e.aero_loss_j + e.rolling_loss_j + e.brake_loss_j + e.grade_work_j + e.drag_loss_j + e.mesh_loss_j);
            prop_assert!((ke1 - ke0 - power_in).abs() < 1e-9 * (1.0 + ke0.abs()), "dKE {} vs work {}", ke1 - ke0, power_in);
            // engaging dissipates; the one-way stop from a small forward speed
            // may book a sliver of work of the order of the step's own
            // (the engine reaches rest part-way through the step)
            let step_scale = (te + p.k1 * tg).abs() * s.engine_speed_radps.abs() * 0.001;
            prop_assert!(e.clutch_loss_j >= -step_scale - 1e-9, "{} vs {}", e.clutch_loss_j, step_scale);
        }

        /// A friction clutch of any capacity: the energy still balances with
        /// its slip booked as loss (never negative), it carries no more than
        /// its capacity, and the engine never turns backwards.
        #[test]
        fn a_slipping_clutch_books_its_loss_within_its_capacity(
            we in 0.0f64..300.0, wm in -900.0f64..0.0, cap in 1.0f64..800.0,
            te in -50.0f64..200.0, tg in -100.0f64..100.0, tm in -140.0f64..140.0,
        ) {
            let p = lossless(params().0);
            let s = GearTrainState { engine_speed_radps: we, mg2_speed_radps: wm, clutch_engaged: true, clutch_capacity_nm: cap };
            let u = GearTrainInputs { engine_torque_nm: te, mg1_torque_nm: tg, mg2_torque_nm: tm, brake_torque_nm: 0.0 };
            let out = p.step(&s, &u, 0.001);
            let e = out.energy;
            let dke = p.kinetic_energy_j(out.state.q()) - p.kinetic_energy_j(s.q());
            let power_in = e.engine_work_j + e.mg1_work_j + e.mg2_work_j - e.clutch_loss_j;
            prop_assert!((dke - power_in).abs() < 1e-9 * (1.0 + dke.abs()), "dKE {dke} vs work {power_in}");
            prop_assert!(out.state.engine_speed_radps >= 0.0);
            prop_assert!(out.clutch_torque_nm.abs() <= cap * (1.0 + 1e-9));
            let step_scale = (te + p.k1 * tg).abs() * we * 0.001;
            prop_assert!(e.clutch_loss_j >= -step_scale - 1e-9, "{} vs {}", e.clutch_loss_j, step_scale);
            if out.state.engine_speed_radps > 0.0 {
                // slipping: at its capacity, the loss its torque times the slip
                prop_assert!((out.clutch_torque_nm - cap).abs() < 1e-6 * cap, "{} vs {cap}", out.clutch_torque_nm);
                prop_assert!((e.clutch_loss_j - cap * out.mid_engine_speed_radps * 0.001).abs() < 1e-9 * (1.0 + e.clutch_loss_j));
            }
        }

        /// Clutch engaged: the engine stays at rest, MG1, MG2 and the ring turn in their ratios.
        #[test]
        fn clutch_engaged_ties_mg1_mg2_ring(wm in -900.0f64..0.0, tg in -100.0f64..100.0, tm in -140.0f64..140.0, te in -50.0f64..200.0) {
            let (p, v) = params();
            let r = v.ratios;
            let mut s = GearTrainState { engine_speed_radps: 0.0, mg2_speed_radps: wm, clutch_engaged: true, clutch_capacity_nm: GearTrainState::ideal_capacity_nm(true) };
            for _ in 0..50 {
                let u = GearTrainInputs { engine_torque_nm: te, mg1_torque_nm: tg, mg2_torque_nm: tm, brake_torque_nm: 0.0 };
                s = p.step(&s, &u, 0.001).state;
                prop_assert_eq!(s.engine_speed_radps, 0.0);
                let mg1 = r.mg1_speed_radps(s.engine_speed_radps, s.mg2_speed_radps);
                let ring = -r.rho2 * s.mg2_speed_radps;
                // Eq. 6: ring = -rho1 * mg1
                prop_assert!((ring + r.rho1 * mg1).abs() < 1e-9 * (1.0 + ring.abs()));
            }
        }
    }

    #[test]
    fn engaging_conserves_momentum_of_the_rest_of_the_train() {
        let p = lossless(params().0);
        let s = GearTrainState {
            engine_speed_radps: 100.0,
            mg2_speed_radps: -300.0,
            clutch_engaged: true,
            clutch_capacity_nm: GearTrainState::ideal_capacity_nm(true),
        };
        let out = p.step(&s, &GearTrainInputs::default(), 0.001);
        assert_eq!(out.state.engine_speed_radps, 0.0);
        let p_before = p.mass[(1, 0)] * 100.0 + p.mass[(1, 1)] * -300.0;
        let p_after = p.mass[(1, 1)] * out.state.mg2_speed_radps;
        assert!((p_before - p_after).abs() < 1e-9, "{p_before} vs {p_after}");
        // and the energy it costs is booked as clutch loss
        let dke = p.kinetic_energy_j(s.q()) - p.kinetic_energy_j(out.state.q());
        assert!(dke > 0.0);
        assert!((out.energy.clutch_loss_j - dke).abs() < 1e-9);
    }

    #[test]
    fn brakes_stop_the_vehicle_and_hold_it() {
        let (p, _) = params();
        let mut s = GearTrainState {
            engine_speed_radps: 0.0,
            mg2_speed_radps: -50.0,
            clutch_engaged: true,
            clutch_capacity_nm: GearTrainState::ideal_capacity_nm(true),
        };
        let u = GearTrainInputs { brake_torque_nm: 3000.0, ..Default::default() };
        for _ in 0..2000 {
            s = p.step(&s, &u, 0.001).state;
            assert!(s.mg2_speed_radps <= 0.0, "no reversing: {}", s.mg2_speed_radps);
        }
        assert_eq!(s.mg2_speed_radps, 0.0);
        // a small drive torque does not move a braked vehicle
        let u = GearTrainInputs { brake_torque_nm: 3000.0, mg2_torque_nm: -50.0, ..Default::default() };
        assert_eq!(p.step(&s, &u, 0.001).state.mg2_speed_radps, 0.0);
    }

    #[test]
    fn mesh_friction_takes_its_share_of_the_power_through_the_meshes() {
        // MG2 alone driving at speed: three stages (reduction set, counter
        // gear, final drive) lose about 1 - η³ of its power (η = 0.985: 4.4 %)
        let (p, v) = params();
        assert_eq!(v.spec.gears.mesh_efficiency_frac, 0.985);
        let mut only_mesh = lossless(p.clone());
        only_mesh.mesh_efficiency = p.mesh_efficiency;
        let s = GearTrainState {
            engine_speed_radps: 0.0,
            mg2_speed_radps: -400.0,
            clutch_engaged: true,
            clutch_capacity_nm: GearTrainState::ideal_capacity_nm(true),
        };
        let u = GearTrainInputs { mg2_torque_nm: -100.0, ..Default::default() };
        let out = only_mesh.step(&s, &u, 0.001);
        let share = out.energy.mesh_loss_j / out.energy.mg2_work_j;
        let eta = 0.985f64;
        assert!((share - ((1.0 - eta * eta) + (1.0 - eta))).abs() < 1e-3, "{share}");
        assert!((share - (1.0 - eta.powi(3))).abs() < 1e-3, "{share}");
        assert!(out.energy.mesh_loss_j > 0.0);
        // regenerating the same: the loss is still a loss (positive)
        let u = GearTrainInputs { mg2_torque_nm: 100.0, ..Default::default() };
        let out = only_mesh.step(&s, &u, 0.001);
        assert!(out.energy.mesh_loss_j > 0.0 && out.energy.mg2_work_j < 0.0);
        // no torque, no mesh loss
        let out = only_mesh.step(&s, &GearTrainInputs::default(), 0.001);
        assert_eq!(out.energy.mesh_loss_j, 0.0);
    }

    #[test]
    fn engine_does_not_turn_backwards() {
        let (p, _) = params();
        let s = GearTrainState {
            engine_speed_radps: 0.0,
            mg2_speed_radps: -200.0,
            clutch_engaged: false,
            clutch_capacity_nm: GearTrainState::ideal_capacity_nm(false),
        };
        // MG1 pulls the carrier backwards
        let u = GearTrainInputs { mg1_torque_nm: -50.0, ..Default::default() };
        let out = p.step(&s, &u, 0.001);
        assert_eq!(out.state.engine_speed_radps, 0.0);
        assert!(out.energy.clutch_loss_j.abs() < 1e-9, "holding at rest does no work");
    }

    #[test]
    fn hybrid_steady_state_matches_lever_ratios() {
        // engine torque reacted by MG1 at -Te/k1 gives wheel torque Te * G_d / (1 + rho1)
        let (p, v) = params();
        let p = lossless(p);
        let r = v.ratios;
        let te = 100.0;
        let s = GearTrainState {
            engine_speed_radps: 200.0,
            mg2_speed_radps: -300.0,
            clutch_engaged: false,
            clutch_capacity_nm: GearTrainState::ideal_capacity_nm(false),
        };
        let u = GearTrainInputs { engine_torque_nm: te, mg1_torque_nm: -te / r.k1, ..Default::default() };
        let out = p.step(&s, &u, 0.001);
        let wheel_accel = -(p.wheel_per_mg2) * (out.state.mg2_speed_radps - s.mg2_speed_radps) / 0.001;
        // vehicle + reflected inertias: compare force on the road with the lever
        let wheel_torque = te * r.wheel_per_engine_torque();
        assert!(wheel_accel > 0.0);
        let j_wheel = p.mass[(1, 1)] / (p.wheel_per_mg2 * p.wheel_per_mg2);
        // engine speed held (ω̇_e small) so nearly all goes to the wheels
        assert!(
            (j_wheel * wheel_accel - wheel_torque).abs() / wheel_torque < 0.02,
            "{} vs {}",
            j_wheel * wheel_accel,
            wheel_torque
        );
    }
}
