//! A record of every observation a learner saw: which are kept, their δ at arrival, and which
//! point replaced them.

use std::io::{self, Write};

use crate::learner::column_names;
use crate::linalg::Vector;

/// One observation.
#[derive(Debug, Clone, PartialEq)]
pub struct Record {
    /// Arrival index (0, 1, …).
    pub id: usize,
    /// Learner input z.
    pub z: Vector,
    /// Target y.
    pub y: Vector,
    /// δ(z) with respect to the stored set when it arrived.
    pub delta: f64,
    /// Whether it is in the stored set now.
    pub kept: bool,
    /// The id of the observation that replaced it, if one did.
    pub replaced_by: Option<usize>,
}

/// Every observation, in arrival order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Dataset {
    dim_in: usize,
    dim_out: usize,
    records: Vec<Record>,
}

impl Dataset {
    /// An empty record for inputs of length `dim_in` and targets of length `dim_out`.
    pub fn new(dim_in: usize, dim_out: usize) -> Self {
        Self {
            dim_in,
            dim_out,
            records: Vec::new(),
        }
    }
    /// Appends an observation (not kept yet); returns its id.
    pub fn push(&mut self, z: &Vector, y: &Vector, delta: f64) -> usize {
        let id = self.records.len();
        self.records.push(Record {
            id,
            z: z.clone(),
            y: y.clone(),
            delta,
            kept: false,
            replaced_by: None,
        });
        id
    }
    /// Marks `id` as stored.
    pub fn keep(&mut self, id: usize) {
        self.records[id].kept = true;
    }
    /// Marks `id` as evicted by `by`.
    pub fn evict(&mut self, id: usize, by: usize) {
        let r = &mut self.records[id];
        r.kept = false;
        r.replaced_by = Some(by);
    }
    /// All records.
    pub fn records(&self) -> &[Record] {
        &self.records
    }
    /// Number of records.
    pub fn len(&self) -> usize {
        self.records.len()
    }
    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.records.is_empty()
    }

    /// Writes `id,z0..,y0..,delta,kept,replaced_by` (one header line, one row per observation;
    /// `replaced_by` empty when none), with `input_names`/`output_names` as column names when given.
    pub fn write_csv(
        &self,
        w: &mut impl Write,
        input_names: Option<&[String]>,
        output_names: Option<&[String]>,
    ) -> io::Result<()> {
        let zn = column_names(input_names.unwrap_or(&[]), self.dim_in, "z");
        let yn = column_names(output_names.unwrap_or(&[]), self.dim_out, "y");
        writeln!(
            w,
            "id,{},{},delta,kept,replaced_by",
            zn.join(","),
            yn.join(",")
        )?;
        for r in &self.records {
            let z: Vec<String> = r.z.iter().map(|v| format!("{v:e}")).collect();
            let y: Vec<String> = r.y.iter().map(|v| format!("{v:e}")).collect();
            writeln!(
                w,
                "{},{},{},{:e},{},{}",
                r.id,
                z.join(","),
                y.join(","),
                r.delta,
                r.kept,
                r.replaced_by.map(|v| v.to_string()).unwrap_or_default()
            )?;
        }
        Ok(())
    }
}
