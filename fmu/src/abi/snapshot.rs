//! The FMU state (fmi2GetFMUstate / fmi2SetFMUstate) and its serialized form.
//!
//! Layout (little endian): magic "RSFMUST\0", format version (u32), model identifier and GUID
//! (u32 length + UTF-8 bytes each), interface (u8), state (u32), time, start time (f64), stop
//! time (u8 flag + f64), tolerance (f64), proposed step (u8 flag + f64), terminated (u8), last
//! successful time (f64), warning active (u8), number of values (u32), values (f64 each). A blob
//! with another magic, version, model or GUID, a truncated one, or one with trailing bytes is refused.
#![forbid(unsafe_code)]

use super::state::{Interface, State};

pub const MAGIC: &[u8; 8] = b"RSFMUST\0";
pub const VERSION: u32 = 1;

#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    pub model_identifier: String,
    pub guid: String,
    pub interface: Interface,
    pub state: State,
    pub time: f64,
    pub start_time: f64,
    pub stop_time: Option<f64>,
    pub tolerance: f64,
    pub h_next: Option<f64>,
    pub terminated: bool,
    pub last_successful_time: f64,
    pub warning_active: bool,
    pub values: Vec<f64>,
}

fn put_str(out: &mut Vec<u8>, s: &str) {
    out.extend_from_slice(&(s.len() as u32).to_le_bytes());
    out.extend_from_slice(s.as_bytes());
}

fn put_opt(out: &mut Vec<u8>, x: Option<f64>) {
    out.push(x.is_some() as u8);
    out.extend_from_slice(&x.unwrap_or(0.0).to_le_bytes());
}

struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        let end = self
            .at
            .checked_add(n)
            .filter(|&e| e <= self.bytes.len())
            .ok_or_else(|| {
                format!(
                    "the serialized FMU state is truncated ({} bytes, more expected at offset {})",
                    self.bytes.len(),
                    self.at
                )
            })?;
        let s = &self.bytes[self.at..end];
        self.at = end;
        Ok(s)
    }
    fn u8(&mut self) -> Result<u8, String> {
        Ok(self.take(1)?[0])
    }
    fn bool(&mut self) -> Result<bool, String> {
        match self.u8()? {
            0 => Ok(false),
            1 => Ok(true),
            b => Err(format!(
                "the serialized FMU state is corrupt (flag byte {b} at offset {})",
                self.at - 1
            )),
        }
    }
    fn u32(&mut self) -> Result<u32, String> {
        Ok(u32::from_le_bytes(
            self.take(4)?.try_into().expect("4 bytes"),
        ))
    }
    fn f64(&mut self) -> Result<f64, String> {
        Ok(f64::from_le_bytes(
            self.take(8)?.try_into().expect("8 bytes"),
        ))
    }
    fn opt(&mut self) -> Result<Option<f64>, String> {
        let present = self.bool()?;
        let x = self.f64()?;
        Ok(present.then_some(x))
    }
    fn string(&mut self) -> Result<String, String> {
        let n = self.u32()? as usize;
        let b = self.take(n)?;
        String::from_utf8(b.to_vec())
            .map_err(|_| "the serialized FMU state is corrupt (a name is not UTF-8)".to_string())
    }
}

impl Snapshot {
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(128 + 8 * self.values.len());
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&VERSION.to_le_bytes());
        put_str(&mut out, &self.model_identifier);
        put_str(&mut out, &self.guid);
        out.push(match self.interface {
            Interface::ModelExchange => 0,
            Interface::CoSimulation => 1,
        });
        out.extend_from_slice(&self.state.bit().to_le_bytes());
        out.extend_from_slice(&self.time.to_le_bytes());
        out.extend_from_slice(&self.start_time.to_le_bytes());
        put_opt(&mut out, self.stop_time);
        out.extend_from_slice(&self.tolerance.to_le_bytes());
        put_opt(&mut out, self.h_next);
        out.push(self.terminated as u8);
        out.extend_from_slice(&self.last_successful_time.to_le_bytes());
        out.push(self.warning_active as u8);
        out.extend_from_slice(&(self.values.len() as u32).to_le_bytes());
        for v in &self.values {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out
    }

    pub fn from_bytes(bytes: &[u8]) -> Result<Snapshot, String> {
        let mut r = Reader { bytes, at: 0 };
        if r.take(MAGIC.len()).ok() != Some(&MAGIC[..]) {
            return Err(
                "the bytes are not a serialized FMU state of this FMU (wrong magic header)".into(),
            );
        }
        let version = r.u32()?;
        if version != VERSION {
            return Err(format!(
                "the serialized FMU state has format version {version}; this FMU reads version {VERSION}"
            ));
        }
        let model_identifier = r.string()?;
        let guid = r.string()?;
        let interface = match r.u8()? {
            0 => Interface::ModelExchange,
            1 => Interface::CoSimulation,
            b => {
                return Err(format!(
                    "the serialized FMU state is corrupt (interface {b})"
                ));
            }
        };
        let bits = r.u32()?;
        let state = State::from_bits(bits)
            .filter(|s| !matches!(s, State::Fatal | State::StepInProgress))
            .ok_or_else(|| format!("the serialized FMU state is corrupt (state {bits:#x})"))?;
        let time = r.f64()?;
        let start_time = r.f64()?;
        let stop_time = r.opt()?;
        let tolerance = r.f64()?;
        let h_next = r.opt()?;
        let terminated = r.bool()?;
        let last_successful_time = r.f64()?;
        let warning_active = r.bool()?;
        let n = r.u32()? as usize;
        if n > bytes.len() / 8 {
            return Err(format!(
                "the serialized FMU state is truncated ({n} values announced, {} bytes)",
                bytes.len()
            ));
        }
        let values = (0..n).map(|_| r.f64()).collect::<Result<Vec<_>, _>>()?;
        if r.at != bytes.len() {
            return Err(format!(
                "the serialized FMU state has {} trailing bytes",
                bytes.len() - r.at
            ));
        }
        if !(time.is_finite() && tolerance > 0.0) || values.iter().any(|v| !v.is_finite()) {
            return Err("the serialized FMU state is corrupt (non-finite time or values)".into());
        }
        Ok(Snapshot {
            model_identifier,
            guid,
            interface,
            state,
            time,
            start_time,
            stop_time,
            tolerance,
            h_next,
            terminated,
            last_successful_time,
            warning_active,
            values,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Snapshot {
        Snapshot {
            model_identifier: "Model".into(),
            guid: "{0}".into(),
            interface: Interface::CoSimulation,
            state: State::StepComplete,
            time: 1.25,
            start_time: 0.0,
            stop_time: Some(10.0),
            tolerance: 1e-6,
            h_next: Some(0.01),
            terminated: false,
            last_successful_time: 1.25,
            warning_active: true,
            values: vec![1.0, -2.5, 3.0e-7],
        }
    }

    #[test]
    fn round_trip() {
        let s = sample();
        assert_eq!(Snapshot::from_bytes(&s.to_bytes()).unwrap(), s);
    }

    #[test]
    fn corrupt_blobs_are_refused() {
        let bytes = sample().to_bytes();
        for cut in [0, 3, 8, 20, bytes.len() - 1] {
            assert!(Snapshot::from_bytes(&bytes[..cut]).is_err(), "cut at {cut}");
        }
        let mut longer = bytes.clone();
        longer.push(0);
        assert!(
            Snapshot::from_bytes(&longer)
                .unwrap_err()
                .contains("trailing")
        );
        let mut foreign = bytes.clone();
        foreign[0] = b'X';
        assert!(
            Snapshot::from_bytes(&foreign)
                .unwrap_err()
                .contains("magic")
        );
        let mut version = bytes;
        version[8] = 9;
        assert!(
            Snapshot::from_bytes(&version)
                .unwrap_err()
                .contains("version")
        );
    }
}
