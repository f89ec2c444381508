//! The DBC of a [`Layout`]: the nodes of the network's roster, every
//! message with its sender, every signal with its factor, offset, range,
//! unit and receivers, the enums' value tables, a cycle time of 1 ms, and
//! for CAN FD the Vector attributes that say so (`VFrameFormat`,
//! `BusType`), as CANalyzer, cantools and asammdf read them.

use std::fmt::Write;

use bus::UnitId;

use crate::layout::{Bus, Layout, Message};
use crate::signals::Scaling;

/// A node of the DBC: a unit of the network, and what runs it (its comment).
#[derive(Debug, Clone)]
pub struct Node {
    pub unit: UnitId,
    pub comment: String,
}

/// `x` with no more decimals than `factor` needs (so `111.07`, not `111.07000000000001`).
fn number(x: f64, factor: f64) -> String {
    let decimals = if factor >= 1.0 { 0 } else { (-factor.log10()).ceil() as usize + 1 };
    let s = format!("{x:.decimals$}");
    let s = if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.').to_string() } else { s };
    if s == "-0" { "0".to_string() } else { s }
}

fn quoted(s: &str) -> String {
    s.replace('"', "'")
}

/// The resolution a signal gets, in words (`0.002 m/s from -20 to 111.07`), for the DBC's comments and `launch dbc`.
pub fn resolution_text(s: &Scaling, unit: &str) -> String {
    let unit = if unit == "1" { String::new() } else { format!(" {unit}") };
    format!(
        "{}{unit} from {} to {}{unit} ({} bits)",
        number(s.factor, s.factor),
        number(s.min(), s.factor),
        number(s.max(), s.factor),
        s.bits
    )
}

/// The DBC text. `nodes` are the network's units (every unit of a network: its sender and receivers); `title`
/// goes in the file's comment.
pub fn dbc(layout: &Layout, nodes: &[Node], title: &str) -> String {
    let mut o = String::new();
    let names: Vec<&str> = nodes.iter().map(|n| n.unit.name()).collect();
    o.push_str("VERSION \"\"\n\n\nNS_ :\n");
    for ns in ["NS_DESC_", "CM_", "BA_DEF_", "BA_", "VAL_", "BA_DEF_DEF_", "VAL_TABLE_", "SIG_VALTYPE_"] {
        let _ = writeln!(o, "\t{ns}");
    }
    let _ = writeln!(o, "\nBS_:\n\nBU_: {}\n", names.join(" "));
    for m in &layout.messages {
        message(&mut o, m, &names);
    }
    let _ = writeln!(o, "CM_ \"{}\";", quoted(title));
    for n in nodes {
        let _ = writeln!(o, "CM_ BU_ {} \"{}\";", n.unit.name(), quoted(&n.comment));
    }
    for m in &layout.messages {
        let fields = bus::FRAMES[m.frame].1;
        let _ = writeln!(
            o,
            "CM_ BO_ {} \"{}: part {} of the {} frame, every 1 ms\";",
            m.id,
            m.name,
            m.name.rsplit('_').next().unwrap_or("1"),
            bus::FRAMES[m.frame].0
        );
        for s in &m.signals {
            let what = if s.field == 0 {
                format!("the frame's tick modulo {}: a rolling counter", s.scaling.raw_max() + 1)
            } else {
                format!(
                    "{}.{}, resolution {}",
                    bus::FRAMES[m.frame].0,
                    fields[s.field].name,
                    resolution_text(&s.scaling, s.unit)
                )
            };
            let _ = writeln!(o, "CM_ SG_ {} {} \"{}\";", m.id, s.name, quoted(&what));
        }
    }
    o.push_str("BA_DEF_ BO_ \"GenMsgCycleTime\" INT 0 65535;\n");
    o.push_str("BA_DEF_ BO_ \"GenMsgSendType\" ENUM \"Cyclic\",\"NotUsed\";\n");
    if layout.bus == Bus::Fd {
        o.push_str("BA_DEF_ BO_ \"VFrameFormat\" ENUM \"StandardCAN\",\"ExtendedCAN\",\"reserved\",\"J1939PG\",\"reserved\",\"reserved\",\"reserved\",\"reserved\",\"reserved\",\"reserved\",\"reserved\",\"reserved\",\"reserved\",\"reserved\",\"StandardCAN_FD\",\"ExtendedCAN_FD\";\n");
    }
    o.push_str("BA_DEF_ \"BusType\" STRING ;\n");
    o.push_str("BA_DEF_DEF_ \"GenMsgCycleTime\" 1;\nBA_DEF_DEF_ \"GenMsgSendType\" \"Cyclic\";\n");
    if layout.bus == Bus::Fd {
        o.push_str("BA_DEF_DEF_ \"VFrameFormat\" \"StandardCAN_FD\";\n");
    }
    o.push_str("BA_DEF_DEF_ \"BusType\" \"CAN\";\n");
    let _ = writeln!(o, "BA_ \"BusType\" \"{}\";", if layout.bus == Bus::Fd { "CAN FD" } else { "CAN" });
    for m in &layout.messages {
        let _ = writeln!(o, "BA_ \"GenMsgCycleTime\" BO_ {} 1;", m.id);
        if layout.bus == Bus::Fd {
            let _ = writeln!(o, "BA_ \"VFrameFormat\" BO_ {} 14;", m.id);
        }
    }
    for m in &layout.messages {
        for s in &m.signals {
            if let Some(table) = bus::value_table(s.name) {
                let values: Vec<String> = table.iter().map(|(v, n)| format!("{v} \"{n}\"")).collect();
                let _ = writeln!(o, "VAL_ {} {} {} ;", m.id, s.name, values.join(" "));
            }
        }
    }
    o
}

fn message(o: &mut String, m: &Message, names: &[&str]) {
    let sender = m.sender().name();
    let receivers: Vec<&str> = names.iter().copied().filter(|n| *n != sender).collect();
    let receivers = if receivers.is_empty() { "Vector__XXX".to_string() } else { receivers.join(",") };
    let _ = writeln!(o, "BO_ {} {}: {} {}", m.id, m.name, m.len, sender);
    for s in &m.signals {
        let unit = if s.unit == "1" { "" } else { s.unit };
        let f = s.scaling.factor;
        let _ = writeln!(
            o,
            " SG_ {} : {}|{}@1+ ({},{}) [{}|{}] \"{}\" {}",
            s.name,
            s.start_bit,
            s.scaling.bits,
            number(f, f),
            number(s.scaling.offset, f),
            number(s.scaling.min(), f),
            number(s.scaling.max(), f),
            unit,
            receivers
        );
    }
    o.push('\n');
}

/// The bus's load at 1 kHz: bits a millisecond of every message (a standard-identifier data frame's 47 bits of
/// overhead and its payload, no stuffing), for `launch dbc`'s report.
pub fn bits_per_ms(layout: &Layout) -> u64 {
    layout.messages.iter().map(|m| 47 + 8 * m.len as u64).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_have_the_decimals_their_resolution_needs() {
        assert_eq!(number(-20.0 + 65_535.0 * 0.002, 0.002), "111.07");
        assert_eq!(number(0.00002, 0.00002), "0.00002");
        assert_eq!(number(65_535.0, 1.0), "65535");
        assert_eq!(number(-0.0, 0.5), "0");
    }

    #[test]
    fn the_dbc_names_every_message_signal_sender_and_value_table() {
        let l = Layout::new(Bus::Classic);
        let nodes: Vec<Node> = UnitId::ALL.iter().map(|&unit| Node { unit, comment: "ours".into() }).collect();
        let d = dbc(&l, &nodes, "test");
        assert!(d.contains("BU_: plant driver hvc_ecu engine_ecu mg1_ecu mg2_ecu\n"));
        assert!(d.contains("BO_ 256 Sensors_1: 8 plant\n"));
        assert!(d.contains(" SG_ tick : 0|16@1+ (1,0) [0|65535] \"\" driver,hvc_ecu,engine_ecu,mg1_ecu,mg2_ecu\n"));
        assert!(d.contains(" SG_ vehicle_speed_mps : 16|16@1+ (0.002,-20) [-20|111.07] \"m/s\" "), "{d}");
        assert!(d.contains(" vehicle_mode_enum 0 \"ev\" 1 \"hybrid\" ;"), "{d}");
        assert_eq!(d.lines().filter(|l| l.starts_with("BO_ ")).count(), l.messages.len());
        assert!(!d.contains("VFrameFormat"));
        let fd = dbc(&Layout::new(Bus::Fd), &nodes, "test");
        assert!(fd.contains("BA_ \"BusType\" \"CAN FD\";") && fd.contains("BA_ \"VFrameFormat\" BO_ 256 14;"));
    }
}
