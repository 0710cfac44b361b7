//! The checks every section of a scene file applies to its fields.

use glam::{DVec3, Vec3};
use toml::Spanned;

use super::diagnostics::{Ctx, SceneError};
use super::limits;

pub(super) fn finite3(ctx: &Ctx, v: &Spanned<[f64; 3]>, field: &str) -> Result<DVec3, SceneError> {
    let a = *v.get_ref();
    if let Some(x) = a.iter().find(|x| !x.is_finite()) {
        return ctx.err(v.span(), format!("{field} must be finite, got {x}"));
    }
    if let Some(x) = a.iter().find(|x| x.abs() > limits::MAX_COORD) {
        return ctx.err(
            v.span(),
            format!(
                "{field} component {x} exceeds the limit of {:e}",
                limits::MAX_COORD
            ),
        );
    }
    Ok(DVec3::from_array(a))
}

/// A non-negative RGB triple, at most `max` per channel if given (radiances are bounded only
/// by `finite3`'s [`limits::MAX_COORD`]).
pub(super) fn colour(
    ctx: &Ctx,
    v: &Spanned<[f64; 3]>,
    field: &str,
    max: Option<f64>,
) -> Result<Vec3, SceneError> {
    let c = finite3(ctx, v, field)?;
    if c.min_element() < 0.0 {
        return ctx.err(
            v.span(),
            format!(
                "{field} must be >= 0 in every channel, got {:?}",
                c.to_array()
            ),
        );
    }
    if let Some(max) = max.filter(|&m| c.max_element() > m) {
        return ctx.err(
            v.span(),
            format!(
                "{field} must be <= {max} in every channel, got {:?}",
                c.to_array()
            ),
        );
    }
    Ok(c.as_vec3())
}

pub(super) fn int_in(
    ctx: &Ctx,
    v: &Spanned<i64>,
    field: &str,
    lo: i64,
    hi: i64,
) -> Result<i64, SceneError> {
    let x = *v.get_ref();
    if x < lo || x > hi {
        return ctx.err(v.span(), format!("{field} must be in {lo}..={hi}, got {x}"));
    }
    Ok(x)
}

pub(super) fn float_in(
    ctx: &Ctx,
    v: &Spanned<f64>,
    field: &str,
    lo: f64,
    hi: f64,
    open_lo: bool,
) -> Result<f64, SceneError> {
    let x = *v.get_ref();
    let ok = x.is_finite() && (if open_lo { x > lo } else { x >= lo }) && x <= hi;
    if !ok {
        let cmp = if open_lo { ">" } else { ">=" };
        return ctx.err(
            v.span(),
            format!("{field} must be {cmp} {lo} and <= {hi}, got {x}"),
        );
    }
    Ok(x)
}
