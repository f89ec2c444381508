//! The dynamic DAQ half of the slave: the lists a master allocates (in
//! the order FREE_DAQ, ALLOC_DAQ, ALLOC_ODT, ALLOC_ODT_ENTRY, each count
//! checked against the fixed limits first), their entries and modes, and
//! the sampling of the running lists into DTO packets.

use super::{
    EVENTS, MAX_DAQ, MAX_DTO, MAX_ENTRIES, MAX_ENTRIES_PER_ODT, MAX_ENTRY_SIZE, MAX_ODTS, Memory, Reply, Slave,
    TIMESTAMP_SIZE, cmd, err, u16_at, u32_at,
};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Entry {
    ext: u8,
    addr: u32,
    size: u8,
    /// Where the entry's bytes are in the memory's image, if there.
    src: Option<u32>,
}

#[derive(Debug, Clone, Default, PartialEq)]
pub(super) struct DaqList {
    /// Each ODT's entries (unset ones have size 0).
    odts: Vec<Vec<Entry>>,
    mode: u8,
    event: u16,
    prescaler: u8,
    selected: bool,
    running: bool,
    first_pid: u8,
    configured: bool,
}

const MODE_TIMESTAMP: u8 = 0x10;

/// Where the dynamic configuration is in its order: FREE_DAQ, ALLOC_DAQ,
/// ALLOC_ODT, ALLOC_ODT_ENTRY.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Phase {
    Free,
    Lists,
    Odts,
    Entries,
}

impl Slave {
    /// Whether a DAQ list is running.
    pub fn daq_running(&self) -> bool {
        self.lists.iter().any(|l| l.running)
    }

    pub(super) fn daq_command(&mut self, code: u8, p: &[u8], mem: &dyn Memory, out: &mut Vec<u8>) -> Reply {
        // what is sampled may change: compiled again at the next sample
        self.plan = None;
        match code {
            cmd::FREE_DAQ => {
                if self.daq_running() {
                    return Err(err::DAQ_ACTIVE);
                }
                (self.lists, self.phase, self.odts, self.entries, self.ptr) = (Vec::new(), Phase::Free, 0, 0, None);
                Ok(())
            }
            cmd::ALLOC_DAQ => self.alloc_daq(u16_at(p, 2) as usize),
            cmd::ALLOC_ODT => self.alloc_odt(u16_at(p, 2) as usize, p[4] as usize),
            cmd::ALLOC_ODT_ENTRY => self.alloc_entries(u16_at(p, 2) as usize, p[4] as usize, p[5] as usize),
            cmd::SET_DAQ_PTR => self.set_ptr(u16_at(p, 2) as usize, p[4] as usize, p[5] as usize),
            cmd::WRITE_DAQ => self.write_daq((p[1], p[2]), (p[3], u32_at(p, 4)), mem),
            cmd::CLEAR_DAQ_LIST => {
                let l = self.lists.get_mut(u16_at(p, 2) as usize).ok_or(err::OUT_OF_RANGE)?;
                if l.running {
                    return Err(err::DAQ_ACTIVE);
                }
                l.odts.iter_mut().flatten().for_each(|e| e.size = 0);
                Ok(())
            }
            cmd::SET_DAQ_LIST_MODE => self.set_mode(p[1], u16_at(p, 2) as usize, u16_at(p, 4), p[6]),
            cmd::START_STOP_DAQ_LIST => {
                let first_pid = self.start_stop(p[1], u16_at(p, 2) as usize)?;
                out.push(first_pid);
                Ok(())
            }
            cmd::START_STOP_SYNCH => self.synch(p[1]),
            cmd::GET_DAQ_CLOCK => {
                out.extend_from_slice(&[0, 0, 0]);
                out.extend_from_slice(&(self.tick as u32).to_le_bytes());
                Ok(())
            }
            cmd::GET_DAQ_PROCESSOR_INFO => {
                // dynamic, prescaler, timestamps; no resume, bit stim, PID_OFF
                out.push(0x13);
                out.extend_from_slice(&(MAX_DAQ as u16).to_le_bytes());
                out.extend_from_slice(&(EVENTS.len() as u16).to_le_bytes());
                out.extend_from_slice(&[0, 0]); // MIN_DAQ, key byte: absolute ODT numbers
                Ok(())
            }
            cmd::GET_DAQ_RESOLUTION_INFO => {
                // 4-byte timestamps of 1 ms (unit code 6), one tick each
                out.extend_from_slice(&[1, MAX_ENTRY_SIZE, 1, MAX_ENTRY_SIZE, 0x60 | TIMESTAMP_SIZE as u8]);
                out.extend_from_slice(&1u16.to_le_bytes());
                Ok(())
            }
            cmd::GET_DAQ_EVENT_INFO => {
                let e = u16_at(p, 2) as usize;
                let ev = EVENTS.get(e).ok_or(err::OUT_OF_RANGE)?;
                self.mta = (0, (self.event_name_addr)(e));
                // DAQ; any number of lists; name; cycle in 1 ms units; priority
                out.extend_from_slice(&[0x04, 0xFF, ev.name.len() as u8, ev.cycle_ticks as u8, 6, 0]);
                Ok(())
            }
            _ => Err(err::CMD_UNKNOWN),
        }
    }

    fn alloc_daq(&mut self, n: usize) -> Reply {
        if self.daq_running() {
            return Err(err::DAQ_ACTIVE);
        }
        if self.phase != Phase::Free {
            return Err(err::SEQUENCE);
        }
        if n > MAX_DAQ {
            return Err(err::MEMORY_OVERFLOW);
        }
        self.lists = vec![DaqList { prescaler: 1, ..DaqList::default() }; n];
        self.phase = Phase::Lists;
        Ok(())
    }

    fn alloc_odt(&mut self, daq: usize, n: usize) -> Reply {
        if !matches!(self.phase, Phase::Lists | Phase::Odts) {
            return Err(err::SEQUENCE);
        }
        if self.odts + n > MAX_ODTS {
            return Err(err::MEMORY_OVERFLOW);
        }
        let l = self.lists.get_mut(daq).ok_or(err::OUT_OF_RANGE)?;
        if !l.odts.is_empty() {
            return Err(err::SEQUENCE);
        }
        l.odts = vec![Vec::new(); n];
        self.odts += n;
        self.phase = Phase::Odts;
        // absolute ODT numbers, list by list
        let mut pid = 0;
        for l in &mut self.lists {
            l.first_pid = pid as u8;
            pid += l.odts.len();
        }
        Ok(())
    }

    fn alloc_entries(&mut self, daq: usize, odt: usize, n: usize) -> Reply {
        if !matches!(self.phase, Phase::Odts | Phase::Entries) {
            return Err(err::SEQUENCE);
        }
        if n > MAX_ENTRIES_PER_ODT || self.entries + n > MAX_ENTRIES {
            return Err(err::MEMORY_OVERFLOW);
        }
        let o = self.lists.get_mut(daq).and_then(|l| l.odts.get_mut(odt)).ok_or(err::OUT_OF_RANGE)?;
        if !o.is_empty() {
            return Err(err::SEQUENCE);
        }
        *o = vec![Entry { ext: 0, addr: 0, size: 0, src: None }; n];
        self.entries += n;
        self.phase = Phase::Entries;
        Ok(())
    }

    fn set_ptr(&mut self, daq: usize, odt: usize, entry: usize) -> Reply {
        let l = self.lists.get(daq).ok_or(err::OUT_OF_RANGE)?;
        if l.running {
            return Err(err::DAQ_ACTIVE);
        }
        l.odts.get(odt).and_then(|o| o.get(entry)).ok_or(err::OUT_OF_RANGE)?;
        self.ptr = Some((daq, odt, entry));
        Ok(())
    }

    fn write_daq(&mut self, (bit_offset, size): (u8, u8), (ext, addr): (u8, u32), mem: &dyn Memory) -> Reply {
        let (d, o, e) = self.ptr.ok_or(err::DAQ_CONFIG)?;
        if bit_offset != 0xFF || size == 0 || size > MAX_ENTRY_SIZE {
            return Err(err::OUT_OF_RANGE);
        }
        let l = self.lists.get_mut(d).ok_or(err::OUT_OF_RANGE)?;
        let odt = l.odts.get_mut(o).ok_or(err::OUT_OF_RANGE)?;
        let old = *odt.get(e).ok_or(err::OUT_OF_RANGE)?;
        // the ODT's packet: PID, the first ODT's timestamp, the entries
        let others: usize = odt.iter().map(|x| x.size as usize).sum::<usize>() - old.size as usize;
        if 1 + TIMESTAMP_SIZE + others + size as usize > MAX_DTO {
            return Err(err::DAQ_CONFIG);
        }
        let src = mem.locate(ext, addr, size as usize).and_then(|s| u32::try_from(s).ok());
        odt[e] = Entry { ext, addr, size, src };
        self.ptr = Some((d, o, e + 1));
        Ok(())
    }

    fn set_mode(&mut self, mode: u8, daq: usize, event: u16, prescaler: u8) -> Reply {
        let l = self.lists.get_mut(daq).ok_or(err::OUT_OF_RANGE)?;
        if l.running {
            return Err(err::DAQ_ACTIVE);
        }
        // only DAQ (no STIM), with or without timestamps; no alternating, no PID_OFF
        if mode & !MODE_TIMESTAMP != 0 {
            return Err(err::MODE_NOT_VALID);
        }
        if event as usize >= EVENTS.len() || prescaler == 0 {
            return Err(err::OUT_OF_RANGE);
        }
        (l.mode, l.event, l.prescaler, l.configured) = (mode, event, prescaler, true);
        Ok(())
    }

    fn start_stop(&mut self, mode: u8, daq: usize) -> Result<u8, u8> {
        let l = self.lists.get_mut(daq).ok_or(err::OUT_OF_RANGE)?;
        match mode {
            0 => l.running = false,
            1 | 2 if !l.configured || l.odts.is_empty() => return Err(err::DAQ_CONFIG),
            1 => l.running = true,
            2 => l.selected = true,
            _ => return Err(err::MODE_NOT_VALID),
        }
        Ok(l.first_pid)
    }

    fn synch(&mut self, mode: u8) -> Reply {
        match mode {
            0 => self.lists.iter_mut().for_each(|l| (l.running, l.selected) = (false, false)),
            1 => self.lists.iter_mut().filter(|l| l.selected).for_each(|l| (l.running, l.selected) = (true, false)),
            2 => self.lists.iter_mut().filter(|l| l.selected).for_each(|l| (l.running, l.selected) = (false, false)),
            _ => return Err(err::MODE_NOT_VALID),
        }
        Ok(())
    }

    /// Samples every running DAQ list of the events due at `tick` into DTO
    /// packets, each handed to `emit` (see [`Plan::sample`]). The running
    /// lists are compiled once after any DAQ command.
    pub fn sample(&mut self, tick: u64, mem: &dyn Memory, buf: &mut Vec<u8>, emit: &mut dyn FnMut(&[u8])) {
        self.tick = tick;
        self.plan.get_or_insert_with(|| Plan::of(&self.lists)).sample(tick, mem, buf, emit);
    }
}

/// The running DAQ lists, compiled into copies from the image (an entry
/// that starts where the previous one ended extends its copy).
#[derive(Debug, Clone)]
pub(super) struct Plan {
    lists: Vec<PlanList>,
}

#[derive(Debug, Clone)]
struct PlanList {
    cycle_ticks: u64,
    odts: Vec<PlanOdt>,
}

#[derive(Debug, Clone)]
struct PlanOdt {
    pid: u8,
    timestamp: bool,
    copies: Vec<Part>,
}

/// Bytes of a DTO, in order: a run of the image, or an entry read.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Part {
    Image { at: usize, len: usize },
    Read(Entry),
}

impl Plan {
    /// Samples the lists of the events due at `tick` into DTO packets (PID,
    /// the first ODT's timestamp, the entries' bytes), each handed to
    /// `emit`. An entry that cannot be read is sent as zeros.
    fn sample(&self, tick: u64, mem: &dyn Memory, buf: &mut Vec<u8>, emit: &mut dyn FnMut(&[u8])) {
        let image = mem.image();
        for l in &self.lists {
            if l.cycle_ticks > 1 && !tick.is_multiple_of(l.cycle_ticks) {
                continue;
            }
            for odt in &l.odts {
                buf.clear();
                buf.push(odt.pid);
                if odt.timestamp {
                    buf.extend_from_slice(&(tick as u32).to_le_bytes());
                }
                for &c in &odt.copies {
                    match c {
                        Part::Image { at, len } => match image.get(at..at + len) {
                            Some(b) => buf.extend_from_slice(b),
                            None => buf.resize(buf.len() + len, 0),
                        },
                        Part::Read(e) => {
                            let at = buf.len();
                            buf.resize(at + e.size as usize, 0);
                            if mem.read(e.ext, e.addr, &mut buf[at..]).is_err() {
                                buf[at..].fill(0);
                            }
                        }
                    }
                }
                emit(buf);
            }
        }
    }

    fn of(lists: &[DaqList]) -> Plan {
        let lists = lists
            .iter()
            .filter(|l| l.running)
            .map(|l| PlanList {
                cycle_ticks: EVENTS[l.event as usize].cycle_ticks * l.prescaler as u64,
                odts: l
                    .odts
                    .iter()
                    .enumerate()
                    .map(|(i, odt)| PlanOdt {
                        pid: l.first_pid.wrapping_add(i as u8),
                        timestamp: i == 0 && l.mode & MODE_TIMESTAMP != 0,
                        copies: copies(odt),
                    })
                    .collect(),
            })
            .collect();
        Plan { lists }
    }
}

/// An ODT's entries as copies: an entry in the image that starts where the
/// previous one ended extends its copy.
fn copies(odt: &[Entry]) -> Vec<Part> {
    let mut out: Vec<Part> = Vec::new();
    for e in odt.iter().filter(|e| e.size > 0) {
        let len = e.size as usize;
        match (e.src, out.last_mut()) {
            (Some(src), Some(Part::Image { at, len: run })) if *at + *run == src as usize => *run += len,
            (Some(src), _) => out.push(Part::Image { at: src as usize, len }),
            (None, _) => out.push(Part::Read(*e)),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn neighbouring_entries_of_the_image_are_one_copy() {
        let e = |src: Option<u32>, size: u8| Entry { ext: 0, addr: 7, size, src };
        let odt =
            [e(Some(0), 8), e(Some(8), 4), e(None, 2), e(Some(12), 4), e(Some(20), 1), e(Some(0), 0), e(Some(21), 2)];
        let image = |at, len| Part::Image { at, len };
        assert_eq!(
            copies(&odt),
            [image(0, 12), Part::Read(e(None, 2)), image(12, 4), image(20, 3)],
            "not across a read, an unset entry skipped"
        );
    }
}
