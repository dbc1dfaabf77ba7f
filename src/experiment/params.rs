//! Checks of role parameters shared by the built-in specs and the plugin glue: vector lengths,
//! finiteness, optional vectors that default to zeros.

use kle3_core::Vector;

use super::file::ConfigError;
use super::registry::BuildContext;

/// `v` has `n` finite numbers, or an error naming `[section] field`.
pub fn check_len(
    ctx: &BuildContext<'_>,
    field: &str,
    v: &[f64],
    n: usize,
) -> Result<(), ConfigError> {
    if v.len() != n {
        return Err(ctx.error(format!("{field}: {} numbers given, expected {n}", v.len())));
    }
    if let Some(x) = v.iter().find(|x| !x.is_finite()) {
        return Err(ctx.error(format!("{field}: {x} is not finite")));
    }
    Ok(())
}

/// A list of component names that is not empty and names none twice (a learner's inputs, a
/// measurement's components): `["wx", "wx"]` was accepted, and the error then came from a
/// length elsewhere; `[]` from the learner ("input/output dimension = 10/0").
pub fn distinct_names(
    ctx: &BuildContext<'_>,
    field: &str,
    names: &[String],
) -> Result<(), ConfigError> {
    if names.is_empty() {
        return Err(ctx.error(format!("{field} = []: expected at least one name")));
    }
    match twice(field, names) {
        Some(m) => Err(ctx.error(m)),
        None => Ok(()),
    }
}

/// The first name of `names` given twice, as "`field`: `n` is given twice (`field[j]` and
/// `field[i]`); expected each name once" (a learner's inputs, a GP file's names).
pub fn twice(field: &str, names: &[String]) -> Option<String> {
    first_repeat(names).map(|(j, i)| {
        format!(
            "{field}: `{}` is given twice ({field}[{j}] and {field}[{i}]); expected each name once",
            names[i]
        )
    })
}

/// The first (earlier, later) indices of a value that occurs twice.
pub fn first_repeat<T: PartialEq>(items: &[T]) -> Option<(usize, usize)> {
    items
        .iter()
        .enumerate()
        .find_map(|(i, x)| items[..i].iter().position(|y| y == x).map(|j| (j, i)))
}

/// An optional vector field of length `n` (zeros when absent).
pub fn vector_or_zeros(
    ctx: &BuildContext<'_>,
    field: &str,
    v: Option<&[f64]>,
    n: usize,
) -> Result<Vector, ConfigError> {
    match v {
        None => Ok(Vector::zeros(n)),
        Some(v) => {
            check_len(ctx, field, v, n)?;
            Ok(Vector::from_column_slice(v))
        }
    }
}

/// The optional `initial_state` of a plant (zeros when absent; also checks it is finite).
pub fn initial(ctx: &BuildContext<'_>, v: Option<&[f64]>, n: usize) -> Result<Vector, ConfigError> {
    vector_or_zeros(ctx, "initial_state", v, n)
}

/// "`name` is not a state or control of the world", with the closest name and the list.
pub fn unknown_component(
    ctx: &BuildContext<'_>,
    field: &str,
    name: &str,
    dims: &kle3_core::Dims,
) -> ConfigError {
    let all: Vec<&str> = dims
        .state_names
        .iter()
        .chain(dims.control_names.iter())
        .map(String::as_str)
        .collect();
    let hint = kle3_core::explore::closest(name, all.iter().copied())
        .map(|c| format!(" (did you mean `{c}`?)"))
        .unwrap_or_default();
    ctx.error(format!(
        "{field}: `{name}` is not a state or control of the world{hint}; expected one of {}",
        all.join(", ")
    ))
}

/// The index of the state called `name`.
pub fn state_index(
    ctx: &BuildContext<'_>,
    field: &str,
    name: &str,
    dims: &kle3_core::Dims,
) -> Result<usize, ConfigError> {
    dims.state_names
        .iter()
        .position(|s| s == name)
        .ok_or_else(|| unknown_component(ctx, field, name, dims))
}

/// A noise amplitude is finite and ≥ 0.
pub fn check_noise(ctx: &BuildContext<'_>, noise: f64) -> Result<(), ConfigError> {
    if noise.is_finite() && noise >= 0.0 {
        Ok(())
    } else {
        Err(ctx.error(format!(
            "noise = {noise}: expected a finite amplitude ≥ 0 (of the uniform noise U[−a, a])"
        )))
    }
}

/// The world a model-only plant type is built from (`[model] type = "<kind>"`), or the error
/// that the type is valid only for `[model]`.
pub fn model_only<'w>(
    ctx: &BuildContext<'_>,
    world: Option<&'w dyn kle3_core::Plant>,
    kind: &str,
    why: &str,
) -> Result<&'w dyn kle3_core::Plant, ConfigError> {
    world.ok_or_else(|| {
        ctx.error(format!(
            "type \"{kind}\" is only valid for [model] ({why}), not [{}]",
            ctx.section
        ))
    })
}
