//! Reading experiment files: TOML sections with their locations, typed role tables
//! (`{ type = "...", ...params }`), and errors that name the file, line, column and field.

use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;
use toml::{Spanned, Table, Value};

/// A config error: file, position, the section and field, and what was expected. Shown as
/// `file:line:column: message`, or `file: --set a.b=v: message` when the value at fault was
/// given on the command line ([`Self::set`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}", self.render())]
pub struct ConfigError {
    /// The config file.
    pub file: String,
    /// 1-based line (in the file; not meaningful when [`Self::set`] is given).
    pub line: usize,
    /// 1-based column.
    pub column: usize,
    /// What is wrong (names the section and field).
    pub message: String,
    /// The `--set section.field=value` assignment the error concerns, when the value at fault
    /// came from the command line rather than from the file (whose line would mislead).
    pub set: Option<String>,
}

impl ConfigError {
    /// An error at `file:line:column`.
    pub fn at(file: impl Into<String>, (line, column): (usize, usize), message: String) -> Self {
        Self {
            file: file.into(),
            line,
            column,
            message,
            set: None,
        }
    }

    fn render(&self) -> String {
        match &self.set {
            Some(a) => format!("{}: --set {a}: {}", self.file, self.message),
            None => format!(
                "{}:{}:{}: {}",
                self.file, self.line, self.column, self.message
            ),
        }
    }
}

/// A parsed experiment file: its sections with their positions.
#[derive(Debug, Clone)]
pub struct ExperimentFile {
    /// The path.
    pub path: PathBuf,
    /// The text.
    pub text: String,
    root: Table,
    spans: Vec<(String, std::ops::Range<usize>)>,
    /// Values set on the command line (`--set section.field=value`), in order.
    pub overrides: Vec<String>,
}

/// The sections an experiment file may have.
pub const SECTIONS: [&str; 13] = [
    "world",
    "model",
    "policy",
    "task",
    "coverage",
    "explore",
    "learner",
    "measure",
    "measurement",
    "baseline",
    "run",
    "evaluation",
    "plugins",
];

fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before
        .rfind('\n')
        .map_or(before.len(), |i| before.len() - i - 1)
        + 1;
    (line, column)
}

/// The field a message is about: "unknown field `x`", "missing field `x`", "setting `x`", or
/// "[section] x: …" / "[section] type \"t\": …x…".
fn field_of(message: &str) -> Option<String> {
    for pat in ["unknown field `", "missing field `", "setting `"] {
        if let Some(i) = message.find(pat) {
            let rest = &message[i + pat.len()..];
            return rest.find('`').map(|j| rest[..j].to_string());
        }
    }
    let rest = message.strip_prefix('[')?.split_once("] ")?.1;
    let word: String = rest
        .chars()
        .take_while(|c| c.is_alphanumeric() || *c == '_')
        .collect();
    (!word.is_empty() && word != "type").then_some(word)
}

/// The field an error message concerns, for finding the `--set` that gave it: [`field_of`],
/// or `type` for a role's "[section] type = …" messages.
fn set_field_of(message: &str) -> Option<String> {
    field_of(message).or_else(|| {
        let rest = message.strip_prefix('[')?.split_once("] ")?.1;
        rest.starts_with("type").then(|| "type".to_string())
    })
}

/// Adds " (did you mean `x`?)" to serde's "unknown field `a`, expected one of `b`, `c`" and
/// "unknown variant" messages.
pub fn with_hint(message: &str) -> String {
    let grab = |s: &str| -> Vec<String> {
        s.split('`')
            .skip(1)
            .step_by(2)
            .map(str::to_string)
            .collect()
    };
    if let Some(pos) = message.find("expected one of") {
        let names = grab(&message[..pos]);
        let candidates = grab(&message[pos..]);
        if let Some(bad) = names.first() {
            if let Some(c) = kle3_core::explore::closest(bad, candidates.iter().map(String::as_str))
            {
                return format!("{message} (did you mean `{c}`?)");
            }
        }
    }
    message.to_string()
}

/// The text of `path` ([`kle3_core::text::read_text`]); a byte that is not UTF-8 is located (its
/// line and column, and the byte).
fn read_text(path: &Path) -> Result<String, ConfigError> {
    let file = path.display().to_string();
    kle3_core::text::read_text(path).map_err(|e| match e {
        kle3_core::text::TextError::Io(m) => {
            ConfigError::at(file, (1, 1), format!("cannot read: {m}"))
        }
        e => ConfigError::at(
            file,
            e.location().unwrap_or((1, 1)),
            e.with_hint(" (TOML is UTF-8)").to_string(),
        ),
    })
}

impl ExperimentFile {
    /// Reads and parses `path`.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = read_text(path)?;
        Self::parse(&text, path)
    }

    /// Parses experiment text; `path` names it and anchors relative paths.
    pub fn parse(text: &str, path: &Path) -> Result<Self, ConfigError> {
        Self::parse_with_sections(text, path, &SECTIONS)
    }

    /// Reads and parses a file whose top-level sections must be among `sections` (a training
    /// file has its own).
    pub fn load_with_sections(path: &Path, sections: &[&str]) -> Result<Self, ConfigError> {
        let text = read_text(path)?;
        Self::parse_with_sections(&text, path, sections)
    }

    /// As [`Self::parse`], with the allowed top-level sections given.
    pub fn parse_with_sections(
        text: &str,
        path: &Path,
        sections: &[&str],
    ) -> Result<Self, ConfigError> {
        let file = path.display().to_string();
        let spanned: Table = toml::from_str(text).map_err(|e: toml::de::Error| {
            let at = e.span().map_or((1, 1), |s| line_col(text, s.start));
            ConfigError::at(file.clone(), at, e.message().to_string())
        })?;
        // Positions of every top-level section, from a second parse with spans.
        let with_spans: std::collections::BTreeMap<Spanned<String>, Spanned<Value>> =
            toml::from_str(text).map_err(|e: toml::de::Error| {
                ConfigError::at(file.clone(), (1, 1), e.message().to_string())
            })?;
        let spans: Vec<(String, std::ops::Range<usize>)> = with_spans
            .keys()
            .map(|k| (k.get_ref().clone(), k.span()))
            .collect();
        let me = Self {
            path: path.to_path_buf(),
            text: text.to_string(),
            root: spanned,
            spans,
            overrides: Vec::new(),
        };
        for key in me.root.keys() {
            if !sections.contains(&key.as_str()) {
                let hint = kle3_core::explore::closest(key, sections.iter().copied())
                    .map(|c| format!(" (did you mean `[{c}]`?)"))
                    .unwrap_or_default();
                let training = if sections == SECTIONS && (key == "train" || key == "reward") {
                    " ([train] and [reward] make a training file: run it with `kle3 train`)"
                } else {
                    ""
                };
                return Err(me.error(
                    key,
                    format!(
                        "unknown section `[{key}]`{hint}; expected one of {}{training}",
                        sections.join(", ")
                    ),
                ));
            }
        }
        Ok(me)
    }

    /// Sets `section.field` (or `section.table.field`, `field` at the top level) to `value`
    /// as if it were written in the file (paths in it are relative to the file): `value` is TOML
    /// (`0.5`, `[1, 2]`, `"text"`), or a bare string when it does not parse as TOML. A section
    /// that is not in the file is created; an unknown section is refused as in the file.
    pub fn set(&mut self, assignment: &str, sections: &[&str]) -> Result<(), ConfigError> {
        let err = |m: String| ConfigError {
            set: Some(assignment.to_string()),
            ..ConfigError::at(self.path.display().to_string(), (1, 1), m)
        };
        let (key, value) = assignment
            .split_once('=')
            .ok_or_else(|| err("expected SECTION.FIELD=VALUE".into()))?;
        let value: Value = match toml::from_str::<Table>(&format!("v = {value}")) {
            Ok(mut t) => t.remove("v").expect("the key just written"),
            Err(_) => Value::String(value.to_string()),
        };
        let path: Vec<&str> = key.trim().split('.').collect();
        if path.iter().any(|p| p.is_empty()) {
            return Err(err(format!("`{key}` is not a dotted key")));
        }
        if path.len() > 1 && !sections.contains(&path[0]) {
            let hint = kle3_core::explore::closest(path[0], sections.iter().copied())
                .map(|c| format!(" (did you mean `{c}`?)"))
                .unwrap_or_default();
            return Err(err(format!(
                "unknown section `{}`{hint}; expected one of {}",
                path[0],
                sections.join(", ")
            )));
        }
        let mut table = &mut self.root;
        for p in &path[..path.len() - 1] {
            let entry = table
                .entry(p.to_string())
                .or_insert_with(|| Value::Table(Table::new()));
            table = entry
                .as_table_mut()
                .ok_or_else(|| err(format!("`{p}` is not a table")))?;
        }
        table.insert(path[path.len() - 1].to_string(), value);
        self.overrides.push(assignment.to_string());
        Ok(())
    }

    /// An error located at section `section`.
    pub fn error(&self, section: &str, message: String) -> ConfigError {
        let start = self
            .spans
            .iter()
            .find(|(k, _)| k == section)
            .map_or(0, |(_, s)| s.start);
        // The field the message is about: as its leading words say, else the first of the
        // section's keys it names as `key = …`, `key[…]`, `key:` or `` `key` `` (a role's
        // messages lead with its own name: "[learner] sparse GP: budget = 0: …").
        let named = |k: &str| {
            [
                format!("{k} ="),
                format!("{k}["),
                format!("{k}:"),
                format!("`{k}`"),
            ]
            .iter()
            .any(|p| message.contains(p.as_str()))
        };
        let field = set_field_of(&message)
            .filter(|f| self.table(section).is_some_and(|t| t.contains_key(f)))
            .or_else(|| {
                self.table(section)
                    .and_then(|t| t.keys().find(|k| named(k)).cloned())
            })
            .or_else(|| field_of(&message));
        // Point at the field's own line when the message names one and the section has it.
        let offset = field
            .as_deref()
            .and_then(|f| self.find_key(start, f))
            .unwrap_or(start);
        let set = self.override_of(section, field.as_deref());
        ConfigError {
            set: set.cloned(),
            ..ConfigError::at(
                self.path.display().to_string(),
                line_col(&self.text, offset),
                message,
            )
        }
    }

    /// The last `--set` that gave `section.field` (or a value inside it, or the whole
    /// section) its value; with no field, one that gave the whole section.
    fn override_of(&self, section: &str, field: Option<&str>) -> Option<&String> {
        self.overrides.iter().rev().find(|a| {
            let key = a.split_once('=').map_or(a.as_str(), |(k, _)| k).trim();
            let mut parts = key.split('.');
            parts.next() == Some(section)
                && match parts.next() {
                    None => true,
                    Some(f) => field == Some(f),
                }
        })
    }

    /// Deserializes `value` (read from `section`), locating an error at the value of the field
    /// it concerns: the message names the field's path (`q`, `domain[1].lower`), says what was
    /// given and what is expected, and the line and column are those of the field's value (its
    /// first line for a nested one). `skip` leading path segments are dropped (an externally
    /// tagged type's name); `context` starts the message (`[policy] type "lqr"`).
    pub fn deserialize_located<T: DeserializeOwned>(
        &self,
        section: &str,
        value: Value,
        context: &str,
        skip: usize,
    ) -> Result<T, ConfigError> {
        serde_path_to_error::deserialize(value).map_err(
            |e: serde_path_to_error::Error<toml::de::Error>| {
                let mut path = String::new();
                let mut top: Option<String> = None;
                for seg in e.path().iter().skip(skip) {
                    use serde_path_to_error::Segment;
                    match seg {
                        Segment::Seq { index } => path.push_str(&format!("[{index}]")),
                        Segment::Map { key } | Segment::Enum { variant: key } => {
                            if top.is_none() {
                                top = Some(key.clone());
                            }
                            if !path.is_empty() {
                                path.push('.');
                            }
                            path.push_str(key);
                        }
                        Segment::Unknown => {}
                    }
                }
                let inner = e.into_inner();
                let first = inner
                    .message()
                    .lines()
                    .map(str::trim)
                    .find(|l| !l.is_empty())
                    .unwrap_or("")
                    .to_string();
                let msg = with_hint(&first);
                // serde's own "unknown field"/"missing field" name the field already.
                let message = if path.is_empty()
                    || msg.contains("unknown field")
                    || msg.contains("missing field")
                {
                    format!("{context}: {msg}")
                } else {
                    format!("{context} `{path}`: {msg}")
                };
                let mut err = self.error(section, message);
                if let Some(key) = top.filter(|_| !msg.contains("unknown field")) {
                    // The value at fault is the command line's when a --set gave it.
                    err.set = self.override_of(section, Some(&key)).cloned();
                    match self.value_offset(section, &key) {
                        Some(off) if err.set.is_none() => {
                            (err.line, err.column) = line_col(&self.text, off);
                        }
                        _ => {}
                    }
                }
                err
            },
        )
    }

    /// Byte offset of the value of `key = value` in `section` (after `=` and spaces).
    fn value_offset(&self, section: &str, key: &str) -> Option<usize> {
        let start = self
            .spans
            .iter()
            .find(|(k, _)| k == section)
            .map(|(_, s)| s.start)?;
        let k = self.find_key(start, key)?;
        let rest = &self.text[k..];
        let eq = rest.find('=')?;
        let after = &rest[eq + 1..];
        Some(k + eq + 1 + (after.len() - after.trim_start().len()))
    }

    /// Byte offset of `key = …` inside the section starting at `start` (before the next header).
    fn find_key(&self, start: usize, key: &str) -> Option<usize> {
        let mut offset = start;
        for (i, line) in self.text[start..].split_inclusive('\n').enumerate() {
            let trimmed = line.trim_start();
            if i > 0 && trimmed.starts_with('[') && !trimmed.starts_with("[[") {
                return None; // next section
            }
            if let Some(rest) = trimmed.strip_prefix(key) {
                if rest.trim_start().starts_with('=') {
                    return Some(offset + (line.len() - trimmed.len()));
                }
            }
            offset += line.len();
        }
        None
    }

    /// The section's table, if present.
    pub fn table(&self, section: &str) -> Option<&Table> {
        self.root.get(section).and_then(Value::as_table)
    }

    /// A top-level value (e.g. `plugins`).
    pub fn value(&self, key: &str) -> Option<&Value> {
        self.root.get(key)
    }

    /// Whether a section is present.
    pub fn has(&self, section: &str) -> bool {
        self.root.contains_key(section)
    }

    /// Deserializes a whole section (missing: the type's default).
    pub fn section<T: DeserializeOwned + Default>(&self, section: &str) -> Result<T, ConfigError> {
        match self.root.get(section) {
            None => Ok(T::default()),
            Some(v) => self.deserialize_located(section, v.clone(), &format!("[{section}]"), 0),
        }
    }

    /// Deserializes a section that is present (call [`Self::has`] first).
    pub fn section_required<T: DeserializeOwned>(&self, section: &str) -> Result<T, ConfigError> {
        let v = self
            .root
            .get(section)
            .cloned()
            .unwrap_or(Value::Table(Table::new()));
        self.deserialize_located(section, v, &format!("[{section}]"), 0)
    }

    /// A role section `{ type = "...", ... }`: its type and the remaining parameters.
    pub fn role(&self, section: &str) -> Result<Option<(String, Table)>, ConfigError> {
        let Some(v) = self.root.get(section) else {
            return Ok(None);
        };
        let Some(t) = v.as_table() else {
            return Err(self.error(
                section,
                format!("[{section}] must be a table with a `type` key"),
            ));
        };
        self.split_type(section, t).map(Some)
    }

    /// A role that may be given several times: one `[section]` table or an array of tables
    /// (`[[section]]`), each `{ type = "...", ... }`. Empty when the section is absent.
    pub fn roles(&self, section: &str) -> Result<Vec<(String, Table)>, ConfigError> {
        match self.root.get(section) {
            None => Ok(Vec::new()),
            Some(Value::Table(t)) => Ok(vec![self.split_type(section, t)?]),
            Some(Value::Array(items)) => items
                .iter()
                .map(|v| match v.as_table() {
                    Some(t) => self.split_type(section, t),
                    None => Err(self.error(
                        section,
                        format!("[[{section}]] entries must be tables with a `type` key"),
                    )),
                })
                .collect(),
            Some(_) => Err(self.error(
                section,
                format!("[{section}] must be a table (or [[{section}]] tables) with a `type` key"),
            )),
        }
    }

    fn split_type(&self, section: &str, t: &Table) -> Result<(String, Table), ConfigError> {
        let mut t = t.clone();
        match t.remove("type") {
            Some(Value::String(s)) => Ok((s, t)),
            Some(other) => Err(self.error(
                section,
                format!("[{section}] type = {other}: expected a string"),
            )),
            None => Err(self.error(section, format!("[{section}] needs `type = \"...\"`"))),
        }
    }

    /// Deserializes role parameters, naming the section and type in errors.
    pub fn params<T: DeserializeOwned>(
        &self,
        section: &str,
        kind: &str,
        table: &Table,
    ) -> Result<T, ConfigError> {
        Value::Table(table.clone())
            .try_into()
            .map_err(|e: toml::de::Error| {
                self.error(
                    section,
                    format!("[{section}] type \"{kind}\": {}", with_hint(e.message())),
                )
            })
    }

    /// A path given in the file, resolved against the file's folder.
    pub fn resolve(&self, p: &str) -> PathBuf {
        let p = Path::new(p);
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            self.path.parent().unwrap_or(Path::new(".")).join(p)
        }
    }
}
