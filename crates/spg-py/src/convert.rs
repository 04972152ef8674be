//! Between Python values and the plain data underneath: scene-shaped dicts and lists to the
//! scene reader's JSON documents, joint vectors from anything array-like, and JSON back to
//! Python dicts and lists.

use numpy::{
    AllowTypeChange, PyArrayDescrMethods, PyArrayLike1, PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use serde_json::{Map, Number, Value};

use crate::errors::SpgError;

/// Why a Python value is not scene data: the key path (`stack[0].tasks[1].lower`) and reason.
pub struct NotSceneData {
    pub key: String,
    pub reason: String,
}

/// A Python value in the scene format's shape (dicts with string keys, lists or tuples,
/// numbers, strings, booleans, None; NumPy arrays and scalars through their `tolist()`) as the
/// JSON document the scene reader takes. `key` is the value's path, for errors.
pub fn to_json(value: &Bound<'_, PyAny>, key: &str) -> Result<Value, NotSceneData> {
    let fail = |reason: String| NotSceneData {
        key: key.to_string(),
        reason,
    };
    if value.is_none() {
        return Ok(Value::Null);
    }
    if let Ok(b) = value.cast::<PyBool>() {
        return Ok(Value::Bool(b.is_true()));
    }
    if value.is_instance_of::<PyInt>() {
        return match value.extract::<i64>() {
            Ok(i) => Ok(Value::from(i)),
            Err(_) => Err(fail("integer out of range".into())),
        };
    }
    if let Ok(f) = value.cast::<PyFloat>() {
        return finite_number(f.value(), key);
    }
    if let Ok(s) = value.cast::<PyString>() {
        return Ok(Value::String(s.to_string()));
    }
    if let Ok(d) = value.cast::<PyDict>() {
        let mut map = Map::new();
        for (k, v) in d.iter() {
            let Ok(name) = k.extract::<String>() else {
                return Err(fail(format!("keys must be strings, got {}", type_name(&k))));
            };
            let path = if key.is_empty() {
                name.clone()
            } else {
                format!("{key}.{name}")
            };
            map.insert(name, to_json(&v, &path)?);
        }
        return Ok(Value::Object(map));
    }
    if value.is_instance_of::<PyList>() || value.is_instance_of::<PyTuple>() {
        let mut items = Vec::new();
        for (i, v) in value
            .try_iter()
            .map_err(|e| fail(e.to_string()))?
            .enumerate()
        {
            let v = v.map_err(|e| fail(e.to_string()))?;
            items.push(to_json(&v, &format!("{key}[{i}]"))?);
        }
        return Ok(Value::Array(items));
    }
    // NumPy arrays and scalars (and anything else that lists itself the same way).
    if let Ok(list) = value.call_method0("tolist")
        && !list.is(value)
    {
        return to_json(&list, key);
    }
    Err(fail(format!(
        "expected a number, string, bool, list or dict, got {}",
        type_name(value)
    )))
}

/// A float as a JSON number: finite, or refused (JSON has no NaN or infinity, and no scene value
/// may be one).
pub fn finite_number(x: f64, key: &str) -> Result<Value, NotSceneData> {
    Number::from_f64(x)
        .map(Value::Number)
        .ok_or_else(|| NotSceneData {
            key: key.to_string(),
            reason: format!("must be a finite number, got {x}"),
        })
}

fn type_name(value: &Bound<'_, PyAny>) -> String {
    value
        .get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "an object".into())
}

/// Copies a joint vector (`what`, `n` values) from anything NumPy turns into a 1-D float array
/// — float or integer arrays, strided views, lists — into `out`. Complex, boolean, string and
/// object arrays are refused.
pub fn joint_vector(value: &Bound<'_, PyAny>, what: &str, out: &mut [f64]) -> PyResult<()> {
    // NumPy would cast complex, boolean or string arrays to floats; those are not joint values.
    if let Ok(array) = value.cast::<PyUntypedArray>() {
        let kind = array.dtype().kind();
        if !matches!(kind, b'f' | b'i' | b'u') {
            return Err(PyTypeError::new_err(format!(
                "{what}: expected real numbers, got an array of dtype {}",
                array.dtype()
            )));
        }
    }
    let array: PyArrayLike1<'_, f64, AllowTypeChange> = value.extract().map_err(|e| {
        PyTypeError::new_err(format!(
            "{what}: expected a 1-D array of {} numbers ({e})",
            out.len()
        ))
    })?;
    let view = array.as_array();
    if view.len() != out.len() {
        return Err(SpgError::new_err(format!(
            "{what}: expected {} values (one per joint), got {}",
            out.len(),
            view.len()
        )));
    }
    for (o, v) in out.iter_mut().zip(view.iter()) {
        *o = *v;
    }
    Ok(())
}

/// A JSON value (a summary) as Python dicts, lists, floats, ints, strings, bools and None.
pub fn to_python<'py>(py: Python<'py>, value: &Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match value {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => PyBool::new(py, *b).to_owned().into_any(),
        Value::Number(n) => match (n.as_i64(), n.as_u64()) {
            (Some(i), _) => i.into_pyobject(py)?.into_any(),
            (None, Some(u)) => u.into_pyobject(py)?.into_any(),
            _ => n.as_f64().unwrap_or(f64::NAN).into_pyobject(py)?.into_any(),
        },
        Value::String(s) => PyString::new(py, s).into_any(),
        Value::Array(items) => {
            let list = PyList::empty(py);
            for v in items {
                list.append(to_python(py, v)?)?;
            }
            list.into_any()
        }
        Value::Object(map) => {
            let dict = PyDict::new(py);
            for (k, v) in map {
                dict.set_item(k, to_python(py, v)?)?;
            }
            dict.into_any()
        }
    })
}
