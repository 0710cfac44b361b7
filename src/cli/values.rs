//! clap value parsers for the library's enums: the names and help texts the command line
//! shows, kept here so that the library does not depend on clap.

use clap::ValueEnum;
use clap::builder::PossibleValue;

use neumann_kernels::Accel;

use crate::integrator::Method;
use crate::integrator::mis::MisMode;
use crate::material::Sampling;
use crate::tools::bench::{Kernel, RayKind};
use crate::tools::curve::XAxis;
use crate::tracer::Backend;

/// Implements [`ValueEnum`] for a library enum: each variant with its name and help text.
macro_rules! value_enum {
    ($ty:ident { $($variant:ident => $name:literal: $help:literal,)+ }) => {
        impl ValueEnum for $ty {
            fn value_variants<'a>() -> &'a [Self] {
                &[$($ty::$variant),+]
            }

            fn to_possible_value(&self) -> Option<PossibleValue> {
                Some(match self {
                    $($ty::$variant => PossibleValue::new($name).help($help),)+
                })
            }
        }
    };
}

value_enum!(Backend {
    Scalar => "scalar": "One ray at a time (the reference)",
    Packet => "packet": "Eight rays per SIMD packet",
    Wide => "wide": "One ray against eight primitives per SIMD step",
});

/// `--accel`: the kernels' [`Accel`] (a type of another crate, hence the wrapper).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct AccelArg(pub Accel);

impl ValueEnum for AccelArg {
    fn value_variants<'a>() -> &'a [Self] {
        &[
            AccelArg(Accel::Auto),
            AccelArg(Accel::Flat),
            AccelArg(Accel::Bvh),
        ]
    }

    fn to_possible_value(&self) -> Option<PossibleValue> {
        let help = match self.0 {
            Accel::Flat => "Every ray against every sphere, eight at a time".to_string(),
            Accel::Bvh => "A bounding volume hierarchy of eight-wide nodes over the spheres".into(),
            Accel::Auto => format!(
                "The hierarchy from {} spheres up (the measured crossover), the flat list below",
                Accel::CROSSOVER
            ),
        };
        Some(PossibleValue::new(self.0.name()).help(help))
    }
}

value_enum!(Method {
    Pt => "pt": "Path tracing: camera → light, next-event estimation + BSDF sampling by MIS",
    Lt => "lt": "Light tracing: light → camera, every non-specular vertex splatted to the camera",
    Bdpt => "bdpt": "Bidirectional path tracing: every join of a light and a camera subpath, MIS-weighted",
});

value_enum!(MisMode {
    Power => "power": "Veach's power heuristic, exponent 2",
    Balance => "balance": "Veach's balance heuristic",
    Uniform => "uniform": "Every strategy that can make the path weighs the same (the paper's weighting)",
});

value_enum!(Sampling {
    Importance => "importance": "Cosine for diffuse, the Gaussian lobe for glossy",
    Uniform => "uniform": "Uniform over the hemisphere (the paper's first, failing, estimator)",
});

value_enum!(RayKind {
    Coherent => "coherent": "Primary rays of a pinhole camera, in scanline order (neighbours in a packet are close)",
    Random => "random": "Random origins in the cube, uniformly random directions",
});

value_enum!(Kernel {
    Closest => "closest": "Closest hit (t and primitive id), rays unbounded",
    Any => "any": "Any hit (occlusion) on segments of random length, as shadow rays are",
});

value_enum!(XAxis {
    Time => "time": "Render time in seconds",
    Spp => "spp": "Samples per pixel",
});

#[cfg(test)]
mod tests {
    use super::*;

    /// Every variant's command-line name is the name the library gives it (which the JSON
    /// outputs and messages use), so the two cannot drift apart.
    #[test]
    fn command_line_names_are_the_library_names() {
        fn names<T: ValueEnum>(name: fn(&T) -> &'static str) {
            for v in T::value_variants() {
                let p = v.to_possible_value().expect("every variant is named");
                assert_eq!(p.get_name(), name(v));
            }
        }
        names::<Backend>(|b| b.name());
        names::<Method>(|m| m.name());
        names::<Kernel>(|k| k.name());
        names::<RayKind>(|r| r.name());
    }
}
