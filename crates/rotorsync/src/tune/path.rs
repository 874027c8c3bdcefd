//! Dotted paths: writing a number into a scenario's TOML table, and reading
//! a metric out of the JSON form of [`crate::metrics::Metrics`].
//!
//! A path is a list of segments separated by `.`. In a table a segment is a
//! key; in an array (e.g. `[[agents]]`, `[[disturbances]]`, `pairs`) it picks
//! the element whose `id` equals it, or else the element at that index
//! (`disturbances.0.amplitude`). For the metrics' `pairs` array the segment
//! may also name the pair as `A-B` (`pairs.L-F1.x.iae`).

/// Splits a path into its segments; empty segments are refused.
pub fn segments(path: &str) -> Result<Vec<&str>, String> {
    if path.is_empty() {
        return Err("the path is empty".into());
    }
    let segs: Vec<&str> = path.split('.').collect();
    if segs.iter().any(|s| s.is_empty()) {
        return Err(format!("`{path}` has an empty segment"));
    }
    Ok(segs)
}

fn kind_of(v: &toml::Value) -> &'static str {
    match v {
        toml::Value::String(_) => "a string",
        toml::Value::Integer(_) => "an integer",
        toml::Value::Float(_) => "a number",
        toml::Value::Boolean(_) => "a boolean",
        toml::Value::Datetime(_) => "a date",
        toml::Value::Array(_) => "an array",
        toml::Value::Table(_) => "a table",
    }
}

/// Index of the array element selected by `seg`: the table whose `id` is
/// `seg`, else the element at index `seg`.
fn toml_index(arr: &[toml::Value], seg: &str) -> Option<usize> {
    arr.iter()
        .position(|v| {
            v.as_table()
                .and_then(|t| t.get("id"))
                .and_then(|id| id.as_str())
                == Some(seg)
        })
        .or_else(|| seg.parse::<usize>().ok().filter(|&i| i < arr.len()))
}

fn ids_of(arr: &[toml::Value]) -> String {
    let ids: Vec<&str> = arr
        .iter()
        .filter_map(|v| v.as_table()?.get("id")?.as_str())
        .collect();
    if ids.is_empty() {
        format!("indices 0..{}", arr.len())
    } else {
        format!("ids {}", ids.join(", "))
    }
}

/// Writes `value` at `path` into `table`, creating missing tables on the
/// way. The slot must be absent or hold a number (integer or float).
pub fn set_number(table: &mut toml::Table, path: &str, value: f64) -> Result<(), String> {
    let segs = segments(path)?;
    let mut cur = table;
    let mut i = 0;
    let mut walked = String::new();
    while i + 1 < segs.len() {
        let seg = segs[i];
        if !walked.is_empty() {
            walked.push('.');
        }
        walked.push_str(seg);
        let slot = cur
            .entry(seg.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        cur = match slot {
            toml::Value::Table(t) => t,
            toml::Value::Array(arr) => {
                let next = segs[i + 1];
                let Some(k) = toml_index(arr, next) else {
                    return Err(format!(
                        "`{walked}` has no entry `{next}` ({})",
                        ids_of(arr)
                    ));
                };
                walked.push('.');
                walked.push_str(next);
                i += 1;
                if i + 1 >= segs.len() {
                    return Err(format!("`{walked}` is a table, not a number"));
                }
                match &mut arr[k] {
                    toml::Value::Table(t) => t,
                    other => {
                        return Err(format!("`{walked}` is {}, not a table", kind_of(other)));
                    }
                }
            }
            other => return Err(format!("`{walked}` is {}, not a table", kind_of(other))),
        };
        i += 1;
    }
    let last = segs[segs.len() - 1];
    match cur.get(last) {
        None | Some(toml::Value::Integer(_)) | Some(toml::Value::Float(_)) => {
            cur.insert(last.to_string(), toml::Value::Float(value));
            Ok(())
        }
        Some(other) => Err(format!("`{path}` holds {}, not a number", kind_of(other))),
    }
}

/// The number at `path` in `table`, if there is one.
pub fn get_number(table: &toml::Table, path: &str) -> Option<f64> {
    let segs = segments(path).ok()?;
    let mut cur = table.get(segs[0])?;
    let mut i = 1;
    while i < segs.len() {
        cur = match cur {
            toml::Value::Table(t) => t.get(segs[i])?,
            toml::Value::Array(arr) => &arr[toml_index(arr, segs[i])?],
            _ => return None,
        };
        i += 1;
    }
    match cur {
        toml::Value::Float(f) => Some(*f),
        toml::Value::Integer(n) => Some(*n as f64),
        _ => None,
    }
}

/// Reads the number at `path` in a JSON value (the serialised metrics).
///
/// `Ok(None)` if the leaf is `null` (a consensus time never reached, a
/// non-finite value); `Err` if the path does not lead to a number or null.
pub fn json_number(root: &serde_json::Value, path: &str) -> Result<Option<f64>, String> {
    let segs = segments(path)?;
    let mut cur = root;
    let mut walked = String::new();
    for (k, seg) in segs.iter().enumerate() {
        let next = match cur {
            serde_json::Value::Object(m) => m.get(*seg).ok_or_else(|| {
                let keys: Vec<&str> = m.keys().map(String::as_str).collect();
                let at = if walked.is_empty() {
                    String::new()
                } else {
                    format!(" in `{walked}`")
                };
                format!("no `{seg}`{at}; expected one of {}", keys.join(", "))
            })?,
            serde_json::Value::Array(arr) => {
                let by_pair = arr.iter().position(|e| {
                    e.get("pair")
                        .and_then(|p| p.as_array())
                        .map(|p| {
                            p.iter()
                                .filter_map(|s| s.as_str())
                                .collect::<Vec<_>>()
                                .join("-")
                        })
                        .as_deref()
                        == Some(*seg)
                });
                let idx = by_pair.or_else(|| seg.parse::<usize>().ok().filter(|&i| i < arr.len()));
                match idx {
                    Some(i) => &arr[i],
                    None => {
                        return Err(format!(
                            "`{walked}` has no entry `{seg}` (indices 0..{})",
                            arr.len()
                        ));
                    }
                }
            }
            serde_json::Value::Null => {
                return Err(format!("`{walked}` is not available in this scenario"));
            }
            _ => return Err(format!("`{walked}` is a number, not a group")),
        };
        if !walked.is_empty() {
            walked.push('.');
        }
        walked.push_str(seg);
        cur = next;
        if k + 1 == segs.len() {
            return match cur {
                serde_json::Value::Number(n) => Ok(n.as_f64()),
                serde_json::Value::Null => Ok(None),
                serde_json::Value::Object(m) => Err(format!(
                    "`{walked}` is a group, not a number; add one of .{}",
                    m.keys().cloned().collect::<Vec<_>>().join(", .")
                )),
                serde_json::Value::Array(a) => Err(format!(
                    "`{walked}` is a list, not a number; add an index 0..{}",
                    a.len()
                )),
                _ => Err(format!("`{walked}` is not a number")),
            };
        }
    }
    unreachable!("segments() returns at least one segment")
}

/// Writes `value` at `path` as [`set_number`] does, but as a TOML integer
/// when it is a whole number of magnitude below 2⁵³ (so that integer keys
/// such as a group's `count` or a layout's `seed` take it; float keys read
/// integers too). Used by studies, whose grids list counts.
pub fn set_value(table: &mut toml::Table, path: &str, value: f64) -> Result<(), String> {
    set_number(table, path, value)?;
    if value.fract() == 0.0 && value.abs() < 9.007_199_254_740_992e15 {
        set_integer(table, path, value as i64)?;
    }
    Ok(())
}

/// Writes the integer `value` at `path` (absent, or holding a number).
pub fn set_integer(table: &mut toml::Table, path: &str, value: i64) -> Result<(), String> {
    // Walk with set_number (it creates and checks the way), then replace
    // the float it wrote by the integer.
    set_number(table, path, 0.0)?;
    let segs = segments(path)?;
    let mut cur = table;
    let mut i = 0;
    while i + 1 < segs.len() {
        let slot = cur
            .get_mut(segs[i])
            .ok_or_else(|| format!("`{path}`: no `{}`", segs[i]))?;
        cur = match slot {
            toml::Value::Table(t) => t,
            toml::Value::Array(arr) => {
                i += 1;
                let k = toml_index(arr, segs[i]).ok_or_else(|| format!("`{path}`: no entry"))?;
                arr[k]
                    .as_table_mut()
                    .ok_or_else(|| format!("`{path}`: not a table"))?
            }
            _ => return Err(format!("`{path}`: not a table")),
        };
        i += 1;
    }
    cur.insert(
        segs[segs.len() - 1].to_string(),
        toml::Value::Integer(value),
    );
    Ok(())
}
