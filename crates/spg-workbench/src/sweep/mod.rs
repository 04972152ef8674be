//! Sweeps: parameter studies over a base scene (format in `scenes/sweeps/README.md`).
//!
//! A sweep file names a base scene, axes over its keys by dotted path (lists, ranges or seeded
//! random draws), how to combine them (a grid or a zip) and the summary fields to collect.
//! [`Sweep::load`] expands it into [`Point`]s — each a complete scene as text, checked like
//! `spg check` would, keyed by a hash of that text — before anything runs. Running, resuming,
//! sharding and merging are in [`run`] and [`results`].

pub mod results;
pub mod run;

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::scene::Scene;

/// A sweep file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepFile {
    /// What the study asks.
    #[serde(default)]
    pub description: String,
    /// The base scene, relative to the sweep file.
    pub base: String,
    /// How the axes combine: `grid` (every combination, the first axis slowest) or `zip`
    /// (the k-th value of every axis; all axes as long).
    #[serde(default)]
    pub combine: Combine,
    /// Summary fields to collect per point, by dotted path into `summary.json`
    /// (`fallbacks`, `max_abs_contact.2`, `tasks.wrench.rms_error.0`).
    pub metrics: Vec<String>,
    /// The axes.
    pub axes: Vec<AxisSpec>,
}

/// How axes combine.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Combine {
    /// Every combination.
    #[default]
    Grid,
    /// Value k of every axis together.
    Zip,
}

/// One axis: a scene key and its values, given in exactly one of three ways.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisSpec {
    /// The scene key by dotted path: tables by key, arrays of named tables (`obstacles`,
    /// `levels`, `tasks`) by name, arrays by index (`robot.q0.3`).
    pub key: String,
    /// The values, as written in a scene.
    pub values: Option<Vec<toml::Value>>,
    /// `steps` evenly spaced numbers from `from` to `to`, both included.
    pub range: Option<RangeSpec>,
    /// `count` uniform draws between `min` and `max` (numbers, or arrays of numbers drawn
    /// element by element) from a generator seeded with `seed`.
    pub random: Option<RandomSpec>,
}

/// An evenly spaced range.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RangeSpec {
    /// First value.
    pub from: f64,
    /// Last value.
    pub to: f64,
    /// Number of values (≥ 1; 1 gives `from`).
    pub steps: usize,
}

/// Seeded uniform draws.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RandomSpec {
    /// Lower end (a number, or an array of numbers).
    pub min: toml::Value,
    /// Upper end (the same shape as `min`).
    pub max: toml::Value,
    /// Number of draws.
    pub count: usize,
    /// The generator's seed: the same seed draws the same values.
    pub seed: u64,
}

/// A sweep-file problem, naming the file, the key and the reason.
#[derive(Debug, thiserror::Error)]
#[error("{}: {key}: {reason}", file.display())]
pub struct SweepError {
    /// The sweep file.
    pub file: PathBuf,
    /// The key (`axes[1].range`, `point 3`), empty for the whole file.
    pub key: String,
    /// What is wrong.
    pub reason: String,
}

impl SweepError {
    fn new(file: &Path, key: impl Into<String>, reason: impl Into<String>) -> SweepError {
        SweepError {
            file: file.to_path_buf(),
            key: key.into(),
            reason: reason.into(),
        }
    }
}

/// One point of a sweep: its values on the axes and the complete scene they make.
#[derive(Debug, Clone)]
pub struct Point {
    /// Index in the sweep's order (grid: the first axis slowest).
    pub index: usize,
    /// `(key, value)` per axis.
    pub values: Vec<(String, toml::Value)>,
    /// The resolved scene.
    pub scene_text: String,
    /// [`scene_hash`] of `scene_text`: the point's identity in results tables.
    pub hash: String,
}

impl Point {
    /// `key = value, …` for messages.
    pub fn describe(&self) -> String {
        self.values
            .iter()
            .map(|(k, v)| format!("{k} = {}", value_text(v)))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// A loaded sweep: the file, its base scene and every point, all checked.
#[derive(Debug, Clone)]
pub struct Sweep {
    /// The sweep file.
    pub path: PathBuf,
    /// Its contents.
    pub file: SweepFile,
    /// The base scene's path.
    pub base: PathBuf,
    /// Every point, in order.
    pub points: Vec<Point>,
}

impl Sweep {
    /// Reads a sweep file, expands its axes and checks every point as a scene. Every problem
    /// names the file and key; bad points are all listed (up to ten) before anything runs.
    pub fn load(path: impl AsRef<Path>) -> Result<Sweep, SweepError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path)
            .map_err(|e| SweepError::new(path, "", format!("cannot read the sweep: {e}")))?;
        let de = toml::Deserializer::parse(&text)
            .map_err(|e| SweepError::new(path, "", e.message().to_string()))?;
        let file: SweepFile = serde_path_to_error::deserialize(de).map_err(|e| {
            let key = e.path().to_string();
            SweepError::new(path, key, e.into_inner().message().to_string())
        })?;
        let base = path.parent().unwrap_or(Path::new(".")).join(&file.base);
        let base_text = std::fs::read_to_string(&base).map_err(|e| {
            SweepError::new(
                path,
                "base",
                format!("cannot read the base scene {}: {e}", base.display()),
            )
        })?;
        let base_value: toml::Table = base_text.parse().map_err(|e: toml::de::Error| {
            SweepError::new(path, "base", format!("{}: {}", base.display(), e.message()))
        })?;
        check_metrics(path, &file.metrics)?;
        if file.axes.is_empty() {
            return Err(SweepError::new(
                path,
                "axes",
                "a sweep needs at least one axis",
            ));
        }
        let axes = file
            .axes
            .iter()
            .enumerate()
            .map(|(k, a)| {
                axis_values(a).map_err(|r| SweepError::new(path, format!("axes[{k}]"), r))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let combos =
            combine(file.combine, &axes).map_err(|r| SweepError::new(path, "combine", r))?;
        let mut points = Vec::with_capacity(combos.len());
        let mut bad = Vec::new();
        for (index, combo) in combos.into_iter().enumerate() {
            let mut scene = toml::Value::Table(base_value.clone());
            let mut values = Vec::new();
            for (axis, value) in file.axes.iter().zip(combo) {
                set_path(&mut scene, &axis.key, value.clone())
                    .map_err(|r| SweepError::new(path, format!("axes[{}].key", values.len()), r))?;
                values.push((axis.key.clone(), value));
            }
            let scene_text = toml::to_string(&scene)
                .map_err(|e| SweepError::new(path, format!("point {index}"), e.to_string()))?;
            let point = Point {
                index,
                values,
                hash: scene_hash(&scene_text),
                scene_text,
            };
            if let Err(e) = Scene::from_text(&base, &point.scene_text) {
                bad.push(format!("point {index} ({}): {e}", point.describe()));
            }
            points.push(point);
        }
        if !bad.is_empty() {
            let shown = bad
                .iter()
                .take(10)
                .cloned()
                .collect::<Vec<_>>()
                .join("\n  ");
            let more = match bad.len() > 10 {
                true => format!("\n  … and {} more", bad.len() - 10),
                false => String::new(),
            };
            return Err(SweepError::new(
                path,
                "axes",
                format!(
                    "{} of {} points are not valid scenes:\n  {shown}{more}",
                    bad.len(),
                    points.len()
                ),
            ));
        }
        Ok(Sweep {
            path: path.to_path_buf(),
            file,
            base,
            points,
        })
    }

    /// The points of shard `i` of `n`: every n-th point from i.
    pub fn shard(&self, i: usize, n: usize) -> impl Iterator<Item = &Point> {
        self.points.iter().filter(move |p| p.index % n == i)
    }

    /// The point's scene, built (it was checked when the sweep loaded).
    pub fn scene(&self, point: &Point) -> Result<Scene, crate::scene::SceneError> {
        Scene::from_text(&self.base, &point.scene_text)
    }
}

/// The summary's top-level fields: a metric must start with one.
fn check_metrics(path: &Path, metrics: &[String]) -> Result<(), SweepError> {
    let fields = crate::summary::Summary::fields();
    if metrics.is_empty() {
        return Err(SweepError::new(
            path,
            "metrics",
            "name at least one summary field",
        ));
    }
    for (k, m) in metrics.iter().enumerate() {
        let first = m.split('.').next().unwrap_or("");
        if !fields.iter().any(|f| f == first) {
            return Err(SweepError::new(
                path,
                format!("metrics[{k}]"),
                format!(
                    "`{m}` is not a summary field (fields: {})",
                    fields.join(", ")
                ),
            ));
        }
    }
    Ok(())
}

/// An axis' values.
fn axis_values(a: &AxisSpec) -> Result<Vec<toml::Value>, String> {
    match (&a.values, &a.range, &a.random) {
        (Some(v), None, None) if !v.is_empty() => Ok(v.clone()),
        (Some(_), None, None) => Err("`values` is empty".into()),
        (None, Some(r), None) => {
            if r.steps == 0 || !r.from.is_finite() || !r.to.is_finite() {
                return Err(format!(
                    "range: needs finite `from`, `to` and `steps` ≥ 1, got {} … {} in {}",
                    r.from, r.to, r.steps
                ));
            }
            // (from·(n−1−k) + to·k)/(n−1): both ends exact, 0.1 … 0.5 in 3 gives 0.3.
            let last = (r.steps - 1) as f64;
            Ok((0..r.steps)
                .map(|k| match r.steps {
                    1 => toml::Value::Float(r.from),
                    _ => toml::Value::Float((r.from * (last - k as f64) + r.to * k as f64) / last),
                })
                .collect())
        }
        (None, None, Some(r)) => {
            let mut rng = SplitMix64(r.seed);
            (0..r.count)
                .map(|_| draw(&mut rng, &r.min, &r.max))
                .collect::<Result<Vec<_>, _>>()
                .and_then(|v| match v.is_empty() {
                    true => Err("random: `count` must be at least 1".into()),
                    false => Ok(v),
                })
        }
        _ => Err("give exactly one of `values`, `range`, `random`".into()),
    }
}

fn number(v: &toml::Value) -> Option<f64> {
    match v {
        toml::Value::Float(f) => Some(*f),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

/// One uniform draw between `min` and `max` (numbers, or arrays element by element).
fn draw(rng: &mut SplitMix64, min: &toml::Value, max: &toml::Value) -> Result<toml::Value, String> {
    match (min, max) {
        (toml::Value::Array(lo), toml::Value::Array(hi)) if lo.len() == hi.len() => lo
            .iter()
            .zip(hi)
            .map(|(l, h)| draw(rng, l, h))
            .collect::<Result<Vec<_>, _>>()
            .map(toml::Value::Array),
        (lo, hi) => match (number(lo), number(hi)) {
            (Some(l), Some(h)) if l.is_finite() && h.is_finite() && l <= h => {
                Ok(toml::Value::Float(l + rng.unit() * (h - l)))
            }
            _ => Err(format!(
                "random: `min` and `max` must be numbers (or arrays of numbers of one length) with min ≤ max, got {} and {}",
                value_text(lo),
                value_text(hi)
            )),
        },
    }
}

/// The combinations of the axes' values.
fn combine(how: Combine, axes: &[Vec<toml::Value>]) -> Result<Vec<Vec<toml::Value>>, String> {
    match how {
        Combine::Zip => {
            let n = axes[0].len();
            if let Some((k, a)) = axes.iter().enumerate().find(|(_, a)| a.len() != n) {
                return Err(format!(
                    "zip: axis 0 has {n} values, axis {k} has {}",
                    a.len()
                ));
            }
            Ok((0..n)
                .map(|i| axes.iter().map(|a| a[i].clone()).collect())
                .collect())
        }
        Combine::Grid => {
            let mut out: Vec<Vec<toml::Value>> = vec![Vec::new()];
            for axis in axes {
                out = out
                    .into_iter()
                    .flat_map(|prefix| {
                        axis.iter().map(move |v| {
                            let mut p = prefix.clone();
                            p.push(v.clone());
                            p
                        })
                    })
                    .collect();
            }
            Ok(out)
        }
    }
}

/// Sets the value at a dotted path: tables by key (the last key may be new: the scene check
/// refuses it if the format has no such key), arrays of tables by their `name`, arrays by index.
pub fn set_path(root: &mut toml::Value, key: &str, value: toml::Value) -> Result<(), String> {
    let parts: Vec<&str> = key.split('.').collect();
    let mut here = root;
    for (k, part) in parts.iter().enumerate() {
        let last = k + 1 == parts.len();
        let so_far = parts[..k].join(".");
        here = match here {
            toml::Value::Table(t) => {
                if last {
                    t.insert(part.to_string(), value);
                    return Ok(());
                }
                t.get_mut(*part).ok_or_else(|| {
                    format!("`{key}`: the base scene has no `{part}` under `{so_far}`")
                })?
            }
            toml::Value::Array(items) => {
                let found = match part.parse::<usize>() {
                    Ok(i) => i,
                    Err(_) => {
                        let names: Vec<String> = items
                            .iter()
                            .filter_map(|it| {
                                it.get("name").and_then(|n| n.as_str()).map(String::from)
                            })
                            .collect();
                        names.iter().position(|n| n == part).ok_or_else(|| {
                            format!(
                                "`{key}`: no entry named `{part}` in `{so_far}` (names: {})",
                                names.join(", ")
                            )
                        })?
                    }
                };
                let len = items.len();
                let item = items.get_mut(found).ok_or_else(|| {
                    format!("`{key}`: `{so_far}` has {len} entries, no index {found}")
                })?;
                if last {
                    *item = value;
                    return Ok(());
                }
                item
            }
            _ => {
                return Err(format!(
                    "`{key}`: `{so_far}` is a value, not a table or array"
                ));
            }
        };
    }
    Err(format!("`{key}`: empty key"))
}

/// A value as it is written in TOML (`500.0`, `[0.5, -0.1, 0.2]`, `"clarabel"`).
pub fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => format!("{s:?}"),
        toml::Value::Array(a) => format!(
            "[{}]",
            a.iter().map(value_text).collect::<Vec<_>>().join(", ")
        ),
        other => other.to_string(),
    }
}

/// FNV-1a (64 bit) of a point's scene text, in hex: stable across runs, machines and versions
/// of this program (it depends only on the text).
pub fn scene_hash(text: &str) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// SplitMix64: a small, fully specified generator, so a seed draws the same values everywhere.
struct SplitMix64(u64);

impl SplitMix64 {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}
