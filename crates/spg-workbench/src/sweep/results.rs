//! A sweep's results table (`results.csv`: one row per finished point, appended as points
//! finish) and its manifest (`sweep.json`: every point's index and hash, so a merge can say
//! which are missing).

use std::io::Write as _;
use std::path::Path;

use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};

use super::{Point, Sweep, value_text};

/// The file name of a results table.
pub const RESULTS: &str = "results.csv";
/// The file name of a sweep's manifest.
pub const MANIFEST: &str = "sweep.json";
/// The column that holds a point's wall time: the one column that differs between runs.
pub const WALL: &str = "wall_seconds";

/// The columns: `point`, `hash`, one per axis (its key), one per metric, `outcome`,
/// [`WALL`].
pub fn header(sweep: &Sweep) -> Vec<String> {
    let mut h = vec!["point".to_string(), "hash".to_string()];
    h.extend(sweep.file.axes.iter().map(|a| a.key.clone()));
    h.extend(sweep.file.metrics.iter().cloned());
    h.push("outcome".into());
    h.push(WALL.into());
    h
}

/// One point's row.
pub fn row(point: &Point, metrics: &[String], outcome: &str, wall_seconds: f64) -> Vec<String> {
    let mut r = vec![point.index.to_string(), point.hash.clone()];
    r.extend(point.values.iter().map(|(_, v)| value_text(v)));
    r.extend(metrics.iter().cloned());
    r.push(outcome.to_string());
    r.push(format!("{wall_seconds:.3}"));
    r
}

/// The value at a dotted path in a summary (arrays of named objects by name, arrays by
/// index); arrays and objects are written as JSON. `None` when the path does not exist.
pub fn metric(summary: &serde_json::Value, path: &str) -> Option<String> {
    let mut here = summary;
    for part in path.split('.') {
        here = match here {
            serde_json::Value::Object(map) => map.get(part)?,
            serde_json::Value::Array(items) => match part.parse::<usize>() {
                Ok(i) => items.get(i)?,
                Err(_) => items
                    .iter()
                    .find(|it| it.get("name").and_then(|n| n.as_str()) == Some(part))?,
            },
            _ => return None,
        };
    }
    Some(match here {
        serde_json::Value::String(s) => s.clone(),
        serde_json::Value::Null => String::new(),
        other => other.to_string(),
    })
}

/// A results table.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Table {
    /// Column names.
    pub header: Vec<String>,
    /// Rows, as read.
    pub rows: Vec<Vec<String>>,
}

impl Table {
    /// The column index of `name`.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }

    /// The hashes of the rows.
    pub fn hashes(&self) -> std::collections::BTreeSet<String> {
        self.rows.iter().filter_map(|r| r.get(1).cloned()).collect()
    }

    /// Reads a results table; a last line without its newline (a run killed while appending)
    /// is left out. A missing file is an empty table.
    pub fn read(path: &Path) -> Result<Table> {
        let text = match std::fs::read_to_string(path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Table::default()),
            Err(e) => return Err(e).with_context(|| format!("{}: cannot read", path.display())),
        };
        let complete = match text.rfind('\n') {
            Some(end) => &text[..=end],
            None => "",
        };
        let mut lines = complete.lines();
        let Some(first) = lines.next() else {
            return Ok(Table::default());
        };
        let header = parse_line(first);
        let mut rows = Vec::new();
        for (k, line) in lines.enumerate() {
            let r = parse_line(line);
            if r.len() != header.len() {
                bail!(
                    "{}: line {}: {} fields, the header has {}",
                    path.display(),
                    k + 2,
                    r.len(),
                    header.len()
                );
            }
            rows.push(r);
        }
        Ok(Table { header, rows })
    }

    /// The table as CSV text.
    pub fn to_csv(&self) -> String {
        let mut out = csv_line(&self.header);
        for r in &self.rows {
            out += &csv_line(r);
        }
        out
    }
}

/// Makes `path` a results table with `header` that ends in a complete line, ready for appends:
/// creates it, or checks an existing one has the same columns and cuts a partial last line.
/// Returns the rows already there.
pub fn open(path: &Path, header: &[String]) -> Result<Table> {
    let table = Table::read(path)?;
    if table.header.is_empty() {
        write_atomic(path, &csv_line(header))?;
        return Ok(Table {
            header: header.to_vec(),
            rows: Vec::new(),
        });
    }
    if table.header != header {
        bail!(
            "{}: its columns ({}) are not this sweep's ({}); use another --out",
            path.display(),
            table.header.join(","),
            header.join(",")
        );
    }
    // Rewrite without a partial last line, if there was one.
    let text = std::fs::read_to_string(path)?;
    if !text.ends_with('\n') {
        write_atomic(path, &table.to_csv())?;
    }
    Ok(table)
}

/// Appends one row (one write of a whole line, flushed to the disk).
pub fn append(path: &Path, row: &[String]) -> Result<()> {
    let mut f = std::fs::OpenOptions::new()
        .append(true)
        .open(path)
        .with_context(|| format!("{}: cannot append", path.display()))?;
    f.write_all(csv_line(row).as_bytes())
        .and_then(|()| f.sync_data())
        .with_context(|| format!("{}: cannot append", path.display()))
}

/// Writes `text` to `path` through a temporary file in the same folder and a rename.
pub fn write_atomic(path: &Path, text: &str) -> Result<()> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let temp = path.with_file_name(format!(".{name}.partial"));
    std::fs::write(&temp, text).with_context(|| format!("{}: cannot write", temp.display()))?;
    std::fs::rename(&temp, path)
        .with_context(|| format!("{}: cannot move into place", path.display()))
}

fn csv_line(fields: &[String]) -> String {
    let mut out = fields
        .iter()
        .map(|f| {
            if f.contains([',', '"', '\n']) {
                format!("\"{}\"", f.replace('"', "\"\""))
            } else {
                f.clone()
            }
        })
        .collect::<Vec<_>>()
        .join(",");
    out.push('\n');
    out
}

fn parse_line(line: &str) -> Vec<String> {
    let mut fields = Vec::new();
    let mut field = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                field.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => fields.push(std::mem::take(&mut field)),
            (c, _) => field.push(c),
        }
    }
    fields.push(field);
    fields
}

/// A sweep's manifest: which points make the whole sweep.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Manifest {
    /// The sweep file.
    pub sweep: String,
    /// The table's columns.
    pub header: Vec<String>,
    /// Every point's hash, by index (all points, not only this shard's).
    pub points: Vec<String>,
    /// The shard this folder holds (`I/N`).
    pub shard: String,
}

impl Manifest {
    /// The manifest of `sweep` for shard `i` of `n`.
    pub fn of(sweep: &Sweep, i: usize, n: usize) -> Manifest {
        Manifest {
            sweep: sweep.path.display().to_string(),
            header: header(sweep),
            points: sweep.points.iter().map(|p| p.hash.clone()).collect(),
            shard: format!("{i}/{n}"),
        }
    }

    /// Reads `DIR/sweep.json`.
    pub fn read(dir: &Path) -> Result<Manifest> {
        let path = dir.join(MANIFEST);
        let text = std::fs::read_to_string(&path).with_context(|| {
            format!(
                "{}: cannot read (not a sweep's output folder?)",
                path.display()
            )
        })?;
        serde_json::from_str(&text)
            .with_context(|| format!("{}: not a sweep manifest", path.display()))
    }

    /// Writes `DIR/sweep.json`, or checks that the one there is the same sweep's.
    pub fn write_or_check(&self, dir: &Path) -> Result<()> {
        let path = dir.join(MANIFEST);
        if path.exists() {
            let there = Manifest::read(dir)?;
            if there.points != self.points
                || there.header != self.header
                || there.shard != self.shard
            {
                bail!(
                    "{}: holds another sweep or shard ({} points, shard {}); use another --out",
                    path.display(),
                    there.points.len(),
                    there.shard
                );
            }
            return Ok(());
        }
        write_atomic(&path, &serde_json::to_string_pretty(self)?)
    }
}

/// What [`merge`] found.
#[derive(Debug, Clone)]
pub struct Merged {
    /// The merged table, rows in point order.
    pub table: Table,
    /// Indices of points no folder has a row for.
    pub missing: Vec<usize>,
}

/// Merges the results of shard folders (each with `sweep.json` and `results.csv`) of one sweep:
/// one row per point (the first found), in point order.
pub fn merge(dirs: &[&Path]) -> Result<Merged> {
    let Some(first) = dirs.first() else {
        bail!("name at least one sweep folder");
    };
    let manifest = Manifest::read(first)?;
    let mut by_hash: std::collections::BTreeMap<String, Vec<String>> = Default::default();
    for dir in dirs {
        let m = Manifest::read(dir)?;
        if m.points != manifest.points || m.header != manifest.header {
            bail!(
                "{} and {} hold different sweeps",
                first.display(),
                dir.display()
            );
        }
        let table = Table::read(&dir.join(RESULTS))?;
        if !table.header.is_empty() && table.header != manifest.header {
            bail!(
                "{}: columns differ from its manifest",
                dir.join(RESULTS).display()
            );
        }
        for r in table.rows {
            by_hash.entry(r[1].clone()).or_insert(r);
        }
    }
    let mut rows = Vec::new();
    let mut missing = Vec::new();
    for (index, hash) in manifest.points.iter().enumerate() {
        match by_hash.get(hash) {
            Some(r) => rows.push(r.clone()),
            None => missing.push(index),
        }
    }
    Ok(Merged {
        table: Table {
            header: manifest.header,
            rows,
        },
        missing,
    })
}
