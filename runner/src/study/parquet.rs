//! A sweep's table as an Arrow record batch and a Parquet file (feature `parquet`).
//!
//! Columns: `sample` (UInt64), each swept parameter (Float64 when its values are numbers,
//! Int64 when all are integers, Boolean, else Utf8), `status` and `message` (Utf8), `t_end`
//! (Float64), then each output in its FMI type: a Real Float64 (NaN when the sample failed), an
//! Integer or Enumeration Int32 and a Boolean Boolean (null when the sample failed). Shards of
//! one sweep have the same schema, so their files concatenate into the whole table.

use std::fs::File;
use std::path::Path;
use std::sync::Arc;

use arrow_array::{
    ArrayRef, BooleanArray, Float64Array, Int32Array, Int64Array, RecordBatch, StringArray,
    UInt64Array,
};
use arrow_schema::{ArrowError, DataType, Field, Schema};
use parquet::arrow::ArrowWriter;
use parquet::basic::Compression;
use parquet::file::properties::WriterProperties;

use super::{OutputType, StudyError, SweepTable};
use crate::system::Value;

impl SweepTable {
    /// The table as one Arrow record batch (see the module documentation for the columns).
    pub fn to_record_batch(&self) -> Result<RecordBatch, ArrowError> {
        let mut fields = vec![Field::new("sample", DataType::UInt64, false)];
        let mut columns: Vec<ArrayRef> = vec![Arc::new(UInt64Array::from_iter_values(
            self.rows.iter().map(|r| r.sample),
        ))];
        for (j, name) in self.parameters.iter().enumerate() {
            let values: Vec<&Value> = self.rows.iter().map(|r| &r.values[j]).collect();
            let column = parameter_column(&values);
            fields.push(Field::new(name, column.data_type().clone(), false));
            columns.push(column);
        }
        let status = self.rows.iter().map(|r| r.status.as_str());
        let message = self.rows.iter().map(|r| r.message.as_str());
        fields.push(Field::new("status", DataType::Utf8, false));
        columns.push(Arc::new(StringArray::from_iter_values(status)));
        fields.push(Field::new("message", DataType::Utf8, false));
        columns.push(Arc::new(StringArray::from_iter_values(message)));
        fields.push(Field::new("t_end", DataType::Float64, false));
        columns.push(Arc::new(Float64Array::from_iter_values(
            self.rows.iter().map(|r| r.t_end),
        )));
        for (j, (name, kind)) in self.outputs.iter().zip(&self.output_types).enumerate() {
            // The recorded f64 of an Integer or Boolean is exact; NaN where the sample failed.
            let values = self.rows.iter().map(|r| r.outputs[j]);
            let (column, nullable): (ArrayRef, bool) = match kind {
                OutputType::Real => (Arc::new(Float64Array::from_iter_values(values)), false),
                OutputType::Integer => (
                    Arc::new(Int32Array::from_iter(
                        values.map(|v| (!v.is_nan()).then_some(v as i32)),
                    )),
                    true,
                ),
                OutputType::Boolean => (
                    Arc::new(BooleanArray::from_iter(
                        values.map(|v| (!v.is_nan()).then_some(v != 0.0)),
                    )),
                    true,
                ),
            };
            fields.push(Field::new(name, column.data_type().clone(), nullable));
            columns.push(column);
        }
        RecordBatch::try_new(Arc::new(Schema::new(fields)), columns)
    }

    /// Writes the table as a Parquet file (Snappy-compressed).
    pub fn write_parquet(&self, path: &Path) -> Result<(), StudyError> {
        let fail = |message: String| StudyError::Output {
            path: path.to_path_buf(),
            message,
        };
        let batch = self.to_record_batch().map_err(|e| fail(e.to_string()))?;
        let file = File::create(path).map_err(|e| fail(e.to_string()))?;
        let props = WriterProperties::builder()
            .set_compression(Compression::SNAPPY)
            .build();
        let mut writer = ArrowWriter::try_new(file, batch.schema(), Some(props))
            .map_err(|e| fail(e.to_string()))?;
        writer.write(&batch).map_err(|e| fail(e.to_string()))?;
        writer.close().map_err(|e| fail(e.to_string()))?;
        Ok(())
    }
}

/// One parameter's column: the narrowest type that holds all its values.
fn parameter_column(values: &[&Value]) -> ArrayRef {
    if values.iter().all(|v| matches!(v, Value::Integer(_))) {
        return Arc::new(Int64Array::from_iter_values(values.iter().map(
            |v| match v {
                Value::Integer(i) => *i,
                _ => unreachable!("checked above"),
            },
        )));
    }
    if values.iter().all(|v| matches!(v, Value::Bool(_))) {
        return Arc::new(BooleanArray::from_iter(
            values.iter().map(|v| Some(matches!(v, Value::Bool(true)))),
        ));
    }
    let numbers: Option<Vec<f64>> = values
        .iter()
        .map(|v| match v {
            Value::Real(x) => Some(*x),
            Value::Integer(i) => Some(*i as f64),
            _ => None,
        })
        .collect();
    match numbers {
        Some(numbers) => Arc::new(Float64Array::from(numbers)),
        None => Arc::new(StringArray::from_iter_values(values.iter().map(
            |v| match v {
                Value::String(s) => s.clone(),
                other => other.to_string(),
            },
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::study::{SampleStatus, SweepRow};
    use arrow_array::Array;

    #[test]
    fn columns_take_the_narrowest_type_of_their_values() {
        let row = |k: u64, values: Vec<Value>, status| SweepRow {
            sample: k,
            values,
            status,
            message: String::new(),
            t_end: 1.0,
            outputs: match status {
                SampleStatus::Ok => vec![k as f64, 7.0, 1.0],
                _ => vec![f64::NAN; 3],
            },
        };
        let table = SweepTable {
            parameters: vec!["a.i".into(), "a.x".into(), "a.b".into(), "a.s".into()],
            outputs: vec!["a.y".into(), "a.n".into(), "a.on".into()],
            output_types: vec![OutputType::Real, OutputType::Integer, OutputType::Boolean],
            rows: vec![
                row(
                    0,
                    vec![
                        Value::Integer(1),
                        Value::Integer(2),
                        Value::Bool(true),
                        Value::String("low".into()),
                    ],
                    SampleStatus::Ok,
                ),
                row(
                    1,
                    vec![
                        Value::Integer(3),
                        Value::Real(2.5),
                        Value::Bool(false),
                        Value::Real(1.0),
                    ],
                    SampleStatus::Error,
                ),
            ],
        };
        let batch = table.to_record_batch().unwrap();
        let types: Vec<(String, DataType)> = batch
            .schema()
            .fields()
            .iter()
            .map(|f| (f.name().clone(), f.data_type().clone()))
            .collect();
        let expected = [
            ("sample", DataType::UInt64),
            ("a.i", DataType::Int64),
            ("a.x", DataType::Float64),
            ("a.b", DataType::Boolean),
            ("a.s", DataType::Utf8),
            ("status", DataType::Utf8),
            ("message", DataType::Utf8),
            ("t_end", DataType::Float64),
            ("a.y", DataType::Float64),
            ("a.n", DataType::Int32),
            ("a.on", DataType::Boolean),
        ];
        let expected: Vec<(String, DataType)> = expected
            .iter()
            .map(|(n, t)| (n.to_string(), t.clone()))
            .collect();
        assert_eq!(types, expected);
        assert_eq!(batch.num_rows(), 2);
        let status = batch
            .column(5)
            .as_any()
            .downcast_ref::<StringArray>()
            .unwrap();
        assert_eq!(status.value(1), "error");
        let s = batch
            .column(4)
            .as_any()
            .downcast_ref::<StringArray>()
            .unwrap();
        assert_eq!((s.value(0), s.value(1)), ("low", "1"));
        // The failed sample's Integer and Boolean outputs are null, its Real output NaN.
        let n = batch
            .column(9)
            .as_any()
            .downcast_ref::<Int32Array>()
            .unwrap();
        let on = batch
            .column(10)
            .as_any()
            .downcast_ref::<BooleanArray>()
            .unwrap();
        assert_eq!((n.value(0), n.is_null(1)), (7, true));
        assert_eq!((on.value(0), on.is_null(1)), (true, true));
        let y = batch
            .column(8)
            .as_any()
            .downcast_ref::<Float64Array>()
            .unwrap();
        assert!(y.value(1).is_nan());
    }
}
