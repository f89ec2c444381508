//! Seed and key (GET_SEED, UNLOCK) for the calibration and DAQ resources.
//!
//! A slave given a [`Secret`] starts every session with both resources
//! locked: every calibration command (DOWNLOAD, SHORT_DOWNLOAD) and every
//! DAQ command gets ERR_ACCESS_LOCKED until the master has asked a seed for
//! the resource and answered with its key, HMAC-SHA256(secret, seed). A seed
//! is 32 fresh random bytes and good for one UNLOCK; a wrong key ends the
//! session (the spec's "the slave goes to disconnected state"), so every
//! guess costs a new CONNECT and a new seed. Uploads stay open: reading a
//! measurement neither drives nor calibrates anything.

use ring::hmac;
use ring::rand::{SecureRandom, SystemRandom};

use super::{Reply, cmd, err};

/// Resource bits (CONNECT's RESOURCE byte, GET_STATUS's protection status,
/// GET_SEED's resource).
pub mod resource {
    pub const CAL_PAG: u8 = 0x01;
    pub const DAQ: u8 = 0x04;
    /// Everything a secret locks.
    pub const PROTECTED: u8 = CAL_PAG | DAQ;
}

/// Bytes of a seed, and of its key (an HMAC-SHA256).
pub const SEED_LEN: usize = 32;
pub const KEY_LEN: usize = 32;
/// The shortest secret accepted (128 bits).
pub const MIN_SECRET_LEN: usize = 16;

/// The secret slave and master share; a seed's key is HMAC-SHA256 of the
/// seed under it.
#[derive(Clone)]
pub struct Secret(hmac::Key);

impl std::fmt::Debug for Secret {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Secret(..)")
    }
}

impl Secret {
    /// A secret of these bytes: at least [`MIN_SECRET_LEN`] of them.
    pub fn new(bytes: &[u8]) -> Result<Secret, String> {
        if bytes.len() < MIN_SECRET_LEN {
            return Err(format!(
                "{} bytes: a seed-and-key secret needs at least {MIN_SECRET_LEN} (e.g. `head -c 32 /dev/urandom`)",
                bytes.len()
            ));
        }
        Ok(Secret(hmac::Key::new(hmac::HMAC_SHA256, bytes)))
    }

    /// The key to a seed (what a master computes).
    pub fn key(&self, seed: &[u8]) -> Vec<u8> {
        hmac::sign(&self.0, seed).as_ref().to_vec()
    }

    /// Whether `key` is the seed's (in constant time).
    fn opens(&self, seed: &[u8], key: &[u8]) -> bool {
        hmac::verify(&self.0, seed, key).is_ok()
    }
}

/// The resource a command needs unlocked (0: none).
pub fn guarding(code: u8) -> u8 {
    match code {
        cmd::DOWNLOAD | cmd::SHORT_DOWNLOAD => resource::CAL_PAG,
        // the DAQ commands' range, ALLOC_ODT_ENTRY (0xD3) to CLEAR_DAQ_LIST (0xE3)
        0xD3..=0xE3 => resource::DAQ,
        _ => 0,
    }
}

/// One session's locks.
#[derive(Debug, Clone)]
pub struct Locks {
    secret: Option<Secret>,
    /// The resources locked now.
    pub locked: u8,
    /// The seed last given, and for which resource: good for one UNLOCK.
    seed: Option<(u8, [u8; SEED_LEN])>,
    rng: SystemRandom,
}

/// What UNLOCK came to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unlocked {
    /// The resource is open.
    Yes,
    /// The key was wrong: the session must end.
    WrongKey,
}

impl Locks {
    /// Everything open without a secret, everything protected locked with one.
    pub fn new(secret: Option<Secret>) -> Locks {
        let locked = if secret.is_some() { resource::PROTECTED } else { 0 };
        Locks { secret, locked, seed: None, rng: SystemRandom::new() }
    }

    /// A new session's locks: as [`Locks::new`] with the same secret.
    pub fn relocked(&self) -> Locks {
        Locks::new(self.secret.clone())
    }

    /// GET_SEED `mode resource`: the seed's length and the seed (length 0:
    /// the resource is not locked).
    pub fn get_seed(&mut self, mode: u8, res: u8, out: &mut Vec<u8>) -> Reply {
        match mode {
            0 => {
                if res.count_ones() != 1 || res & resource::PROTECTED == 0 {
                    return Err(err::OUT_OF_RANGE);
                }
                if self.locked & res == 0 {
                    out.push(0);
                    return Ok(());
                }
                let mut seed = [0u8; SEED_LEN];
                self.rng.fill(&mut seed).map_err(|_| err::CMD_BUSY)?;
                self.seed = Some((res, seed));
                out.push(SEED_LEN as u8);
                out.extend_from_slice(&seed);
                Ok(())
            }
            // the remaining part: the first held all of it
            1 if self.seed.is_some() => {
                out.push(0);
                Ok(())
            }
            1 => Err(err::SEQUENCE),
            _ => Err(err::OUT_OF_RANGE),
        }
    }

    /// UNLOCK `length key...`: the protection status after it.
    pub fn unlock(&mut self, p: &[u8], out: &mut Vec<u8>) -> Result<Unlocked, u8> {
        let Some((res, seed)) = self.seed.take() else {
            return Err(err::SEQUENCE);
        };
        let Some(secret) = &self.secret else {
            return Err(err::SEQUENCE);
        };
        let len = p[1] as usize;
        let key = p.get(2..2 + len).unwrap_or(&[]);
        if len != KEY_LEN || key.len() != KEY_LEN || !secret.opens(&seed, key) {
            return Ok(Unlocked::WrongKey);
        }
        self.locked &= !res;
        out.push(self.locked);
        Ok(Unlocked::Yes)
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::{Mem, run};
    use super::super::{ERR, RES, Slave};
    use super::*;

    fn locked_slave() -> (Slave, Mem, Secret) {
        let secret = Secret::new(b"sixteen or more bytes of secret").unwrap();
        let mut s = Slave::new(0x9000, 3, |e| 0x9100 + e as u32).with_secret(Some(secret.clone()));
        let mut m = Mem { cal: [0; 8] };
        assert_eq!(run(&mut s, &mut m, &[cmd::CONNECT, 0])[..2], [RES, 0x05]);
        (s, m, secret)
    }

    fn unlock(s: &mut Slave, m: &mut Mem, secret: &Secret, res: u8) -> Vec<u8> {
        let r = run(s, m, &[cmd::GET_SEED, 0, res]);
        assert_eq!(r[..2], [RES, SEED_LEN as u8]);
        let mut p = vec![cmd::UNLOCK, KEY_LEN as u8];
        p.extend(secret.key(&r[2..]));
        run(s, m, &p)
    }

    #[test]
    fn a_locked_slave_refuses_calibration_and_daq_until_each_is_unlocked() {
        let (mut s, mut m, secret) = locked_slave();
        assert_eq!(run(&mut s, &mut m, &[cmd::GET_STATUS])[2], resource::PROTECTED);
        let dl = [cmd::SHORT_DOWNLOAD, 8, 0, 0, 0x00, 0x20, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8];
        for p in [&dl[..], &[cmd::DOWNLOAD, 1, 0], &[cmd::FREE_DAQ], &[cmd::ALLOC_DAQ, 0, 1, 0], &[cmd::GET_DAQ_CLOCK]]
        {
            assert_eq!(run(&mut s, &mut m, p), [ERR, err::ACCESS_LOCKED], "{:#x}", p[0]);
        }
        assert_eq!(m.cal, [0; 8], "nothing written");
        assert_eq!(
            run(&mut s, &mut m, &[cmd::SHORT_UPLOAD, 2, 0, 0, 0x00, 0x10, 0, 0]),
            [RES, 0, 1],
            "reads stay open"
        );
        assert_eq!(unlock(&mut s, &mut m, &secret, resource::CAL_PAG), [RES, resource::DAQ]);
        assert_eq!(run(&mut s, &mut m, &dl), [RES]);
        assert_eq!(run(&mut s, &mut m, &[cmd::FREE_DAQ]), [ERR, err::ACCESS_LOCKED], "DAQ is still locked");
        assert_eq!(unlock(&mut s, &mut m, &secret, resource::DAQ), [RES, 0]);
        assert_eq!(run(&mut s, &mut m, &[cmd::FREE_DAQ]), [RES]);
        assert_eq!(run(&mut s, &mut m, &[cmd::GET_SEED, 0, resource::DAQ]), [RES, 0], "open: no seed");
        // a new session is locked again
        run(&mut s, &mut m, &[cmd::DISCONNECT]);
        run(&mut s, &mut m, &[cmd::CONNECT, 0]);
        assert_eq!(run(&mut s, &mut m, &[cmd::GET_STATUS])[2], resource::PROTECTED);
    }

    #[test]
    fn a_wrong_or_replayed_key_ends_the_session_and_opens_nothing() {
        let (mut s, mut m, secret) = locked_slave();
        assert_eq!(run(&mut s, &mut m, &[cmd::UNLOCK, 32]), [ERR, err::SEQUENCE], "no seed asked");
        let seed = run(&mut s, &mut m, &[cmd::GET_SEED, 0, resource::DAQ])[2..].to_vec();
        let other = Secret::new(b"another secret of sixteen bytes").unwrap();
        let mut p = vec![cmd::UNLOCK, 32];
        p.extend(other.key(&seed));
        assert_eq!(run(&mut s, &mut m, &p), [ERR, err::ACCESS_LOCKED]);
        assert!(!s.connected(), "a wrong key disconnects");
        // the right key to the old seed, in a new session: the seed is gone
        run(&mut s, &mut m, &[cmd::CONNECT, 0]);
        let mut p = vec![cmd::UNLOCK, 32];
        p.extend(secret.key(&seed));
        assert_eq!(run(&mut s, &mut m, &p), [ERR, err::SEQUENCE]);
        let seed2 = run(&mut s, &mut m, &[cmd::GET_SEED, 0, resource::DAQ])[2..].to_vec();
        assert_ne!(seed, seed2, "every seed is new");
        assert_eq!(run(&mut s, &mut m, &p), [ERR, err::ACCESS_LOCKED], "a replayed key");
        run(&mut s, &mut m, &[cmd::CONNECT, 0]);
        assert_eq!(run(&mut s, &mut m, &[cmd::GET_SEED, 0, 0x03]), [ERR, err::OUT_OF_RANGE], "one resource at a time");
        assert_eq!(run(&mut s, &mut m, &[cmd::GET_SEED, 0, 0x10]), [ERR, err::OUT_OF_RANGE], "no PGM here");
        run(&mut s, &mut m, &[cmd::GET_SEED, 0, resource::CAL_PAG]);
        assert_eq!(run(&mut s, &mut m, &[cmd::UNLOCK, 2, 1, 2]), [ERR, err::ACCESS_LOCKED], "a short key");
        assert!(Secret::new(b"short").is_err());
    }

    #[test]
    fn without_a_secret_everything_is_open() {
        let (mut s, mut m) = (Slave::new(0, 0, |_| 0), Mem { cal: [0; 8] });
        run(&mut s, &mut m, &[cmd::CONNECT, 0]);
        assert_eq!(run(&mut s, &mut m, &[cmd::GET_STATUS])[2], 0);
        assert_eq!(run(&mut s, &mut m, &[cmd::GET_SEED, 0, resource::CAL_PAG]), [RES, 0]);
        assert_eq!(run(&mut s, &mut m, &[cmd::FREE_DAQ]), [RES]);
    }
}
