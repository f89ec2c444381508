//! The energy books of a run of the vehicle: every source, sink and store
//! of its components, each booked by the plant where the physics happens,
//! over every tick, and summarised by the recorder. It lives with the
//! vehicle, below both.
//!
//! Sources: fuel (chemical, at the fuel's lower heating value) and the
//! battery's chemistry (`OCV * I`). Sinks: each component's losses, the work
//! against the road, and the change of the stored kinetic and magnetic
//! energy. The mechanical side closes to rounding by construction of the
//! integrator (see the plant's `gear_train`); what remains in `closure_error_j` is the
//! electrical-to-mechanical coupling error of the motor model (air-gap power
//! at the tick's start speed against the gear train's mid-step speed, and the
//! numerical dissipation of backward Euler) plus any booking mistake, which is
//! what the audit is there to catch.

/// Energies in J, accumulated over the run.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EnergyAudit {
    pub fuel_chemical_j: f64,
    /// Net chemical energy taken from the battery (negative: net charging).
    pub battery_chemical_j: f64,
    pub engine_work_j: f64,
    /// Of it, the work while fuelled (not a sink: for the mean efficiency).
    pub engine_fuelled_work_j: f64,
    /// Shaft energy throughput, the integral of |T ω| (not a sink: for the
    /// machines' mean efficiency).
    pub mg1_shaft_abs_j: f64,
    pub mg2_shaft_abs_j: f64,
    pub mg1_shaft_work_j: f64,
    pub mg1_dc_energy_j: f64,
    pub mg1_copper_loss_j: f64,
    pub mg1_iron_loss_j: f64,
    pub mg1_inverter_loss_j: f64,
    /// Losses of the machine's loss map (iron, inverter, stray).
    pub mg1_map_loss_j: f64,
    pub mg2_shaft_work_j: f64,
    pub mg2_dc_energy_j: f64,
    pub mg2_copper_loss_j: f64,
    pub mg2_iron_loss_j: f64,
    pub mg2_inverter_loss_j: f64,
    pub mg2_map_loss_j: f64,
    /// Ohmic loss in the battery's internal resistance.
    pub battery_loss_j: f64,
    /// Charge that went into side reactions instead of being stored.
    pub battery_coulombic_loss_j: f64,
    /// Fuel burnt by the start enrichment (part of `fuel_chemical_j`).
    pub engine_start_fuel_j: f64,
    /// Friction in the gear meshes.
    pub gear_mesh_loss_j: f64,
    pub boost_loss_j: f64,
    pub aux_j: f64,
    pub aero_loss_j: f64,
    pub rolling_loss_j: f64,
    pub friction_brake_j: f64,
    pub grade_work_j: f64,
    pub driveline_loss_j: f64,
    pub clutch_loss_j: f64,
    /// Work the powertrain delivered at the wheels while driving.
    pub wheel_work_positive_j: f64,
    /// Work taken back at the wheels while braking (a negative number).
    pub wheel_work_negative_j: f64,
    pub kinetic_energy_start_j: f64,
    pub kinetic_energy_end_j: f64,
    pub magnetic_energy_start_j: f64,
    pub magnetic_energy_end_j: f64,
}

impl EnergyAudit {
    /// Fuel energy not delivered at the crankshaft, but for the start fuel.
    pub fn engine_loss_j(&self) -> f64 {
        self.fuel_chemical_j - self.engine_work_j - self.engine_start_fuel_j
    }

    pub fn mg1_loss_j(&self) -> f64 {
        self.mg1_copper_loss_j + self.mg1_iron_loss_j + self.mg1_inverter_loss_j + self.mg1_map_loss_j
    }

    pub fn mg2_loss_j(&self) -> f64 {
        self.mg2_copper_loss_j + self.mg2_iron_loss_j + self.mg2_inverter_loss_j + self.mg2_map_loss_j
    }

    pub fn kinetic_energy_change_j(&self) -> f64 {
        self.kinetic_energy_end_j - self.kinetic_energy_start_j
    }

    pub fn magnetic_energy_change_j(&self) -> f64 {
        self.magnetic_energy_end_j - self.magnetic_energy_start_j
    }

    pub fn sources_j(&self) -> f64 {
        self.fuel_chemical_j + self.battery_chemical_j
    }

    pub fn sinks_j(&self) -> f64 {
        self.engine_loss_j()
            + self.engine_start_fuel_j
            + self.mg1_loss_j()
            + self.mg2_loss_j()
            + self.battery_loss_j
            + self.battery_coulombic_loss_j
            + self.boost_loss_j
            + self.aux_j
            + self.aero_loss_j
            + self.rolling_loss_j
            + self.friction_brake_j
            + self.grade_work_j
            + self.driveline_loss_j
            + self.gear_mesh_loss_j
            + self.clutch_loss_j
            + self.kinetic_energy_change_j()
            + self.magnetic_energy_change_j()
    }

    /// Sources minus sinks: zero for a perfect model and perfect books.
    pub fn closure_error_j(&self) -> f64 {
        self.sources_j() - self.sinks_j()
    }

    /// The closure error relative to the fuel energy (to the battery's
    /// throughput when no fuel was burnt).
    pub fn closure_error_frac(&self) -> f64 {
        let scale = if self.fuel_chemical_j > 0.0 {
            self.fuel_chemical_j
        } else {
            (self.mg1_dc_energy_j.abs() + self.mg2_dc_energy_j.abs()).max(1.0)
        };
        self.closure_error_j().abs() / scale
    }
}
