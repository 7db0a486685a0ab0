use nalgebra::Point3;
use ultrapose_turbulence::space::*;
fn main() {
    let k = SpaceKernel::exponential(0.6).unwrap();
    let a = Ray::new(Point3::new(-0.4810542842848706, -0.11550811105098857, 0.11125869450218473), Point3::new(1.4698901911282487, -0.9503768052061523, -0.6285877197518566));
    let b = Ray::new(Point3::new(-0.5106218174693069, -0.09435203628862675, 0.12219171512671903), Point3::new(1.4408335570777688, -0.9301895951582655, -0.6167326594360834));
    let ar = Ray::new(a.microphone, a.sender);
    for (x, y) in [(a, b), (ar, b), (b, a), (b, ar)] {
        println!("{:?}", p_ii_with_tolerance(&k, &x, &y, 1e-12));
        println!("{:?}", p_ii_nested(&k, &x, &y, 1e-13));
    }
}
