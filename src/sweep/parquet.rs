//! `runs.parquet`: the rows and columns of `runs.csv` ([`record::columns`]) as typed Parquet
//! columns, through the parquet crate's column writers (no Arrow). Indices, seeds and counts
//! are INT64 (unsigned), metrics DOUBLE, text UTF-8 strings; a value a run may lack is an
//! OPTIONAL column and null there. The bytes depend on the records alone, like `runs.csv`'s:
//! no wall time, no timestamp, one fixed codec.

use std::ops::Range;
use std::sync::Arc;

use parquet::basic::{Compression, LogicalType, Repetition, Type as PhysicalType};
use parquet::data_type::{ByteArray, ByteArrayType, DoubleType, Int64Type};
use parquet::errors::Result;
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
use parquet::file::writer::{SerializedColumnWriter, SerializedFileWriter};
use parquet::schema::types::{Type, TypePtr};
use serde_json::Value;

use super::plan::Plan;
use super::record::{self, Column, RunRecord, Values};

/// Rows per row group: one group for any sweep of up to a million runs.
const ROW_GROUP_ROWS: usize = 1 << 20;

/// Key of the file metadata entry holding the spec's SHA-256 (as in `sweep.json`).
pub const SPEC_SHA256_KEY: &str = "auvswarm.spec_sha256";

/// Largest integer a DOUBLE holds exactly (2⁵³).
const EXACT_IN_DOUBLE: i64 = 1 << 53;

/// A column as it is stored.
enum Stored {
    /// INT64, `signed` or not.
    Int64 { values: Vec<i64>, signed: bool },
    /// DOUBLE.
    Double(Vec<Option<f64>>),
    /// BYTE_ARRAY holding UTF-8.
    Text(Vec<Option<String>>),
}

/// A swept parameter's column: INT64 when every value is a JSON integer, DOUBLE when every
/// value is a number a double holds exactly, otherwise text, each value as its `runs.csv`
/// cell (a string as itself, anything else as JSON). A page of a sweep's runs is typed by
/// the values on it.
fn parameter(values: &[Value]) -> Stored {
    let exact = |v: &Value| v.is_f64() || v.as_i64().is_some_and(|i| i.abs() <= EXACT_IN_DOUBLE);
    if !values.is_empty() && values.iter().all(Value::is_i64) {
        Stored::Int64 {
            values: values.iter().filter_map(Value::as_i64).collect(),
            signed: true,
        }
    } else if !values.is_empty() && values.iter().all(exact) {
        Stored::Double(values.iter().map(Value::as_f64).collect())
    } else {
        Stored::Text(
            values
                .iter()
                .map(|v| Some(record::parameter_text(v)))
                .collect(),
        )
    }
}

fn stored(c: &Column) -> Stored {
    match &c.values {
        // Two's complement bits, as the unsigned logical type reads them.
        Values::Count(v) => Stored::Int64 {
            values: v.iter().map(|x| *x as i64).collect(),
            signed: false,
        },
        Values::Number(v) => Stored::Double(v.clone()),
        Values::Text(v) => Stored::Text(v.clone()),
        Values::Parameter(v) => parameter(v),
    }
}

fn schema_field(name: &str, nullable: bool, s: &Stored) -> Result<TypePtr> {
    let (physical, logical) = match s {
        Stored::Int64 { signed, .. } => {
            (PhysicalType::INT64, Some(LogicalType::integer(64, *signed)))
        }
        Stored::Double(_) => (PhysicalType::DOUBLE, None),
        Stored::Text(_) => (PhysicalType::BYTE_ARRAY, Some(LogicalType::String)),
    };
    let repetition = if nullable {
        Repetition::OPTIONAL
    } else {
        Repetition::REQUIRED
    };
    Ok(Arc::new(
        Type::primitive_type_builder(name, physical)
            .with_repetition(repetition)
            .with_logical_type(logical)
            .build()?,
    ))
}

/// The values of `rows` present, and their definition levels (1 present, 0 null) for an
/// OPTIONAL column.
fn present<T: Clone>(
    values: &[Option<T>],
    rows: Range<usize>,
    nullable: bool,
) -> (Vec<T>, Option<Vec<i16>>) {
    let slice = &values[rows];
    let kept = slice.iter().flatten().cloned().collect();
    let levels = nullable.then(|| slice.iter().map(|v| i16::from(v.is_some())).collect());
    (kept, levels)
}

fn write_rows(
    col: &mut SerializedColumnWriter<'_>,
    s: &Stored,
    nullable: bool,
    rows: Range<usize>,
) -> Result<()> {
    match s {
        Stored::Int64 { values, .. } => {
            col.typed::<Int64Type>()
                .write_batch(&values[rows], None, None)?;
        }
        Stored::Double(v) => {
            let (kept, levels) = present(v, rows, nullable);
            col.typed::<DoubleType>()
                .write_batch(&kept, levels.as_deref(), None)?;
        }
        Stored::Text(v) => {
            let (kept, levels) = present(v, rows, nullable);
            let bytes: Vec<ByteArray> = kept.iter().map(|t| ByteArray::from(t.as_str())).collect();
            col.typed::<ByteArrayType>()
                .write_batch(&bytes, levels.as_deref(), None)?;
        }
    }
    Ok(())
}

/// `runs.parquet` of `records` (in the order given): the columns of `runs.csv`, Snappy
/// compressed, the spec's hash in the file's metadata ([`SPEC_SHA256_KEY`]).
pub fn runs_parquet(plan: &Plan, records: &[RunRecord]) -> Result<Vec<u8>> {
    let columns = record::columns(plan, records);
    let stored: Vec<Stored> = columns.iter().map(stored).collect();
    let fields = columns
        .iter()
        .zip(&stored)
        .map(|(c, s)| schema_field(&c.name, c.nullable, s))
        .collect::<Result<Vec<_>>>()?;
    let schema = Arc::new(
        Type::group_type_builder("runs")
            .with_fields(fields)
            .build()?,
    );
    let properties = WriterProperties::builder()
        .set_compression(Compression::SNAPPY)
        .set_key_value_metadata(Some(vec![KeyValue::new(
            SPEC_SHA256_KEY.to_owned(),
            plan.hash().to_owned(),
        )]))
        .build();
    let mut out = Vec::new();
    let mut writer = SerializedFileWriter::new(&mut out, schema, Arc::new(properties))?;
    for start in (0..records.len()).step_by(ROW_GROUP_ROWS) {
        let rows = start..(start + ROW_GROUP_ROWS).min(records.len());
        let mut group = writer.next_row_group()?;
        for (c, s) in columns.iter().zip(&stored) {
            let mut col = group
                .next_column()?
                .expect("one column writer per schema field");
            write_rows(&mut col, s, c.nullable, rows.clone())?;
            col.close()?;
        }
        group.close()?;
    }
    writer.close()?;
    Ok(out)
}
