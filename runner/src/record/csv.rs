//! CSV in fmpy's result layout, so that a run's CSV reads with `fmpy.util.read_csv` and compares
//! textually with `fmpy.util.write_csv`: a header of quoted names, `"time"` first, then one
//! `"<instance>.<variable>"` per signal; one row per sample, values separated by `,`, lines ended
//! by `\n`. fmpy writes each value with Python's `str(float)`, the shortest text that reads back
//! to the same f64; [`format_f64_like_python`] writes exactly that.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use super::{Observer, RecordError, Signal, check_sample};

/// Rows between two flushes to the file: a crash mid-run loses at most this many rows.
pub const CSV_FLUSH_ROWS: usize = 1000;

/// How the columns after `"time"` are named.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ColumnNames {
    /// `"<instance>.<variable>"`: a system of several instances.
    Qualified,
    /// `"<variable>"`: one FMU, as fmpy's `simulate_fmu` names them.
    Variable,
}

/// Writes a run as CSV (see the module documentation for the layout).
pub struct CsvRecorder {
    path: PathBuf,
    names: ColumnNames,
    out: Option<BufWriter<File>>,
    n_signals: Option<usize>,
    rows_since_flush: usize,
    line: String,
}

impl CsvRecorder {
    /// Creates (or truncates) the file now, so that a path that cannot be written fails before
    /// the run starts. Columns are named `"<instance>.<variable>"`.
    pub fn create(path: &Path) -> Result<Self, RecordError> {
        Self::create_with(path, ColumnNames::Qualified)
    }

    /// Like [`CsvRecorder::create`], with the column naming of choice.
    pub fn create_with(path: &Path, names: ColumnNames) -> Result<Self, RecordError> {
        let file = File::create(path).map_err(|source| RecordError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Ok(CsvRecorder {
            path: path.to_path_buf(),
            names,
            out: Some(BufWriter::with_capacity(1 << 16, file)),
            n_signals: None,
            rows_since_flush: 0,
            line: String::with_capacity(256),
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    fn io(&self, source: std::io::Error) -> RecordError {
        RecordError::Io {
            path: self.path.clone(),
            source,
        }
    }

    fn writer(&mut self) -> Result<&mut BufWriter<File>, RecordError> {
        match self.out.as_mut() {
            Some(out) => Ok(out),
            None => Err(RecordError::Config(format!(
                "{}: the CSV file is already finished",
                self.path.display()
            ))),
        }
    }

    fn flush(&mut self) -> Result<(), RecordError> {
        let result = self.writer()?.flush();
        self.rows_since_flush = 0;
        result.map_err(|e| self.io(e))
    }
}

/// A header field: the name in double quotes, as fmpy writes it; a double quote inside the name
/// is doubled (RFC 4180), which fmpy does not do but which keeps the file parseable.
fn push_quoted(line: &mut String, name: &str) {
    line.push('"');
    for c in name.chars() {
        if c == '"' {
            line.push('"');
        }
        line.push(c);
    }
    line.push('"');
}

/// Appends `v` as Python's `repr(float)` (= `str(float)`) writes it: the shortest digits that
/// read back to the same f64; positional notation for 1e-4 <= |v| < 1e16 with at least one
/// digit after the point (`1.0`, `0.0001`), scientific otherwise with a signed exponent of at
/// least two digits (`1e-05`, `1.5e+20`); `nan`, `inf`, `-inf`.
pub fn format_f64_like_python(v: f64, out: &mut String) {
    if v.is_nan() {
        out.push_str("nan");
        return;
    }
    if v.is_infinite() {
        out.push_str(if v > 0.0 { "inf" } else { "-inf" });
        return;
    }
    if v == 0.0 {
        out.push_str(if v.is_sign_negative() { "-0.0" } else { "0.0" });
        return;
    }
    let digits = Digits::of(v);
    let exponent = digits.exponent;
    // All the significant digits: the first, then the rest.
    let all = digits.as_str();
    let (lead, rest) = all.split_at(1);
    if digits.negative {
        out.push('-');
    }
    if !(-4..16).contains(&exponent) {
        out.push_str(lead);
        if !rest.is_empty() {
            out.push('.');
            out.push_str(rest);
        }
        // e-05, e+16, e-308: a sign and at least two digits (written by hand: core::fmt was
        // half the cost of a value here).
        out.push('e');
        out.push(if exponent < 0 { '-' } else { '+' });
        let e = exponent.unsigned_abs();
        if e >= 100 {
            out.push(char::from(b'0' + (e / 100) as u8));
        }
        out.push(char::from(b'0' + (e / 10 % 10) as u8));
        out.push(char::from(b'0' + (e % 10) as u8));
    } else if exponent >= 0 {
        let int_len = exponent as usize + 1;
        if all.len() <= int_len {
            out.push_str(all);
            out.extend(std::iter::repeat_n('0', int_len - all.len()));
            out.push_str(".0");
        } else {
            out.push_str(&all[..int_len]);
            out.push('.');
            out.push_str(&all[int_len..]);
        }
    } else {
        out.push_str("0.");
        out.extend(std::iter::repeat_n('0', (-exponent - 1) as usize));
        out.push_str(all);
    }
}

/// The shortest round-trip digits of a finite, non-zero f64 as `{:e}` gives them: the sign,
/// the significant digits (no leading or trailing zeros) and the decimal exponent of the first
/// one. Read from ryu's text (`1.0`, `0.0001`, `1.2345e-7`, `1e16`): ryu computes the same
/// shortest, closest digits as Rust's formatter and Python's repr, in far fewer instructions
/// (BENCHMARKS.md, "Figures behind design choices"), and this runs for every value of every CSV
/// row.
struct Digits {
    negative: bool,
    bytes: [u8; 24],
    len: usize,
    exponent: i32,
}

impl Digits {
    fn of(v: f64) -> Digits {
        let mut buffer = ryu::Buffer::new();
        let text = buffer.format_finite(v).as_bytes();
        let (negative, text) = match text.split_first() {
            Some((b'-', rest)) => (true, rest),
            _ => (false, text),
        };
        let (mantissa, exp) = match text.iter().position(|&c| c == b'e') {
            Some(i) => (
                &text[..i],
                std::str::from_utf8(&text[i + 1..])
                    .ok()
                    .and_then(|e| e.parse::<i32>().ok())
                    .unwrap_or(0),
            ),
            None => (text, 0),
        };
        let mut d = Digits {
            negative,
            bytes: [0; 24],
            len: 0,
            exponent: 0,
        };
        // Digits seen, the position of the point among them, zeros before the first significant.
        let (mut seen, mut point, mut leading_zeros) = (0i32, None, 0i32);
        for &c in mantissa {
            if c == b'.' {
                point = Some(seen);
                continue;
            }
            seen += 1;
            if d.len == 0 && c == b'0' {
                leading_zeros += 1;
            } else if d.len < d.bytes.len() {
                d.bytes[d.len] = c;
                d.len += 1;
            }
        }
        while d.len > 1 && d.bytes[d.len - 1] == b'0' {
            d.len -= 1;
        }
        d.exponent = point.unwrap_or(seen) - 1 - leading_zeros + exp;
        d
    }

    fn as_str(&self) -> &str {
        // Only ASCII digits were copied in.
        std::str::from_utf8(&self.bytes[..self.len]).unwrap_or("0")
    }
}

impl Observer for CsvRecorder {
    fn start(&mut self, signals: &[Signal]) -> Result<(), RecordError> {
        if self.n_signals.is_some() {
            return Err(RecordError::Config(format!(
                "{}: start called twice",
                self.path.display()
            )));
        }
        let mut header = String::with_capacity(16 * (signals.len() + 1));
        push_quoted(&mut header, "time");
        for signal in signals {
            header.push(',');
            match self.names {
                ColumnNames::Qualified => push_quoted(&mut header, &signal.qualified_name()),
                ColumnNames::Variable => push_quoted(&mut header, &signal.variable),
            }
        }
        header.push('\n');
        self.writer()?
            .write_all(header.as_bytes())
            .map_err(|e| self.io(e))?;
        self.n_signals = Some(signals.len());
        self.flush()
    }

    fn sample(&mut self, t: f64, values: &[f64]) -> Result<(), RecordError> {
        let Some(n) = self.n_signals else {
            return Err(RecordError::Config(format!(
                "{}: sample before start",
                self.path.display()
            )));
        };
        check_sample(&self.path, n, t, values)?;
        let mut line = std::mem::take(&mut self.line);
        line.clear();
        format_f64_like_python(t, &mut line);
        for &v in values {
            line.push(',');
            format_f64_like_python(v, &mut line);
        }
        line.push('\n');
        let result = self.writer()?.write_all(line.as_bytes());
        self.line = line;
        result.map_err(|e| self.io(e))?;
        self.rows_since_flush += 1;
        if self.rows_since_flush >= CSV_FLUSH_ROWS {
            self.flush()?;
        }
        Ok(())
    }

    fn finish(&mut self) -> Result<(), RecordError> {
        if self.out.is_none() {
            return Ok(());
        }
        let result = self.flush();
        // Dropping the writer closes the file (its buffer is already empty).
        self.out = None;
        result
    }
}

impl Drop for CsvRecorder {
    fn drop(&mut self) {
        let _ = self.finish();
    }
}

#[cfg(test)]
mod tests {
    use std::fmt::Write as _;

    /// A small text buffer on the stack (`{:e}` of an f64 takes at most 24 bytes).
    #[derive(Default)]
    struct StackText {
        bytes: [u8; 32],
        len: usize,
    }

    impl StackText {
        fn as_str(&self) -> &str {
            // Only whole `&str`s are ever copied in, so the bytes are UTF-8.
            std::str::from_utf8(&self.bytes[..self.len]).unwrap_or("")
        }
    }

    impl std::fmt::Write for StackText {
        fn write_str(&mut self, s: &str) -> std::fmt::Result {
            let end = self.len + s.len();
            if end > self.bytes.len() {
                return Err(std::fmt::Error);
            }
            self.bytes[self.len..end].copy_from_slice(s.as_bytes());
            self.len = end;
            Ok(())
        }
    }

    /// The digits as Rust's `{:e}` writes them, the reference for [`Digits::of`].
    fn reference_digits(v: f64) -> (bool, String, i32) {
        let mut sci = StackText::default();
        write!(sci, "{v:e}").unwrap();
        let (mantissa, exponent) = sci.as_str().split_once('e').unwrap();
        let (negative, mantissa) = match mantissa.strip_prefix('-') {
            Some(m) => (true, m),
            None => (false, mantissa),
        };
        (
            negative,
            mantissa.replace('.', ""),
            exponent.parse().unwrap(),
        )
    }

    #[test]
    fn ryu_digits_are_the_shortest_digits_of_the_standard_formatter() {
        // Every binade and a spread of mantissas (a fixed-seed xorshift), and values that sit on
        // the notation boundaries.
        let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
        let mut values = vec![
            1.0,
            0.1,
            1e-4,
            9.999e-5,
            1e16,
            9.999_999_999_999_998e15,
            123.0,
        ];
        values.extend([
            5e-324,
            f64::MIN_POSITIVE,
            f64::MAX,
            0.3,
            2.0 / 3.0,
            1e22,
            1e23,
        ]);
        for _ in 0..200_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let v = f64::from_bits(x);
            if v.is_finite() && v != 0.0 {
                values.push(v);
            }
        }
        let (mut ties, total) = (0, 2 * values.len());
        for v in values {
            for v in [v, -v] {
                let d = Digits::of(v);
                let (negative, digits, exponent) = reference_digits(v);
                // As short as the standard's shortest digits, with the same sign and exponent,
                // and they read back to v.
                assert_eq!(
                    (d.negative, d.as_str().len(), d.exponent),
                    (negative, digits.len(), exponent),
                    "{v:e}"
                );
                let exact: f64 = format!(
                    "{}{}.{}e{}",
                    if negative { "-" } else { "" },
                    &d.as_str()[..1],
                    &d.as_str()[1..],
                    exponent
                )
                .parse()
                .unwrap();
                assert_eq!(exact, v, "{v:e} -> {}", d.as_str());
                // Where the two differ, v lies halfway between two shortest candidates: Python
                // (and ryu) round the tie to even, Rust's formatter does not always.
                if d.as_str() != digits {
                    ties += 1;
                    let (a, b) = (d.as_str().as_bytes(), digits.as_bytes());
                    assert_eq!(a[..a.len() - 1], b[..b.len() - 1], "{v:e}");
                    assert_eq!(
                        a[a.len() - 1] % 2,
                        0,
                        "{v:e}: the tie goes to the even digit"
                    );
                }
            }
        }
        // Ties are rare (about 1 in 3000 of these values), not a systematic difference.
        assert!(ties * 1000 < total, "{ties} ties in {total} values");
        // One of them, as Python writes it: repr(1658206780088562.25) == '1658206780088562.2'.
        let mut out = String::new();
        // Written exactly (the f64 is exactly this tie), not as its shortest text.
        #[allow(clippy::excessive_precision)]
        let tie = 1658206780088562.25;
        format_f64_like_python(tie, &mut out);
        assert_eq!(out, "1658206780088562.2");
    }

    use super::*;

    fn python(v: f64) -> String {
        let mut s = String::new();
        format_f64_like_python(v, &mut s);
        s
    }

    fn signals() -> Vec<Signal> {
        [
            ("plant", "z", Some("m")),
            ("plant", "beta", Some("rad")),
            ("ctrl", "f", None),
        ]
        .iter()
        .map(|(i, v, u)| Signal {
            instance: i.to_string(),
            variable: v.to_string(),
            unit: u.map(str::to_string),
            description: None,
        })
        .collect()
    }

    #[test]
    fn floats_are_written_as_python_writes_them() {
        // Python 3: repr(x) for each x.
        let cases = [
            (0.0, "0.0"),
            (-0.0, "-0.0"),
            (1.0, "1.0"),
            (100.0, "100.0"),
            (-2.5, "-2.5"),
            (0.1, "0.1"),
            (0.0001, "0.0001"),
            (0.00012, "0.00012"),
            (1e-5, "1e-05"),
            (-1.5e-7, "-1.5e-07"),
            (1e15, "1000000000000000.0"),
            (1e16, "1e+16"),
            (1.5e20, "1.5e+20"),
            (1e100, "1e+100"),
            (5e-324, "5e-324"),
            (f64::MAX, "1.7976931348623157e+308"),
            (123456.789, "123456.789"),
            (std::f64::consts::PI, "3.141592653589793"),
            (1.0 / 3.0, "0.3333333333333333"),
            (f64::NAN, "nan"),
            (f64::INFINITY, "inf"),
            (f64::NEG_INFINITY, "-inf"),
        ];
        for (v, expected) in cases {
            assert_eq!(python(v), expected, "{v:e}");
        }
    }

    #[test]
    fn floats_round_trip() {
        let mut x: f64 = 0.7;
        for k in 0..2000 {
            // Spread over many magnitudes and signs.
            x = (x * 1.618_033_988_749_895 + 0.1).fract();
            let v = (x - 0.5) * 10f64.powi((k % 80) - 40);
            assert_eq!(
                python(v).parse::<f64>().unwrap().to_bits(),
                v.to_bits(),
                "{v:e}"
            );
        }
    }

    #[test]
    fn file_has_fmpy_layout_and_reads_back() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.csv");
        let mut rec = CsvRecorder::create(&path).unwrap();
        rec.start(&signals()).unwrap();
        let rows: Vec<(f64, [f64; 3])> = (0..50)
            .map(|k| {
                let t = k as f64 * 0.01;
                (t, [t.sin(), 1e-9 * t.cos(), -3.0e7 * t])
            })
            .collect();
        for (t, v) in &rows {
            rec.sample(*t, v).unwrap();
        }
        rec.finish().unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let mut lines = text.split_terminator('\n');
        assert_eq!(
            lines.next().unwrap(),
            r#""time","plant.z","plant.beta","ctrl.f""#
        );
        let mut n = 0;
        for (line, (t, v)) in lines.zip(&rows) {
            let fields: Vec<f64> = line.split(',').map(|f| f.parse().unwrap()).collect();
            assert_eq!(fields.len(), 4);
            assert_eq!(fields[0].to_bits(), t.to_bits());
            for (a, b) in fields[1..].iter().zip(v) {
                assert_eq!(a.to_bits(), b.to_bits());
            }
            n += 1;
        }
        assert_eq!(n, rows.len());
        assert!(text.ends_with('\n') && !text.contains('\r'));
    }

    #[test]
    fn one_fmu_columns_carry_bare_variable_names() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.csv");
        let mut rec = CsvRecorder::create_with(&path, ColumnNames::Variable).unwrap();
        rec.start(&signals()).unwrap();
        rec.sample(0.5, &[1.0, 2.0, 3.0]).unwrap();
        rec.finish().unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text, "\"time\",\"z\",\"beta\",\"f\"\n0.5,1.0,2.0,3.0\n");
    }

    #[test]
    fn rows_reach_the_disk_before_finish() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("partial.csv");
        let mut rec = CsvRecorder::create(&path).unwrap();
        rec.start(&signals()).unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap().lines().count(), 1);
        let n = 2 * CSV_FLUSH_ROWS + 7;
        for k in 0..n {
            rec.sample(k as f64, &[1.0, 2.0, 3.0]).unwrap();
        }
        // Without finish (as after a crash), every row up to the last periodic flush is there.
        let on_disk = std::fs::read_to_string(&path).unwrap().lines().count() - 1;
        assert!(on_disk >= 2 * CSV_FLUSH_ROWS && on_disk <= n, "{on_disk}");
        rec.finish().unwrap();
        assert_eq!(
            std::fs::read_to_string(&path).unwrap().lines().count() - 1,
            n
        );
        rec.finish().unwrap(); // a second finish is harmless
    }

    #[test]
    fn bad_input_gives_clear_errors() {
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("no/such/dir/out.csv");
        let e = CsvRecorder::create(&missing).err().unwrap().to_string();
        assert!(e.contains("no/such/dir/out.csv"), "{e}");

        let path = dir.path().join("out.csv");
        let mut rec = CsvRecorder::create(&path).unwrap();
        let e = rec.sample(0.0, &[1.0]).unwrap_err().to_string();
        assert!(e.contains("before start"), "{e}");
        rec.start(&signals()).unwrap();
        let e = rec.sample(0.0, &[1.0]).unwrap_err().to_string();
        assert!(
            e.contains("1 values for 3 signals") && e.contains("out.csv"),
            "{e}"
        );
        let e = rec
            .sample(f64::NAN, &[1.0, 2.0, 3.0])
            .unwrap_err()
            .to_string();
        assert!(e.contains("not finite"), "{e}");
        rec.finish().unwrap();
        assert!(rec.sample(1.0, &[1.0, 2.0, 3.0]).is_err());
    }

    #[test]
    fn quotes_in_names_are_doubled() {
        let mut s = String::new();
        push_quoted(&mut s, r#"a"b"#);
        assert_eq!(s, r#""a""b""#);
    }
}
