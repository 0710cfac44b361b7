//! The scene file format: TOML read through serde, then each section checked and built
//! (render settings, camera, materials, objects) into a [`Description`]. Every error names
//! the file, the line and column, and the field. The format is documented field by field in
//! `scenes/README.md`.

use std::collections::BTreeMap;
use std::path::Path;

use glam::{DVec3, Vec3};
use serde::Deserialize;
use toml::Spanned;

use super::check::{colour, finite3, float_in, int_in};
use super::diagnostics::{Ctx, SceneError, nearest, shown, with_suggestion};
use super::{Description, PlaneObj, RenderSettings, SphereObj, limits};
use crate::camera::Camera;
use crate::material::{Fresnel, GaussianLobe, Material};
use crate::sampler::{Filter, FilterKind, SamplerKind};

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileDef {
    render: Option<Spanned<RenderDef>>,
    camera: Option<Spanned<CameraDef>>,
    background: Option<Spanned<[f64; 3]>>,
    #[serde(default)]
    materials: BTreeMap<String, Spanned<MaterialDef>>,
    #[serde(default)]
    sphere: Vec<Spanned<SphereDef>>,
    #[serde(default)]
    plane: Vec<Spanned<PlaneDef>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RenderDef {
    width: Option<Spanned<i64>>,
    height: Option<Spanned<i64>>,
    spp: Option<Spanned<i64>>,
    max_depth: Option<Spanned<i64>>,
    seed: Option<Spanned<i64>>,
    exposure: Option<Spanned<f64>>,
    sampler: Option<Spanned<String>>,
    filter: Option<Spanned<String>>,
    filter_radius: Option<Spanned<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraDef {
    eye: Spanned<[f64; 3]>,
    look_at: Option<Spanned<[f64; 3]>>,
    direction: Option<Spanned<[f64; 3]>>,
    up: Option<Spanned<[f64; 3]>>,
    fov: Spanned<f64>,
    near: Option<Spanned<f64>>,
}

/// Internally tagged, so its fields cannot carry spans (serde buffers them); errors in a
/// material point at its table.
#[derive(Deserialize)]
#[serde(tag = "type", rename_all = "lowercase", deny_unknown_fields)]
enum MaterialDef {
    Diffuse {
        albedo: [f64; 3],
    },
    Glossy {
        albedo: [f64; 3],
        sigma: f64,
    },
    Mirror {
        reflectance: [f64; 3],
    },
    Glass {
        ior: f64,
        tint: Option<[f64; 3]>,
        fresnel: Option<String>,
    },
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SphereDef {
    centre: Spanned<[f64; 3]>,
    radius: Spanned<f64>,
    material: Spanned<String>,
    emission: Option<Spanned<[f64; 3]>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PlaneDef {
    point: Spanned<[f64; 3]>,
    normal: Spanned<[f64; 3]>,
    material: Spanned<String>,
    /// Accepted only to say clearly that planes cannot emit.
    emission: Option<Spanned<[f64; 3]>>,
}

/// Reads a scene file (at most [`limits::MAX_FILE_BYTES`]) and parses it.
pub(super) fn load(path: &Path) -> Result<Description, SceneError> {
    let file = path.display().to_string();
    let fail = |message: String| SceneError {
        file: file.clone(),
        at: None,
        message,
    };
    let meta = std::fs::metadata(path).map_err(|e| fail(format!("cannot read: {e}")))?;
    if meta.is_dir() {
        return Err(fail("is a directory, not a scene file".into()));
    }
    // Read at most one byte past the limit: the file may be a pipe or a device whose size
    // the metadata does not tell.
    let mut bytes = Vec::new();
    {
        use std::io::Read;
        let f = std::fs::File::open(path).map_err(|e| fail(format!("cannot read: {e}")))?;
        f.take(limits::MAX_FILE_BYTES + 1)
            .read_to_end(&mut bytes)
            .map_err(|e| fail(format!("cannot read: {e}")))?;
    }
    if bytes.len() as u64 > limits::MAX_FILE_BYTES {
        return Err(fail(format!(
            "is more than the limit of {} bytes ({} MiB)",
            limits::MAX_FILE_BYTES,
            limits::MAX_FILE_BYTES >> 20
        )));
    }
    let src = String::from_utf8(bytes).map_err(|e| {
        fail(format!(
            "is not UTF-8 text (invalid byte at offset {})",
            e.utf8_error().valid_up_to()
        ))
    })?;
    parse(&src, &file)
}

/// Parses and checks scene text; `file` names it in messages.
pub(super) fn parse(src: &str, file: &str) -> Result<Description, SceneError> {
    let ctx = Ctx { file, src };
    let def: FileDef = match toml::from_str(src) {
        Ok(d) => d,
        Err(e) => {
            let message = with_suggestion(e.message());
            return match e.span() {
                Some(span) => ctx.err(span, message),
                None => ctx.err_here(message),
            };
        }
    };
    let render = render_settings(&ctx, def.render.as_ref())?;
    let camera = camera(&ctx, def.camera.as_ref(), &render)?;
    let background = match &def.background {
        Some(b) => colour(&ctx, b, "background", None)?,
        None => Vec3::ZERO,
    };
    let (materials, material_names) = materials(&ctx, &def.materials)?;
    let total = def.sphere.len() + def.plane.len();
    if total > limits::MAX_PRIMITIVES {
        return ctx.err_here(format!(
            "{total} spheres and planes exceed the limit of {}",
            limits::MAX_PRIMITIVES
        ));
    }
    if total == 0 {
        return ctx.err_here("the scene has no [[sphere]] and no [[plane]]".into());
    }
    let names = Names(&material_names);
    let spheres = def
        .sphere
        .iter()
        .enumerate()
        .map(|(i, s)| sphere(&ctx, &names, i, s.get_ref()))
        .collect::<Result<_, _>>()?;
    let planes = def
        .plane
        .iter()
        .enumerate()
        .map(|(j, p)| plane(&ctx, &names, j, p.get_ref()))
        .collect::<Result<_, _>>()?;
    Ok(Description {
        file: file.to_string(),
        render,
        camera,
        background,
        materials,
        material_names,
        spheres,
        planes,
    })
}

/// `[render]`.
fn render_settings(
    ctx: &Ctx,
    def: Option<&Spanned<RenderDef>>,
) -> Result<RenderSettings, SceneError> {
    let mut render = RenderSettings::default();
    let Some(r) = def else {
        return Ok(render);
    };
    let r = r.get_ref();
    let side = |v, field| int_in(ctx, v, field, 1, limits::MAX_SIDE as i64).map(|x| x as u32);
    if let Some(v) = &r.width {
        render.width = side(v, "render.width")?;
    }
    if let Some(v) = &r.height {
        render.height = side(v, "render.height")?;
    }
    if let Some(v) = &r.spp {
        render.spp = int_in(ctx, v, "render.spp", 1, limits::MAX_SPP as i64)? as u32;
    }
    if let Some(v) = &r.max_depth {
        render.max_depth = int_in(ctx, v, "render.max_depth", 1, limits::MAX_DEPTH as i64)? as u32;
    }
    if let Some(v) = &r.seed {
        render.seed = int_in(ctx, v, "render.seed", 0, i64::MAX)? as u64;
    }
    if let Some(v) = &r.exposure {
        let max = limits::MAX_EXPOSURE;
        render.exposure = float_in(ctx, v, "render.exposure", -max, max, false)? as f32;
    }
    if let Some(v) = &r.sampler {
        render.sampler = named(ctx, v, "render.sampler", SamplerKind::parse, &SAMPLER_NAMES)?;
    }
    let kind = match &r.filter {
        Some(v) => named(ctx, v, "render.filter", FilterKind::parse, &FILTER_NAMES)?,
        None => FilterKind::Box,
    };
    let radius = match &r.filter_radius {
        Some(v) => Some(float_in(
            ctx,
            v,
            "render.filter_radius",
            0.0,
            limits::MAX_FILTER_RADIUS,
            true,
        )? as f32),
        None => None,
    };
    render.filter = Filter::new(kind, radius);
    let pixels = render.width as u64 * render.height as u64;
    if pixels > limits::MAX_PIXELS {
        return ctx.err_here(format!(
            "render.width × render.height = {pixels} pixels exceeds the limit of {}",
            limits::MAX_PIXELS
        ));
    }
    Ok(render)
}

const SAMPLER_NAMES: [&str; 3] = ["independent", "stratified", "sobol"];
const FILTER_NAMES: [&str; 3] = ["box", "tent", "gaussian"];

/// One of the names a string field takes.
fn named<T>(
    ctx: &Ctx,
    v: &Spanned<String>,
    field: &str,
    parse: fn(&str) -> Option<T>,
    names: &[&str],
) -> Result<T, SceneError> {
    parse(v.get_ref()).map_or_else(
        || {
            ctx.err(
                v.span(),
                format!(
                    "{field} must be one of {}, got {:?}",
                    names.join(", "),
                    v.get_ref()
                ),
            )
        },
        Ok,
    )
}

/// `[camera]`, for an image of the size `render` gives.
fn camera(
    ctx: &Ctx,
    def: Option<&Spanned<CameraDef>>,
    render: &RenderSettings,
) -> Result<Camera, SceneError> {
    let Some(cam) = def else {
        return ctx.err_here("missing [camera] table (eye, look_at or direction, fov)".into());
    };
    let c = cam.get_ref();
    let eye = finite3(ctx, &c.eye, "camera.eye")?;
    let forward = view_direction(ctx, cam, eye)?;
    let up = up_vector(ctx, cam, forward)?;
    let fov = float_in(ctx, &c.fov, "camera.fov", 0.0, 179.0, true)?;
    let near = match &c.near {
        Some(n) => float_in(ctx, n, "camera.near", 0.0, limits::MAX_COORD, false)?,
        None => 0.0,
    };
    Ok(Camera::new(
        eye,
        forward,
        up,
        fov,
        near,
        render.width,
        render.height,
    ))
}

/// `camera.look_at` (less the eye) or `camera.direction`: exactly one, not degenerate.
fn view_direction(ctx: &Ctx, cam: &Spanned<CameraDef>, eye: DVec3) -> Result<DVec3, SceneError> {
    let c = cam.get_ref();
    match (&c.look_at, &c.direction) {
        (Some(_), Some(d)) => ctx.err(
            d.span(),
            "camera: give either look_at or direction, not both".into(),
        ),
        (Some(t), None) => {
            let t3 = finite3(ctx, t, "camera.look_at")?;
            if (t3 - eye).length() <= 1e-9 * (1.0 + eye.length()) {
                return ctx.err(
                    t.span(),
                    "camera.look_at must differ from camera.eye".into(),
                );
            }
            Ok(t3 - eye)
        }
        (None, Some(d)) => {
            let d3 = finite3(ctx, d, "camera.direction")?;
            if d3.length() == 0.0 {
                return ctx.err(d.span(), "camera.direction must not be zero".into());
            }
            Ok(d3)
        }
        (None, None) => ctx.err(cam.span(), "camera needs look_at or direction".into()),
    }
}

/// `camera.up`, or +y: not zero and not parallel to the view direction.
fn up_vector(ctx: &Ctx, cam: &Spanned<CameraDef>, forward: DVec3) -> Result<DVec3, SceneError> {
    let Some(u) = &cam.get_ref().up else {
        if forward.normalize().cross(DVec3::Y).length() < 1e-6 {
            return ctx.err(
                cam.span(),
                "camera looks straight along the y axis, so the default up = [0, 1, 0] \
                 is parallel to it; give camera.up"
                    .into(),
            );
        }
        return Ok(DVec3::Y);
    };
    let u3 = finite3(ctx, u, "camera.up")?;
    if u3.length() == 0.0 {
        return ctx.err(u.span(), "camera.up must not be zero".into());
    }
    if forward.normalize().cross(u3.normalize()).length() < 1e-6 {
        return ctx.err(
            u.span(),
            "camera.up is parallel to the view direction; choose an up vector that is not".into(),
        );
    }
    Ok(u3)
}

/// `[materials.NAME]`, in name order: the materials and their names.
fn materials(
    ctx: &Ctx,
    defs: &BTreeMap<String, Spanned<MaterialDef>>,
) -> Result<(Vec<Material>, Vec<String>), SceneError> {
    if defs.len() > limits::MAX_MATERIALS {
        return ctx.err_here(format!(
            "{} materials exceed the limit of {}",
            defs.len(),
            limits::MAX_MATERIALS
        ));
    }
    let mut materials = Vec::with_capacity(defs.len());
    for (name, m) in defs {
        materials.push(material(ctx, name, m)?);
    }
    Ok((materials, defs.keys().cloned().collect()))
}

/// One material. Its fields carry no spans (see [`MaterialDef`]): errors point at its table.
fn material(ctx: &Ctx, name: &str, m: &Spanned<MaterialDef>) -> Result<Material, SceneError> {
    let field = |f: &str| format!("materials.{name}.{f}");
    let at = |v: f64| Spanned::new(m.span(), v);
    let rgb =
        |v: &[f64; 3], f: &str| colour(ctx, &Spanned::new(m.span(), *v), &field(f), Some(1.0));
    Ok(match m.get_ref() {
        MaterialDef::Diffuse { albedo } => Material::Diffuse {
            albedo: rgb(albedo, "albedo")?,
        },
        MaterialDef::Glossy { albedo, sigma } => {
            let s = float_in(ctx, &at(*sigma), &field("sigma"), 0.0, 90.0, true)?;
            if s < 1e-3 {
                return ctx.err(
                    m.span(),
                    format!(
                        "{} must be >= 0.001 degrees (use a mirror for a perfect reflector), \
                         got {s}",
                        field("sigma")
                    ),
                );
            }
            Material::Glossy {
                albedo: rgb(albedo, "albedo")?,
                lobe: GaussianLobe::new((s as f32).to_radians()),
            }
        }
        MaterialDef::Mirror { reflectance } => Material::Mirror {
            reflectance: rgb(reflectance, "reflectance")?,
        },
        MaterialDef::Glass { ior, tint, fresnel } => Material::Glass {
            ior: float_in(ctx, &at(*ior), &field("ior"), 1.0, 4.0, false)? as f32,
            tint: match tint {
                Some(t) => rgb(t, "tint")?,
                None => Vec3::ONE,
            },
            fresnel: match fresnel.as_deref() {
                None | Some("exact") => Fresnel::Exact,
                Some("schlick") => Fresnel::Schlick,
                Some(other) => {
                    return ctx.err(
                        m.span(),
                        format!(
                            "{} must be \"exact\" or \"schlick\", got {other:?}",
                            field("fresnel")
                        ),
                    );
                }
            },
        },
    })
}

/// The materials' names, for objects to refer to.
struct Names<'a>(&'a [String]);

impl Names<'_> {
    /// The index of the material `what.material` names, or an error with a suggestion.
    fn find(&self, ctx: &Ctx, m: &Spanned<String>, what: &str) -> Result<usize, SceneError> {
        let name = m.get_ref();
        if let Some(i) = self.0.iter().position(|n| n == name) {
            return Ok(i);
        }
        let names: Vec<&str> = self.0.iter().map(String::as_str).collect();
        let hint = match nearest(name, &names) {
            Some(b) => format!("; did you mean `{b}`?"),
            None if names.is_empty() => "; the file defines no [materials]".into(),
            None => format!("; defined: {}", names.join(", ")),
        };
        ctx.err(
            m.span(),
            format!("{what}.material `{}` is not defined{hint}", shown(name)),
        )
    }
}

/// `[[sphere]]` number `i`.
fn sphere(ctx: &Ctx, names: &Names, i: usize, d: &SphereDef) -> Result<SphereObj, SceneError> {
    let what = format!("sphere[{i}]");
    let centre = finite3(ctx, &d.centre, &format!("{what}.centre"))?;
    let radius = *d.radius.get_ref();
    if !(radius.is_finite() && radius > 0.0) {
        return ctx.err(
            d.radius.span(),
            format!("{what}.radius must be > 0, got {radius}"),
        );
    }
    if radius > limits::MAX_COORD {
        return ctx.err(
            d.radius.span(),
            format!(
                "{what}.radius {radius} exceeds the limit of {:e}",
                limits::MAX_COORD
            ),
        );
    }
    let material = names.find(ctx, &d.material, &what)?;
    let emission = match &d.emission {
        Some(e) => colour(ctx, e, &format!("{what}.emission"), None)?,
        None => Vec3::ZERO,
    };
    Ok(SphereObj {
        centre,
        radius,
        material,
        emission,
    })
}

/// `[[plane]]` number `j`.
fn plane(ctx: &Ctx, names: &Names, j: usize, d: &PlaneDef) -> Result<PlaneObj, SceneError> {
    let what = format!("plane[{j}]");
    if let Some(e) = &d.emission {
        return ctx.err(
            e.span(),
            format!(
                "{what}.emission: planes cannot emit light (an infinite emitter has no finite \
                 power); emission is supported on spheres"
            ),
        );
    }
    let point = finite3(ctx, &d.point, &format!("{what}.point"))?;
    let n = finite3(ctx, &d.normal, &format!("{what}.normal"))?;
    if n.length() < 1e-12 {
        return ctx.err(
            d.normal.span(),
            format!("{what}.normal must not be zero, got {:?}", n.to_array()),
        );
    }
    let material = names.find(ctx, &d.material, &what)?;
    Ok(PlaneObj {
        point,
        normal: n.normalize(),
        material,
    })
}
