//! The network's ASAM MCD-2 MC (A2L) file, written with the
//! `a2lfile` crate: a MEASUREMENT for every field of every frame (named
//! `frame.field`, its datatype, the unit from its name, its limits, its
//! address in the plant's XCP memory), a CHARACTERISTIC for every unit
//! parameter (with its allowed range), and the XCP on Ethernet IF_DATA
//! (protocol layer, dynamic DAQ with one event channel per raster, UDP and
//! TCP with the address and port), with the A2ML that describes it.

use std::collections::BTreeSet;

use a2lfile::{
    A2lFile, ByteOrder, ByteOrderEnum, Characteristic, CharacteristicType, CompuMethod, ConversionType, DataType,
    EcuAddress, FncValues, IndexMode, Measurement, ModCommon, Module, PhysUnit, RecordLayout,
};
use bus::FieldType;
use bus::calibration::Characteristic as Param;

use crate::memory::{FRAMES, characteristic_address, measurement_address};
use crate::proto::{EVENTS, MAX_CTO, MAX_DAQ, MAX_DTO, MAX_ENTRY_SIZE};

/// The record layout of every characteristic: one f64.
const RECORD_LAYOUT: &str = "RL_F64";

/// The XCP part of an A2L that a2lfile would not take (a bug here, said plainly).
#[derive(Debug, thiserror::Error)]
#[error("the XCP part of the A2L: {0}")]
pub struct A2lError(String);

/// The A2L of a network: `name` (the network's, and XCP's GET_ID), its
/// characteristics, and the XCP slave's address.
pub fn a2l(name: &str, description: &str, params: &[Param], host: &str, port: u16) -> Result<A2lFile, A2lError> {
    let mut file = a2lfile::new();
    // (a new file comes with an empty module of its own)
    file.project.module = Default::default();
    file.project.name = name.to_string();
    file.project.long_identifier = description.to_string();
    let mut m = Module::new(name.to_string(), format!("the {name} network's frames and unit parameters"));
    let mut common = ModCommon::new("little-endian, the plant's XCP memory".to_string());
    common.byte_order = Some(ByteOrder::new(ByteOrderEnum::MsbLast));
    m.mod_common = Some(common);
    let mut units = BTreeSet::new();
    for (f, (frame, fields, _)) in FRAMES.iter().enumerate() {
        for field in *fields {
            let unit = field.unit();
            units.insert(unit);
            let (datatype, lo, hi) = match field.ty {
                FieldType::F64 => (DataType::Float64Ieee, -1e15, 1e15),
                FieldType::U64 => (DataType::AUint64, 0.0, u64::MAX as f64),
                FieldType::U32 => (DataType::Ulong, 0.0, u32::MAX as f64),
            };
            let mut meas = Measurement::new(
                format!("{frame}.{}", field.name),
                format!("{frame} frame: {} [{unit}]", field.name),
                datatype,
                compu_name(unit),
                0,
                0.0,
                lo,
                hi,
            );
            meas.ecu_address = Some(EcuAddress::new(measurement_address(f, field)));
            meas.phys_unit = Some(PhysUnit::new(unit.to_string()));
            m.measurement.push(meas);
        }
    }
    for (i, p) in params.iter().enumerate() {
        let unit = bus::unit_of(&p.param).unwrap_or("?");
        units.insert(unit);
        let mut c = Characteristic::new(
            p.full_name(),
            format!("{} (allowed {}) [{unit}]", p.doc, p.range()),
            CharacteristicType::Value,
            characteristic_address(i),
            RECORD_LAYOUT.to_string(),
            0.0,
            compu_name(unit),
            p.min,
            p.max,
        );
        c.phys_unit = Some(PhysUnit::new(unit.to_string()));
        m.characteristic.push(c);
    }
    for unit in units {
        m.compu_method.push(CompuMethod::new(
            compu_name(unit),
            format!("identity, in {unit}"),
            ConversionType::Identical,
            "%.6".to_string(),
            unit.to_string(),
        ));
    }
    let mut rl = RecordLayout::new(RECORD_LAYOUT.to_string());
    rl.fnc_values = Some(FncValues::new(1, DataType::Float64Ieee, IndexMode::ColumnDir, a2lfile::AddrType::Direct));
    m.record_layout.push(rl);
    let xcp = a2lfile::load_fragment(&xcp_fragment(host, port), Some(A2ML.to_string()))
        .map_err(|e| A2lError(e.to_string()))?;
    m.a2ml = xcp.a2ml;
    m.if_data = xcp.if_data;
    file.project.module.push(m);
    Ok(file)
}

/// A COMPU_METHOD's name for a unit (`CM_rad_s`).
fn compu_name(unit: &str) -> String {
    let s: String = unit.chars().map(|c| if c.is_ascii_alphanumeric() { c } else { '_' }).collect();
    format!("CM_{s}")
}

/// The A2ML of the XCP IF_DATA this file holds (the subset of ASAM's XCP
/// A2ML that it uses, in the standard's structure).
const A2ML: &str = r#"
struct Protocol_Layer {
  uint; uint; uint; uint; uint; uint; uint; uint;
  uchar;
  uint;
  enum { "BYTE_ORDER_MSB_LAST" = 0, "BYTE_ORDER_MSB_FIRST" = 1 };
  enum { "ADDRESS_GRANULARITY_BYTE" = 1, "ADDRESS_GRANULARITY_WORD" = 2, "ADDRESS_GRANULARITY_DWORD" = 4 };
  taggedstruct {
    ("OPTIONAL_CMD" enum {
      "GET_COMM_MODE_INFO" = 0xFB, "GET_ID" = 0xFA, "SET_MTA" = 0xF6, "UPLOAD" = 0xF5, "SHORT_UPLOAD" = 0xF4,
      "DOWNLOAD" = 0xF0, "SHORT_DOWNLOAD" = 0xED, "CLEAR_DAQ_LIST" = 0xE3, "SET_DAQ_PTR" = 0xE2,
      "WRITE_DAQ" = 0xE1, "SET_DAQ_LIST_MODE" = 0xE0, "START_STOP_DAQ_LIST" = 0xDE, "START_STOP_SYNCH" = 0xDD,
      "GET_DAQ_CLOCK" = 0xDC, "GET_DAQ_PROCESSOR_INFO" = 0xDA, "GET_DAQ_RESOLUTION_INFO" = 0xD9,
      "GET_DAQ_EVENT_INFO" = 0xD7, "FREE_DAQ" = 0xD6, "ALLOC_DAQ" = 0xD5, "ALLOC_ODT" = 0xD4,
      "ALLOC_ODT_ENTRY" = 0xD3
    })*;
  };
};
struct Daq {
  enum { "STATIC" = 0, "DYNAMIC" = 1 };
  uint; uint; uchar;
  enum { "OPTIMISATION_TYPE_DEFAULT" = 0 };
  enum { "ADDRESS_EXTENSION_FREE" = 0, "ADDRESS_EXTENSION_ODT" = 1, "ADDRESS_EXTENSION_DAQ" = 3 };
  enum { "IDENTIFICATION_FIELD_TYPE_ABSOLUTE" = 0 };
  enum { "GRANULARITY_ODT_ENTRY_SIZE_DAQ_BYTE" = 1 };
  uchar;
  enum { "NO_OVERLOAD_INDICATION" = 0 };
  taggedstruct {
    "PRESCALER_SUPPORTED";
    block "TIMESTAMP_SUPPORTED" struct {
      uint;
      enum { "NO_TIME_STAMP" = 0, "SIZE_BYTE" = 1, "SIZE_WORD" = 2, "SIZE_DWORD" = 4 };
      enum { "UNIT_1NS" = 0, "UNIT_10NS" = 1, "UNIT_100NS" = 2, "UNIT_1US" = 3, "UNIT_10US" = 4,
             "UNIT_100US" = 5, "UNIT_1MS" = 6, "UNIT_10MS" = 7, "UNIT_100MS" = 8, "UNIT_1S" = 9 };
      taggedstruct { "TIMESTAMP_FIXED"; };
    };
    (block "EVENT" struct {
      char[101]; char[9]; uint;
      enum { "DAQ" = 1, "STIM" = 2, "DAQ_STIM" = 3 };
      uchar; uchar; uchar; uchar;
    })*;
  };
};
struct Eth_Parameters {
  uint; uint;
  taggedunion { "HOST_NAME" char[256]; "ADDRESS" char[15]; };
};
taggedstruct Common_Parameters {
  block "PROTOCOL_LAYER" struct Protocol_Layer;
  block "DAQ" struct Daq;
};
block "IF_DATA" taggedunion if_data {
  "XCP" struct {
    taggedstruct Common_Parameters;
    taggedstruct {
      block "XCP_ON_UDP_IP" struct { struct Eth_Parameters; taggedstruct Common_Parameters; };
      block "XCP_ON_TCP_IP" struct { struct Eth_Parameters; taggedstruct Common_Parameters; };
    };
  };
};
"#;

/// The module's A2ML block and its XCP IF_DATA, as A2L text.
fn xcp_fragment(host: &str, port: u16) -> String {
    let events: String = EVENTS
        .iter()
        .enumerate()
        .map(|(i, e)| {
            format!(
                "      /begin EVENT \"{}\" \"{}\" {i} DAQ 0xFF {} 6 0 /end EVENT\n",
                e.name, e.short_name, e.cycle_ticks
            )
        })
        .collect();
    let cmds = [
        "GET_COMM_MODE_INFO",
        "GET_ID",
        "SET_MTA",
        "UPLOAD",
        "SHORT_UPLOAD",
        "DOWNLOAD",
        "SHORT_DOWNLOAD",
        "CLEAR_DAQ_LIST",
        "SET_DAQ_PTR",
        "WRITE_DAQ",
        "SET_DAQ_LIST_MODE",
        "START_STOP_DAQ_LIST",
        "START_STOP_SYNCH",
        "GET_DAQ_CLOCK",
        "GET_DAQ_PROCESSOR_INFO",
        "GET_DAQ_RESOLUTION_INFO",
        "GET_DAQ_EVENT_INFO",
        "FREE_DAQ",
        "ALLOC_DAQ",
        "ALLOC_ODT",
        "ALLOC_ODT_ENTRY",
    ];
    let optional: String = cmds.iter().map(|c| format!(" OPTIONAL_CMD {c}")).collect();
    format!(
        r#"/begin A2ML {A2ML} /end A2ML
  /begin IF_DATA XCP
    /begin PROTOCOL_LAYER
      0x0100 2000 2000 2000 2000 2000 2000 2000 {MAX_CTO} {MAX_DTO} BYTE_ORDER_MSB_LAST ADDRESS_GRANULARITY_BYTE
     {optional}
    /end PROTOCOL_LAYER
    /begin DAQ
      DYNAMIC {MAX_DAQ} {n_events} 0 OPTIMISATION_TYPE_DEFAULT ADDRESS_EXTENSION_FREE IDENTIFICATION_FIELD_TYPE_ABSOLUTE GRANULARITY_ODT_ENTRY_SIZE_DAQ_BYTE {MAX_ENTRY_SIZE} NO_OVERLOAD_INDICATION
      PRESCALER_SUPPORTED
      /begin TIMESTAMP_SUPPORTED 1 SIZE_DWORD UNIT_1MS /end TIMESTAMP_SUPPORTED
{events}    /end DAQ
    /begin XCP_ON_UDP_IP 0x0100 {port} ADDRESS "{host}" /end XCP_ON_UDP_IP
    /begin XCP_ON_TCP_IP 0x0100 {port} ADDRESS "{host}" /end XCP_ON_TCP_IP
  /end IF_DATA
"#,
        n_events = EVENTS.len()
    )
}
