//! The samples of a sweep: names `instance.variable` and one row of values per sample, from
//! columns, rows, a CSV file, a Cartesian grid or a seeded uniform draw; checked before any run.

use std::path::Path;
use std::str::FromStr;

use super::StudyError;
use crate::system::Value;

/// The samples of a sweep: `rows[k][j]` is the value of `names[j]` in sample k.
#[derive(Debug, Clone, PartialEq)]
pub struct Samples {
    pub names: Vec<String>,
    pub rows: Vec<Vec<Value>>,
}

/// One axis of a grid, `NAME=START:STOP:COUNT`: COUNT values from START to STOP, both included.
#[derive(Debug, Clone, PartialEq)]
pub struct GridAxis {
    pub name: String,
    pub start: f64,
    pub stop: f64,
    pub count: usize,
}

/// One uniformly drawn variable, `NAME=LOW:HIGH` (LOW included, HIGH excluded).
#[derive(Debug, Clone, PartialEq)]
pub struct RandomRange {
    pub name: String,
    pub low: f64,
    pub high: f64,
}

/// The `index`-th of `count` slices of a sweep (`I/N`, 0 <= I < N): samples
/// `[I * n / N, (I + 1) * n / N)`, so the slices in order concatenate into the whole.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

fn bad(message: impl Into<String>) -> StudyError {
    StudyError::Samples(message.into())
}

impl Samples {
    /// From columns `(name, values)` of equal length.
    pub fn from_columns(columns: Vec<(String, Vec<Value>)>) -> Result<Samples, StudyError> {
        let n = columns.first().map_or(0, |(_, v)| v.len());
        if let Some((name, values)) = columns.iter().find(|(_, v)| v.len() != n) {
            return Err(bad(format!(
                "the columns have unequal lengths: '{}' has {n} values, '{name}' has {}",
                columns[0].0,
                values.len()
            )));
        }
        let names: Vec<String> = columns.iter().map(|(n, _)| n.clone()).collect();
        let mut rows = vec![Vec::with_capacity(names.len()); n];
        for (_, values) in columns {
            for (row, v) in rows.iter_mut().zip(values) {
                row.push(v);
            }
        }
        Samples::new(names, rows)
    }

    /// From one list of `(name, value)` per sample (a list of dicts); every sample must name
    /// the same variables.
    pub fn from_records(records: Vec<Vec<(String, Value)>>) -> Result<Samples, StudyError> {
        let Some(first) = records.first() else {
            return Samples::new(Vec::new(), Vec::new());
        };
        let names: Vec<String> = first.iter().map(|(n, _)| n.clone()).collect();
        let mut rows = Vec::with_capacity(records.len());
        for (k, record) in records.into_iter().enumerate() {
            let mut row = Vec::with_capacity(names.len());
            for name in &names {
                match record.iter().find(|(n, _)| n == name) {
                    Some((_, v)) => row.push(v.clone()),
                    None => return Err(bad(format!("sample {k} has no value for '{name}'"))),
                }
            }
            if let Some((extra, _)) = record.iter().find(|(n, _)| !names.contains(n)) {
                return Err(bad(format!(
                    "sample {k} names '{extra}', which sample 0 does not (every sample must name \
                     the same variables: {})",
                    names.join(", ")
                )));
            }
            rows.push(row);
        }
        Samples::new(names, rows)
    }

    /// From a CSV file: a header of `instance.variable` names, one row of numbers per sample.
    pub fn from_csv(path: &Path) -> Result<Samples, StudyError> {
        let at = |message: String| bad(format!("{}: {message}", path.display()));
        let text = std::fs::read_to_string(path).map_err(|e| at(e.to_string()))?;
        let mut lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
        let (_, header) = lines.next().ok_or_else(|| at("the file is empty".into()))?;
        let names: Vec<String> = header
            .split(',')
            .map(|s| s.trim().trim_matches('"').trim().to_string())
            .collect();
        let mut rows = Vec::new();
        for (number, line) in lines {
            let fields: Vec<&str> = line.split(',').collect();
            if fields.len() != names.len() {
                return Err(at(format!(
                    "line {}: {} fields, the header has {}",
                    number + 1,
                    fields.len(),
                    names.len()
                )));
            }
            let row = fields
                .iter()
                .map(|f| Value::parse_cli(f.trim().trim_matches('"')))
                .collect();
            rows.push(row);
        }
        Samples::new(names, rows).map_err(|e| at(e.to_string()))
    }

    /// The Cartesian product of the axes, the first axis varying slowest.
    pub fn grid(axes: &[GridAxis]) -> Result<Samples, StudyError> {
        for a in axes {
            if a.count == 0 || !a.start.is_finite() || !a.stop.is_finite() {
                return Err(bad(format!(
                    "grid {}={}:{}:{}: needs finite bounds and a count of at least 1",
                    a.name, a.start, a.stop, a.count
                )));
            }
        }
        let total = axes
            .iter()
            .try_fold(1usize, |n, a| n.checked_mul(a.count))
            .filter(|n| *n <= 100_000_000)
            .ok_or_else(|| bad("the grid has more than 100 million samples"))?;
        let total = if axes.is_empty() { 0 } else { total };
        let mut rows = Vec::with_capacity(total);
        for k in 0..total {
            let mut rest = k;
            let mut row = vec![Value::Real(0.0); axes.len()];
            for (j, a) in axes.iter().enumerate().rev() {
                let i = rest % a.count;
                rest /= a.count;
                row[j] = Value::Real(a.value(i));
            }
            rows.push(row);
        }
        Samples::new(axes.iter().map(|a| a.name.clone()).collect(), rows)
    }

    /// `count` samples drawn uniformly from the ranges with a generator seeded by `seed`
    /// (the same seed gives the same samples on every machine).
    pub fn random(ranges: &[RandomRange], count: usize, seed: u64) -> Result<Samples, StudyError> {
        for r in ranges {
            if !(r.low.is_finite() && r.high.is_finite() && r.low <= r.high) {
                return Err(bad(format!(
                    "random {}={}:{}: needs finite bounds, low <= high",
                    r.name, r.low, r.high
                )));
            }
        }
        let mut rng = SplitMix64(seed);
        let rows = (0..count)
            .map(|_| {
                ranges
                    .iter()
                    .map(|r| Value::Real(r.low + (r.high - r.low) * rng.next_unit()))
                    .collect()
            })
            .collect();
        Samples::new(ranges.iter().map(|r| r.name.clone()).collect(), rows)
    }

    /// Checks the shape: at least one name, no name twice, at least one sample, every row as
    /// long as the names.
    pub fn new(names: Vec<String>, rows: Vec<Vec<Value>>) -> Result<Samples, StudyError> {
        if names.is_empty() {
            return Err(bad("no variable to sweep (no names)"));
        }
        for (i, name) in names.iter().enumerate() {
            if names[..i].contains(name) {
                return Err(bad(format!("'{name}' is named twice")));
            }
        }
        if rows.is_empty() {
            return Err(bad(format!(
                "the sweep is empty: no sample for {}",
                names.join(", ")
            )));
        }
        if let Some((k, row)) = rows
            .iter()
            .enumerate()
            .find(|(_, r)| r.len() != names.len())
        {
            return Err(bad(format!(
                "sample {k} has {} values for {} names",
                row.len(),
                names.len()
            )));
        }
        Ok(Samples { names, rows })
    }

    pub fn len(&self) -> usize {
        self.rows.len()
    }

    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// The sample indices of one shard.
    pub fn shard_range(&self, shard: Shard) -> std::ops::Range<usize> {
        let n = self.rows.len();
        (shard.index * n / shard.count)..((shard.index + 1) * n / shard.count)
    }
}

impl GridAxis {
    fn value(&self, i: usize) -> f64 {
        if self.count == 1 {
            return self.start;
        }
        if i + 1 == self.count {
            return self.stop;
        }
        self.start + (self.stop - self.start) * i as f64 / (self.count - 1) as f64
    }
}

/// Splits `NAME=A:B[:C]` into the name and its numbers.
fn name_and_numbers(text: &str, what: &str, n: usize) -> Result<(String, Vec<String>), String> {
    let (name, rest) = text
        .split_once('=')
        .ok_or_else(|| format!("'{text}': expected {what}"))?;
    let parts: Vec<String> = rest.split(':').map(|s| s.trim().to_string()).collect();
    if name.trim().is_empty() || parts.len() != n {
        return Err(format!("'{text}': expected {what}"));
    }
    Ok((name.trim().to_string(), parts))
}

fn number<T: FromStr>(text: &str, part: &str, what: &str) -> Result<T, String> {
    part.parse()
        .map_err(|_| format!("'{text}': '{part}' is not {what}"))
}

impl FromStr for GridAxis {
    type Err = String;
    fn from_str(text: &str) -> Result<GridAxis, String> {
        let (name, p) = name_and_numbers(text, "NAME=START:STOP:COUNT", 3)?;
        Ok(GridAxis {
            name,
            start: number(text, &p[0], "a number")?,
            stop: number(text, &p[1], "a number")?,
            count: number(text, &p[2], "a count (a whole number)")?,
        })
    }
}

impl FromStr for RandomRange {
    type Err = String;
    fn from_str(text: &str) -> Result<RandomRange, String> {
        let (name, p) = name_and_numbers(text, "NAME=LOW:HIGH", 2)?;
        Ok(RandomRange {
            name,
            low: number(text, &p[0], "a number")?,
            high: number(text, &p[1], "a number")?,
        })
    }
}

impl FromStr for Shard {
    type Err = String;
    fn from_str(text: &str) -> Result<Shard, String> {
        let wrong = || format!("'{text}': expected I/N with 0 <= I < N (e.g. 0/4)");
        let (i, n) = text.split_once('/').ok_or_else(wrong)?;
        let (index, count): (usize, usize) = (
            i.trim().parse().map_err(|_| wrong())?,
            n.trim().parse().map_err(|_| wrong())?,
        );
        if count == 0 || index >= count {
            return Err(wrong());
        }
        Ok(Shard { index, count })
    }
}

/// SplitMix64 (Steele, Lea, Flood 2014): a tiny, well-mixed generator, enough for drawing
/// sample points reproducibly; not for cryptography.
struct SplitMix64(u64);

impl SplitMix64 {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1) with 53 random bits.
    fn next_unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reals(samples: &Samples, j: usize) -> Vec<f64> {
        samples
            .rows
            .iter()
            .map(|r| match r[j] {
                Value::Real(x) => x,
                ref other => panic!("{other}"),
            })
            .collect()
    }

    #[test]
    fn a_grid_is_the_cartesian_product_with_both_ends() {
        let g =
            Samples::grid(&["a.x=0:1:3".parse().unwrap(), "b.y=-2:2:2".parse().unwrap()]).unwrap();
        assert_eq!(g.names, ["a.x", "b.y"]);
        assert_eq!(reals(&g, 0), [0.0, 0.0, 0.5, 0.5, 1.0, 1.0]);
        assert_eq!(reals(&g, 1), [-2.0, 2.0, -2.0, 2.0, -2.0, 2.0]);
        let one = Samples::grid(&["a.x=3:9:1".parse().unwrap()]).unwrap();
        assert_eq!(reals(&one, 0), [3.0]);
    }

    #[test]
    fn random_samples_are_reproducible_and_inside_their_ranges() {
        let ranges: Vec<RandomRange> =
            vec!["a.x=1:2".parse().unwrap(), "a.y=-5:-4".parse().unwrap()];
        let s = Samples::random(&ranges, 500, 7).unwrap();
        assert_eq!(s, Samples::random(&ranges, 500, 7).unwrap());
        assert_ne!(s, Samples::random(&ranges, 500, 8).unwrap());
        let x = reals(&s, 0);
        assert!(x.iter().all(|v| (1.0..2.0).contains(v)));
        assert!(reals(&s, 1).iter().all(|v| (-5.0..-4.0).contains(v)));
        // Spread over the range, not stuck in a corner.
        let mean = x.iter().sum::<f64>() / x.len() as f64;
        assert!((mean - 1.5).abs() < 0.05, "{mean}");
        let e = Samples::random(&["a.x=2:1".parse().unwrap()], 3, 0).unwrap_err();
        assert!(e.to_string().contains("low <= high"), "{e}");
    }

    #[test]
    fn shards_cover_every_sample_once_in_order() {
        let s = Samples::grid(&["a.x=0:1:10".parse().unwrap()]).unwrap();
        let mut all = Vec::new();
        for index in 0..4 {
            all.extend(s.shard_range(Shard { index, count: 4 }));
        }
        assert_eq!(all, (0..10).collect::<Vec<_>>());
        // More shards than samples: some are empty, none overlaps.
        let n: usize = (0..16)
            .map(|index| s.shard_range(Shard { index, count: 16 }).len())
            .sum();
        assert_eq!(n, 10);
    }

    #[test]
    fn a_samples_file_reads_numbers_and_names_a_bad_line() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s.csv");
        std::fs::write(
            &path,
            "\"p.M\",p.on,p.n\n1.5,true,3\n# a comment\n2,false,4\n",
        )
        .unwrap();
        let s = Samples::from_csv(&path).unwrap();
        assert_eq!(s.names, ["p.M", "p.on", "p.n"]);
        assert_eq!(
            s.rows[1],
            [Value::Integer(2), Value::Bool(false), Value::Integer(4)]
        );
        std::fs::write(&path, "p.M\n").unwrap();
        let e = Samples::from_csv(&path).unwrap_err().to_string();
        assert!(e.contains("s.csv") && e.contains("empty"), "{e}");
    }
}
