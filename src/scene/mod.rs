//! A validated scene: what a scene file describes (camera, materials, spheres and planes, in
//! the file's f64) and what the renderer derives from it once (the kernels' geometry, the
//! lights, per-primitive tables). Built only from a checked description, so the two always
//! agree: the fields are private and read through methods.

mod check;
mod diagnostics;
mod format;
pub mod limits;
mod shading;

use std::path::Path;

use glam::{DVec3, Vec3};
use neumann_kernels::{Accel, Anchor, Geometry};

pub use self::diagnostics::{SceneError, nearest};
pub use self::shading::Hits;
use self::shading::PrimRecord;
use crate::bsdf::MaterialParams;
use crate::camera::Camera;
use crate::light::{Cut, LightDesc, Lights};
use crate::material::Material;
use crate::offset::PointErr;
use crate::sampler::{Filter, SamplerKind};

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
    pub sampler: SamplerKind,
    pub filter: Filter,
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
            sampler: SamplerKind::Independent,
            filter: Filter::default(),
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

/// A scene as the file describes it, checked field by field.
#[derive(Clone, Debug)]
struct Description {
    file: String,
    render: RenderSettings,
    camera: Camera,
    background: Vec3,
    materials: Vec<Material>,
    material_names: Vec<String>,
    spheres: Vec<SphereObj>,
    planes: Vec<PlaneObj>,
}

/// A validated scene.
#[derive(Clone, Debug)]
pub struct Scene {
    desc: Description,
    /// The spheres and planes for the intersection kernels (sphere i = id i, plane j =
    /// id spheres.len() + j).
    geometry: Geometry,
    lights: Lights,
    /// The offset-bound constants of each sphere.
    sphere_err: Vec<PointErr>,
    /// The material index of each primitive id (spheres, then planes), for
    /// [`Scene::material_of`]: one load instead of decoding the id and reading the object.
    prim_material: Vec<usize>,
    /// Each primitive and each material as shading in lanes gathers them.
    prims: Vec<PrimRecord>,
    material_params: Vec<MaterialParams>,
}

impl Scene {
    /// Reads and validates a scene file.
    pub fn load(path: &Path) -> Result<Scene, SceneError> {
        format::load(path).map(Scene::new)
    }

    /// Parses and validates scene text; `file` names it in messages.
    pub fn parse(src: &str, file: &str) -> Result<Scene, SceneError> {
        format::parse(src, file).map(Scene::new)
    }

    /// The scene of a description, with everything derived from it.
    fn new(desc: Description) -> Scene {
        // Huge spheres are anchored near the camera's first point.
        let hint = desc.camera.start_point();
        let mut geometry = Geometry::new();
        for s in &desc.spheres {
            geometry.push_sphere_f64(s.centre, s.radius, hint);
        }
        for p in &desc.planes {
            geometry.push_plane(p.point.as_vec3(), p.normal.as_vec3());
        }
        geometry.set_accel(Accel::Auto);
        let spheres = geometry.spheres();
        let sphere_err: Vec<PointErr> = (0..spheres.len())
            .map(|i| match spheres.anchor(i) {
                Anchor::Centre => PointErr::compact(spheres.centre(i), spheres.radius(i)),
                Anchor::Surface => PointErr::anchored(spheres.anchor_point(i), spheres.radius(i)),
            })
            .collect();
        let prim_material = desc
            .spheres
            .iter()
            .map(|s| s.material)
            .chain(desc.planes.iter().map(|p| p.material))
            .collect();
        let mut scene = Scene {
            lights: Lights::default(),
            geometry,
            sphere_err,
            prim_material,
            prims: Vec::new(),
            material_params: desc.materials.iter().map(MaterialParams::of).collect(),
            desc,
        };
        scene.lights = Lights::new(&scene.light_descs(), scene.desc.spheres.len());
        let planes = scene.opaque_planes();
        let camera = &scene.desc.camera;
        let in_front = |k: &Cut| camera.starts_in_front_of(k.axis, k.offset);
        scene.lights.cut_by(&planes, in_front);
        scene.prims = scene.prim_records();
        scene
    }

    /// Every primitive's record, by id.
    fn prim_records(&self) -> Vec<PrimRecord> {
        let (spheres, planes) = (self.geometry.spheres(), self.geometry.planes());
        let spheres = (0..spheres.len()).map(|i| {
            let light = self.lights.of_sphere(i).map_or(-1, |j| j as i32);
            PrimRecord::sphere(
                spheres.centre(i),
                (1.0 / self.desc.spheres[i].radius) as f32,
                self.sphere_err[i],
                light,
                self.desc.spheres[i].material as i32,
            )
        });
        let planes = (0..planes.len()).map(|j| {
            PrimRecord::plane(
                planes.point(j),
                planes.normal(j),
                self.desc.planes[j].material as i32,
            )
        });
        spheres.chain(planes).collect()
    }

    /// The emitting spheres, as the lights see them.
    fn light_descs(&self) -> Vec<LightDesc> {
        let d = &self.desc;
        d.spheres
            .iter()
            .enumerate()
            .filter(|(_, s)| s.emission.max_element() > 0.0)
            .map(|(i, s)| LightDesc {
                // Light sent into an opaque light sphere is invisible to a camera outside
                // it (glass would let it out).
                outward_only: !matches!(d.materials[s.material], Material::Glass { .. })
                    && d.camera.starts_outside(s.centre, s.radius),
                err: self.sphere_err[i],
                ..LightDesc::new(i, s.centre, s.radius, s.emission)
            })
            .collect()
    }

    /// The planes light cannot pass (all but glass), as (point, normal), as the kernels
    /// store them.
    fn opaque_planes(&self) -> Vec<(DVec3, DVec3)> {
        let planes = self.geometry.planes();
        (0..planes.len())
            .filter(|&j| {
                let m = self.desc.planes[j].material;
                !matches!(self.desc.materials[m], Material::Glass { .. })
            })
            .map(|j| (planes.point(j).as_dvec3(), planes.normal(j).as_dvec3()))
            .collect()
    }

    /// The file it came from (for messages).
    pub fn file(&self) -> &str {
        &self.desc.file
    }

    /// The render settings the file gives (the command line may override them).
    pub fn settings(&self) -> &RenderSettings {
        &self.desc.render
    }

    pub fn camera(&self) -> &Camera {
        &self.desc.camera
    }

    /// Radiance of rays that leave the scene.
    pub fn background(&self) -> Vec3 {
        self.desc.background
    }

    pub fn materials(&self) -> &[Material] {
        &self.desc.materials
    }

    pub fn material_names(&self) -> &[String] {
        &self.desc.material_names
    }

    pub fn spheres(&self) -> &[SphereObj] {
        &self.desc.spheres
    }

    pub fn planes(&self) -> &[PlaneObj] {
        &self.desc.planes
    }

    /// The primitives as the kernels see them.
    pub fn geometry(&self) -> &Geometry {
        &self.geometry
    }

    /// Searches the spheres flat or through a hierarchy (every scene starts with
    /// [`Accel::Auto`]); returns the choice made. The image does not change.
    pub fn set_accel(&mut self, accel: Accel) -> Accel {
        self.geometry.set_accel(accel)
    }

    pub fn lights(&self) -> &Lights {
        &self.lights
    }

    /// Material of primitive `id`.
    #[inline]
    pub fn material_of(&self, id: u32) -> &Material {
        &self.desc.materials[self.prim_material[id as usize]]
    }

    /// The scene rendered at another image size (the camera's aspect follows, and what
    /// depends on it is derived again).
    pub fn with_size(mut self, width: u32, height: u32) -> Scene {
        let d = &mut self.desc;
        d.render.width = width;
        d.render.height = height;
        d.camera = d.camera.resized(width, height);
        Scene::new(self.desc)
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
        assert_eq!((s.settings().width, s.settings().height), (8, 6));
        assert_eq!(s.spheres().len(), 1);
        assert_eq!(s.planes()[0].normal, DVec3::Y, "normals are normalised");
        assert_eq!(s.lights().len(), 1);
        assert_eq!(s.geometry().len(), 2);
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
            Scene::parse(&src, "x.toml")
                .unwrap()
                .lights()
                .get(0)
                .outward_only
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
            Scene::parse(&src, "x.toml")
                .unwrap()
                .lights()
                .get(0)
                .outward_only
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
