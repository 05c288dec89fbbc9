//! The strongly reflecting test index and the bound it sets on absorbed
//! fractions that rest on PLIC planes, shared by the tracer's unit tests
//! and the sphere test (`tests/optics_sphere.rs`, which includes this file).

use super::RefractiveIndex;

/// A strongly reflecting index whose absorptance varies strongly with angle
/// (A(0) = 0.0237, A(60) = 0.0285, +1.44 % per degree at 60 deg against
/// titanium's +0.33 %): makes the angle tests sensitive to the normals.
pub const GLOSSY: RefractiveIndex = RefractiveIndex { n: 0.3, k: 7.0 };

/// Relative bound on an absorbed fraction that rests on PLIC planes of
/// inclined surfaces. Titanium: 1 %. The glossy index: 3 %, since Youngs'
/// normals of the tests' exact planes are off by up to about 2 deg (the
/// unit test `youngs_normals_of_the_test_planes`) and its A changes by
/// 1.44 % per degree at 60 deg.
pub fn plic_bound(index: RefractiveIndex) -> f64 {
    if index == GLOSSY {
        0.03
    } else {
        0.01
    }
}
