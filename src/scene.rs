//! Scene files: TOML in, a validated [`Scene`] out, or an error that names the file, the
//! line and column, and the field. The format is documented field by field in
//! `scenes/README.md`.

use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;

use glam::{DVec3, Vec3};
use neumann_kernels::{Geometry, Prim};
use serde::Deserialize;
use toml::Spanned;

use crate::camera::Camera;
use crate::light::Lights;
use crate::material::{GaussianLobe, Material};

/// Limits on what a scene may ask for; each breach is an error naming the limit.
pub mod limits {
    /// Largest scene file read, in bytes. The TOML parser builds a document tree of up to
    /// ~50 bytes per byte of dense input before validation, so this also bounds the loader's
    /// memory (measured: tests/loader_memory.rs).
    pub const MAX_FILE_BYTES: u64 = 16 << 20;
    /// Largest image side, in pixels.
    pub const MAX_SIDE: u32 = 16_384;
    /// Largest image, in pixels.
    pub const MAX_PIXELS: u64 = 1 << 26;
    /// Most samples per pixel.
    pub const MAX_SPP: u32 = 1 << 24;
    /// Longest path, in segments.
    pub const MAX_DEPTH: u32 = 1024;
    /// Most spheres plus planes.
    pub const MAX_PRIMITIVES: usize = 1 << 20;
    /// Most materials.
    pub const MAX_MATERIALS: usize = 1 << 16;
    /// Largest magnitude of any coordinate or radius.
    pub const MAX_COORD: f64 = 1e7;
    /// Largest magnitude of a PNG exposure, in stops.
    pub const MAX_EXPOSURE: f64 = 64.0;
    /// Most worker threads.
    pub const MAX_THREADS: usize = 1024;
}

/// An error in a scene file: where it is and what is wrong.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneError {
    pub file: String,
    /// 1-based line and column, when the error has a place in the file.
    pub at: Option<(usize, usize)>,
    pub message: String,
}

impl fmt::Display for SceneError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.at {
            Some((line, col)) => write!(f, "{}:{line}:{col}: {}", self.file, self.message),
            None => write!(f, "{}: {}", self.file, self.message),
        }
    }
}

impl std::error::Error for SceneError {}

/// Render settings a scene file may set; the command line overrides them.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderSettings {
    pub width: u32,
    pub height: u32,
    pub spp: u32,
    /// Longest path, counted in segments (1 = the camera sees an emitter directly).
    pub max_depth: u32,
    pub seed: u64,
    /// Exposure of the PNG in stops (the EXR is always linear and unscaled).
    pub exposure: f32,
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings {
            width: 512,
            height: 384,
            spp: 64,
            max_depth: 16,
            seed: 1,
            exposure: 0.0,
        }
    }
}

/// A sphere as described (f64), with its material and emission.
#[derive(Clone, Debug, PartialEq)]
pub struct SphereObj {
    pub centre: DVec3,
    pub radius: f64,
    pub material: usize,
    /// Emitted radiance (both faces); zero for a sphere that does not emit.
    pub emission: Vec3,
}

/// A plane as described (f64), with its material.
#[derive(Clone, Debug, PartialEq)]
pub struct PlaneObj {
    pub point: DVec3,
    /// Unit normal.
    pub normal: DVec3,
    pub material: usize,
}

/// A validated scene.
#[derive(Clone, Debug)]
pub struct Scene {
    /// The file it came from (for messages).
    pub file: String,
    pub render: RenderSettings,
    pub camera: Camera,
    /// Radiance of rays that leave the scene.
    pub background: Vec3,
    pub materials: Vec<Material>,
    pub material_names: Vec<String>,
    pub spheres: Vec<SphereObj>,
    pub planes: Vec<PlaneObj>,
    /// The spheres and planes for the intersection kernels (sphere i = id i, plane j =
    /// id spheres.len() + j).
    pub geometry: Geometry,
    pub lights: Lights,
    /// `1 / radius` of each sphere, in f32.
    pub inv_radius: Vec<f32>,
    /// Each light's offset-bound constants ([`Scene::light_point_err`]).
    pub(crate) light_err: Vec<LightErr>,
    /// The material index of each primitive id (spheres, then planes), for
    /// [`Scene::material_of`]: one load instead of decoding the id and reading the object.
    prim_material: Vec<usize>,
}

/// What the offset bound of a point `y` on a light needs of its sphere, kept once per
/// light: `OFFSET_EPS · scale` with `scale = (max|y| + k0) + k1` about the centre (`k0` the
/// centre's largest magnitude, `k1` the radius), or `max|y| + max|y − anchor|` for a huge
/// sphere anchored at its surface.
#[derive(Clone, Copy, Debug)]
pub(crate) struct LightErr {
    pub(crate) surface_anchor: bool,
    pub(crate) anchor: Vec3,
    pub(crate) k0: f32,
    pub(crate) k1: f32,
}

// ---- the file format (serde) ------------------------------------------------------------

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
    Diffuse { albedo: [f64; 3] },
    Glossy { albedo: [f64; 3], sigma: f64 },
    Mirror { reflectance: [f64; 3] },
    Glass { ior: f64, tint: Option<[f64; 3]> },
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

// ---- errors with places -------------------------------------------------------------------

struct Ctx<'a> {
    file: &'a str,
    src: &'a str,
}

impl Ctx<'_> {
    fn place(&self, offset: usize) -> (usize, usize) {
        let offset = offset.min(self.src.len());
        let before = &self.src[..offset];
        let line = before.matches('\n').count() + 1;
        let col = before.rfind('\n').map_or(offset, |i| offset - i - 1) + 1;
        (line, col)
    }

    fn err<T>(&self, span: std::ops::Range<usize>, message: String) -> Result<T, SceneError> {
        Err(SceneError {
            file: self.file.to_string(),
            at: Some(self.place(span.start)),
            message,
        })
    }

    fn err_here<T>(&self, message: String) -> Result<T, SceneError> {
        Err(SceneError {
            file: self.file.to_string(),
            at: None,
            message,
        })
    }
}

/// Edit distance, for "did you mean".
fn levenshtein(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    let mut cur = vec![0; b.len() + 1];
    for (i, ca) in a.chars().enumerate() {
        cur[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            cur[j + 1] = (prev[j] + (ca != cb) as usize)
                .min(prev[j + 1] + 1)
                .min(cur[j] + 1);
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    prev[b.len()]
}

/// The closest of `candidates` to `word`, if it is close enough to be a likely typo.
pub fn nearest<'a>(word: &str, candidates: &[&'a str]) -> Option<&'a str> {
    let limit = |c: &str| (c.len().max(word.len()) / 2).max(1);
    candidates
        .iter()
        // The distance is at least the difference in length: skip hopeless candidates
        // before the quadratic work (a hostile file may hold megabyte-long names).
        .filter(|c| c.len().abs_diff(word.len()) <= limit(c) && word.len() <= 256)
        .map(|c| (levenshtein(word, c), *c))
        .min()
        .filter(|&(d, c)| d <= limit(c))
        .map(|(_, c)| c)
}

/// A name for a message: long ones are cut, with their length.
fn shown(name: &str) -> String {
    if name.chars().count() <= 64 {
        name.to_string()
    } else {
        let head: String = name.chars().take(48).collect();
        format!("{head}… ({} characters)", name.chars().count())
    }
}

/// Names between backticks in a serde message ("unknown field `x`, expected one of `a`, `b`").
fn backticked(msg: &str) -> Vec<&str> {
    msg.split('`').skip(1).step_by(2).collect()
}

/// Adds "did you mean" to serde's unknown-field and unknown-variant messages.
fn with_suggestion(msg: &str) -> String {
    let first_line = msg.lines().next().unwrap_or(msg).trim_end();
    let first_line = if first_line.chars().count() > 300 {
        let head: String = first_line.chars().take(240).collect();
        format!("{head}… (message cut)")
    } else {
        first_line.to_string()
    };
    if first_line.starts_with("unknown field") || first_line.starts_with("unknown variant") {
        let names = backticked(&first_line);
        if let Some((word, rest)) = names.split_first()
            && let Some(best) = nearest(word, rest)
        {
            return format!("{first_line}; did you mean `{best}`?");
        }
    }
    first_line
}

// ---- validation -----------------------------------------------------------------------

fn finite3(ctx: &Ctx, v: &Spanned<[f64; 3]>, field: &str) -> Result<DVec3, SceneError> {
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
fn colour(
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

fn int_in(ctx: &Ctx, v: &Spanned<i64>, field: &str, lo: i64, hi: i64) -> Result<i64, SceneError> {
    let x = *v.get_ref();
    if x < lo || x > hi {
        return ctx.err(v.span(), format!("{field} must be in {lo}..={hi}, got {x}"));
    }
    Ok(x)
}

fn float_in(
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

impl Scene {
    /// Reads and validates a scene file.
    pub fn load(path: &Path) -> Result<Scene, SceneError> {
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
        // Read at most one byte past the limit: the file may be a pipe or a device whose
        // size the metadata does not tell.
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
        Scene::parse(&src, &file)
    }

    /// Parses and validates scene text; `file` names it in messages.
    pub fn parse(src: &str, file: &str) -> Result<Scene, SceneError> {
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
        build(&ctx, def)
    }
}

fn build(ctx: &Ctx, def: FileDef) -> Result<Scene, SceneError> {
    // Render settings.
    let mut render = RenderSettings::default();
    if let Some(r) = &def.render {
        let r = r.get_ref();
        if let Some(v) = &r.width {
            render.width = int_in(ctx, v, "render.width", 1, limits::MAX_SIDE as i64)? as u32;
        }
        if let Some(v) = &r.height {
            render.height = int_in(ctx, v, "render.height", 1, limits::MAX_SIDE as i64)? as u32;
        }
        if let Some(v) = &r.spp {
            render.spp = int_in(ctx, v, "render.spp", 1, limits::MAX_SPP as i64)? as u32;
        }
        if let Some(v) = &r.max_depth {
            render.max_depth =
                int_in(ctx, v, "render.max_depth", 1, limits::MAX_DEPTH as i64)? as u32;
        }
        if let Some(v) = &r.seed {
            render.seed = int_in(ctx, v, "render.seed", 0, i64::MAX)? as u64;
        }
        if let Some(v) = &r.exposure {
            render.exposure = float_in(
                ctx,
                v,
                "render.exposure",
                -limits::MAX_EXPOSURE,
                limits::MAX_EXPOSURE,
                false,
            )? as f32;
        }
        if render.width as u64 * render.height as u64 > limits::MAX_PIXELS {
            return ctx.err_here(format!(
                "render.width × render.height = {} pixels exceeds the limit of {}",
                render.width as u64 * render.height as u64,
                limits::MAX_PIXELS
            ));
        }
    }

    // Camera.
    let Some(cam) = &def.camera else {
        return ctx.err_here("missing [camera] table (eye, look_at or direction, fov)".into());
    };
    let c = cam.get_ref();
    let eye = finite3(ctx, &c.eye, "camera.eye")?;
    let forward = match (&c.look_at, &c.direction) {
        (Some(_), Some(d)) => {
            return ctx.err(
                d.span(),
                "camera: give either look_at or direction, not both".into(),
            );
        }
        (Some(t), None) => {
            let t3 = finite3(ctx, t, "camera.look_at")?;
            if (t3 - eye).length() <= 1e-9 * (1.0 + eye.length()) {
                return ctx.err(
                    t.span(),
                    "camera.look_at must differ from camera.eye".into(),
                );
            }
            t3 - eye
        }
        (None, Some(d)) => {
            let d3 = finite3(ctx, d, "camera.direction")?;
            if d3.length() == 0.0 {
                return ctx.err(d.span(), "camera.direction must not be zero".into());
            }
            d3
        }
        (None, None) => {
            return ctx.err(cam.span(), "camera needs look_at or direction".into());
        }
    };
    let up = match &c.up {
        Some(u) => {
            let u3 = finite3(ctx, u, "camera.up")?;
            if u3.length() == 0.0 {
                return ctx.err(u.span(), "camera.up must not be zero".into());
            }
            let s = forward.normalize().cross(u3.normalize()).length();
            if s < 1e-6 {
                return ctx.err(
                    u.span(),
                    "camera.up is parallel to the view direction; choose an up vector \
                     that is not"
                        .into(),
                );
            }
            u3
        }
        None => {
            let y = DVec3::Y;
            if forward.normalize().cross(y).length() < 1e-6 {
                return ctx.err(
                    cam.span(),
                    "camera looks straight along the y axis, so the default up = [0, 1, 0] \
                     is parallel to it; give camera.up"
                        .into(),
                );
            }
            y
        }
    };
    let fov = float_in(ctx, &c.fov, "camera.fov", 0.0, 179.0, true)?;
    let near = match &c.near {
        Some(n) => float_in(ctx, n, "camera.near", 0.0, limits::MAX_COORD, false)?,
        None => 0.0,
    };
    let camera = Camera::new(eye, forward, up, fov, near, render.width, render.height);

    let background = match &def.background {
        Some(b) => colour(ctx, b, "background", None)?,
        None => Vec3::ZERO,
    };

    // Materials.
    if def.materials.len() > limits::MAX_MATERIALS {
        return ctx.err_here(format!(
            "{} materials exceed the limit of {}",
            def.materials.len(),
            limits::MAX_MATERIALS
        ));
    }
    let mut materials = Vec::new();
    let mut material_names = Vec::new();
    for (name, m) in &def.materials {
        let field = |f: &str| format!("materials.{name}.{f}");
        let at = |v| Spanned::new(m.span(), v);
        let atf = |v| Spanned::new(m.span(), v);
        let mat = match m.get_ref() {
            MaterialDef::Diffuse { albedo } => Material::Diffuse {
                albedo: colour(ctx, &at(*albedo), &field("albedo"), Some(1.0))?,
            },
            MaterialDef::Glossy { albedo, sigma } => {
                let s = float_in(ctx, &atf(*sigma), &field("sigma"), 0.0, 90.0, true)?;
                if s < 1e-3 {
                    return ctx.err(
                        m.span(),
                        format!(
                            "{} must be >= 0.001 degrees (use a mirror for a perfect \
                             reflector), got {s}",
                            field("sigma")
                        ),
                    );
                }
                Material::Glossy {
                    albedo: colour(ctx, &at(*albedo), &field("albedo"), Some(1.0))?,
                    lobe: GaussianLobe::new((s as f32).to_radians()),
                }
            }
            MaterialDef::Mirror { reflectance } => Material::Mirror {
                reflectance: colour(ctx, &at(*reflectance), &field("reflectance"), Some(1.0))?,
            },
            MaterialDef::Glass { ior, tint } => Material::Glass {
                ior: float_in(ctx, &atf(*ior), &field("ior"), 1.0, 4.0, false)? as f32,
                tint: match tint {
                    Some(t) => colour(ctx, &at(*t), &field("tint"), Some(1.0))?,
                    None => Vec3::ONE,
                },
            },
        };
        materials.push(mat);
        material_names.push(name.clone());
    }
    let find_material = |m: &Spanned<String>, what: &str| -> Result<usize, SceneError> {
        let name = m.get_ref();
        match material_names.iter().position(|n| n == name) {
            Some(i) => Ok(i),
            None => {
                let names: Vec<&str> = material_names.iter().map(String::as_str).collect();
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
    };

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

    let mut spheres = Vec::with_capacity(def.sphere.len());
    for (i, s) in def.sphere.iter().enumerate() {
        let d = s.get_ref();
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
        let material = find_material(&d.material, &what)?;
        let emission = match &d.emission {
            Some(e) => colour(ctx, e, &format!("{what}.emission"), None)?,
            None => Vec3::ZERO,
        };
        spheres.push(SphereObj {
            centre,
            radius,
            material,
            emission,
        });
    }
    let mut planes = Vec::with_capacity(def.plane.len());
    for (j, p) in def.plane.iter().enumerate() {
        let d = p.get_ref();
        let what = format!("plane[{j}]");
        if let Some(e) = &d.emission {
            return ctx.err(
                e.span(),
                format!(
                    "{what}.emission: planes cannot emit light (an infinite emitter has no \
                     finite power); emission is supported on spheres"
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
        let material = find_material(&d.material, &what)?;
        planes.push(PlaneObj {
            point,
            normal: n.normalize(),
            material,
        });
    }

    // Geometry for the kernels. Huge spheres are anchored near the camera's first point.
    let hint = camera.start_point();
    let mut geometry = Geometry::new();
    for s in &spheres {
        geometry.push_sphere_f64(s.centre, s.radius, hint);
    }
    for p in &planes {
        geometry.push_plane(p.point.as_vec3(), p.normal.as_vec3());
    }
    let mut lights = Lights::new(&spheres);
    for j in 0..lights.len() {
        // Light inside an opaque light sphere is invisible to a camera outside it (glass
        // would let it out).
        let s = &spheres[lights.list[j].sphere];
        let opaque = !matches!(materials[s.material], Material::Glass { .. });
        lights.outward_only[j] = opaque && camera.starts_outside(s.centre, s.radius);
    }
    let inv_radius = spheres.iter().map(|s| (1.0 / s.radius) as f32).collect();
    let light_err = lights
        .list
        .iter()
        .map(|l| {
            let i = l.sphere;
            let anchor = geometry.spheres().anchor_point(i);
            LightErr {
                surface_anchor: matches!(
                    geometry.spheres().anchor(i),
                    neumann_kernels::Anchor::Surface
                ),
                anchor,
                k0: max_abs(anchor),
                k1: spheres[i].radius as f32,
            }
        })
        .collect();
    let prim_material = spheres
        .iter()
        .map(|s| s.material)
        .chain(planes.iter().map(|p| p.material))
        .collect();
    Ok(Scene {
        inv_radius,
        light_err,
        prim_material,
        file: ctx.file.to_string(),
        render,
        camera,
        background,
        materials,
        material_names,
        spheres,
        planes,
        geometry,
        lights,
    })
}

/// A surface point, refined onto the surface as described (in f64), with the bound on its
/// distance from the surface the kernels see.
#[derive(Clone, Copy, Debug)]
pub struct Surface {
    pub x: Vec3,
    /// Geometric unit normal (outward for spheres, as given for planes).
    pub n: Vec3,
    /// Offset along `n` that puts a point safely on one side of the surface as the
    /// kernels compute it (see [`Scene::surface`]).
    pub err: f32,
    /// The light the point lies on, if its sphere emits.
    pub light: Option<usize>,
}

/// Multiple of f32 epsilon in the offset bounds. The kernels' error in the constant term
/// `C` of a sphere for an origin at height `h` above it is about `2r·ε·(|o| + |c|)` (compact)
/// or `2r·ε·|o - p|` (anchored), against `C ≈ 2 r h`; planes lose about `ε·(|o| + |p|)` in
/// `n·(p - o)`. Eight times that keeps a ray's origin on its side of the surface with room
/// for the rounding of the offset itself.
const OFFSET_ULPS: f32 = 8.0;

/// The relative offset bound, `OFFSET_ULPS` ulps of 1 (what [`Scene::surface`] and
/// [`Scene::light_point_err`] multiply a point's scale by).
pub(crate) const OFFSET_EPS: f32 = f32::EPSILON * OFFSET_ULPS;

#[inline]
fn max_abs(v: Vec3) -> f32 {
    v.abs().max_element()
}

impl Scene {
    /// The hit of primitive `id` at `t` along `o + t d`: the point moved onto the exact
    /// surface (f64), its normal, and its offset bound.
    ///
    /// Always inlined, as is [`Material::sample`]: both sit in every integrator's
    /// per-vertex step, and when LLVM's budget for that step was exceeded (it was once,
    /// by larger light-sampling code) they became calls and PT on smallpt lost 30 %.
    #[inline(always)]
    pub fn surface(&self, id: u32, o: Vec3, d: Vec3, t: f32) -> Surface {
        let eps = OFFSET_EPS;
        let spheres = &self.geometry.spheres();
        match self.geometry.prim(id) {
            Prim::Sphere(i) => {
                // The kernels' t already puts o + t d within the offset bound of the
                // surface (near the anchor, for huge spheres: kernels/tests/precision.rs),
                // so the point is not reprojected; the normal needs no square root.
                let c = spheres.centre(i);
                let x = o + d * t;
                let n = (x - c) * self.inv_radius[i];
                let scale = match spheres.anchor(i) {
                    neumann_kernels::Anchor::Centre => max_abs(x) + max_abs(c) + spheres.radius(i),
                    neumann_kernels::Anchor::Surface => {
                        max_abs(x) + max_abs(x - spheres.anchor_point(i))
                    }
                };
                Surface {
                    x,
                    n,
                    err: eps * scale,
                    light: self.lights.of_sphere(i),
                }
            }
            Prim::Plane(j) => {
                let planes = &self.geometry.planes();
                let (p, n) = (planes.point(j), planes.normal(j));
                let x0 = o + d * t;
                let x = x0 - n * (x0 - p).dot(n);
                Surface {
                    x,
                    n,
                    err: eps * (max_abs(x) + max_abs(p)),
                    light: None,
                }
            }
        }
    }

    /// The offset bound of a point `y` on light `j` (for ending shadow rays before it).
    #[inline]
    pub fn light_point_err(&self, j: usize, y: Vec3) -> f32 {
        let e = &self.light_err[j];
        let scale = if e.surface_anchor {
            max_abs(y) + max_abs(y - e.anchor)
        } else {
            max_abs(y) + e.k0 + e.k1
        };
        OFFSET_EPS * scale
    }

    /// Material of primitive `id`.
    #[inline]
    pub fn material_of(&self, id: u32) -> &Material {
        &self.materials[self.prim_material[id as usize]]
    }

    /// A copy with a different image size (the camera's aspect follows).
    pub fn with_size(mut self, width: u32, height: u32) -> Scene {
        self.render.width = width;
        self.render.height = height;
        self.camera = self.camera.resized(width, height);
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const OK: &str = r#"
[render]
width = 8
height = 6

[camera]
eye = [0, 1, -5]
look_at = [0, 1, 0]
fov = 40

[materials.white]
type = "diffuse"
albedo = [0.8, 0.8, 0.8]

[[sphere]]
centre = [0, 1, 0]
radius = 1
material = "white"
emission = [1, 1, 1]

[[plane]]
point = [0, 0, 0]
normal = [0, 2, 0]
material = "white"
"#;

    fn err(src: &str) -> SceneError {
        Scene::parse(src, "x.toml").expect_err("an error")
    }

    #[test]
    fn a_valid_scene_loads() {
        let s = Scene::parse(OK, "x.toml").unwrap();
        assert_eq!((s.render.width, s.render.height), (8, 6));
        assert_eq!(s.spheres.len(), 1);
        assert_eq!(s.planes[0].normal, DVec3::Y, "normals are normalised");
        assert_eq!(s.lights.len(), 1);
        assert_eq!(s.geometry.len(), 2);
    }

    #[test]
    fn light_subpaths_leave_opaque_lights_outward_only_when_the_camera_is_outside() {
        let with = |camera: &str, material: &str| {
            let src = OK
                .replace("eye = [0, 1, -5]", camera)
                .replace(
                    "[materials.white]",
                    "[materials.glass]\ntype = \"glass\"\nior = 1.5\n\n[materials.white]",
                )
                .replace(
                    "radius = 1\nmaterial = \"white\"",
                    &format!("radius = 1\nmaterial = \"{material}\""),
                );
            Scene::parse(&src, "x.toml").unwrap().lights.outward_only[0]
        };
        assert!(with("eye = [0, 1, -5]", "white"));
        // Glass lets light sent inward out again.
        assert!(!with("eye = [0, 1, -5]", "glass"));
        // The camera inside the light sees its inner face.
        assert!(!with("eye = [0, 1, 0.5]", "white"));
        // The eye is outside, but primary rays start on a near plane inside the sphere.
        assert!(!with("eye = [0, 1, -5]\nnear = 4.5", "white"));
        assert!(with("eye = [0, 1, -5]\nnear = 3.9", "white"));
        // Off the view axis: the light at x = 1.8 reaches the near rectangle (half-width
        // 5 tan 20° · 4/3 = 2.4 at near = 5) away from its centre.
        let off_axis = |near: &str| {
            let src = OK
                .replace("centre = [0, 1, 0]", "centre = [1.8, 1, 0]")
                .replace(
                    "eye = [0, 1, -5]",
                    &format!("eye = [0, 1, -5]\nnear = {near}"),
                );
            Scene::parse(&src, "x.toml").unwrap().lights.outward_only[0]
        };
        assert!(!off_axis("5.0"));
        assert!(off_axis("3.5"));
    }

    #[test]
    fn errors_name_file_line_and_field() {
        let e = err(&OK.replace("radius = 1", "radius = -1"));
        assert_eq!(
            e.to_string(),
            "x.toml:17:10: sphere[0].radius must be > 0, got -1"
        );
        let e = err(&OK.replace("radius = 1", "radus = 1"));
        assert!(e.to_string().contains("did you mean `radius`?"), "{e}");
        assert_eq!(e.at.unwrap().0, 17);
        let e = err(&OK.replace("\"diffuse\"", "\"difuse\""));
        assert!(e.to_string().contains("did you mean `diffuse`?"), "{e}");
        let e = err(&OK.replace(
            "material = \"white\"\nemission",
            "material = \"whte\"\nemission",
        ));
        assert!(
            e.to_string()
                .contains("`whte` is not defined; did you mean `white`?"),
            "{e}"
        );
        let e = err(&OK.replace("normal = [0, 2, 0]", "normal = [0, 0, 0]"));
        assert!(
            e.to_string().contains("plane[0].normal must not be zero"),
            "{e}"
        );
        let e = err(&OK.replace("fov = 40", "fov = nan"));
        assert!(e.to_string().contains("camera.fov"), "{e}");
        let e = err(&OK.replace("centre = [0, 1, 0]", "centre = [0, inf, 0]"));
        assert!(
            e.to_string().contains("sphere[0].centre must be finite"),
            "{e}"
        );
        let e = err(&OK.replace("look_at = [0, 1, 0]", "look_at = [0, 1, 0]\nup = [0, 0, 3]"));
        assert!(
            e.to_string().contains("parallel to the view direction"),
            "{e}"
        );
        let e = err(&OK.replace(
            "normal = [0, 2, 0]",
            "normal = [0, 2, 0]\nemission = [1,1,1]",
        ));
        assert!(e.to_string().contains("planes cannot emit"), "{e}");
        let e = err(&OK.replace("width = 8", "width = 0"));
        assert!(
            e.to_string()
                .contains("render.width must be in 1..=16384, got 0"),
            "{e}"
        );
        let e = err("[camera\n");
        assert_eq!(e.at.unwrap().0, 1, "{e}");
    }
}
