//! Full-height plateaus (issue 9 §1): where the surface reaches the lid
//! (`h = 1`), a ray entering through the lid meets it at the entry point.
//!
//! The referee here shares nothing with the renderer but the stored texels and
//! the bilinear rule of design §1: it takes the *unclipped* world ray of each
//! pixel, clips it to the unit prism in f64 itself, decides the entry face
//! itself, applies design §6's entry rule in its own words (a ray entering
//! through a side wall strictly below the surface sees the solid's side, which
//! is not drawn: miss; the lid is at z = 1 ≥ every height, so a lid entry is
//! never below), and then samples `z − M` densely (16 samples per texel along
//! the ray, exact boundary points included). A pixel counts only where the
//! verdict is robust: a sample below the surface by more than `TOL`, or an
//! exact zero at an exactly placed boundary point (lid entry on a plateau,
//! floor exit on a 0-height texel); grazing rays within `TOL` are left out.

use view::{Camera, CameraSpec};

use view::cpu::trace_pixels;
use view::low_level::camera::world_to_prism;
use view::{Border, Surface};
use view::{MarchParams, Method, Skips};

const TOL: f64 = 1e-7;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Verdict {
    Outside,
    Hit,
    Miss,
    Unsure,
}

/// f64 bilinear `M(s, t)` of the stored texels (design §1).
fn m64(s: &Surface, u: f64, v: f64) -> f64 {
    let x = u * s.width as f64 - 0.5;
    let y = v * s.height as f64 - 0.5;
    let (i0, j0) = (x.floor(), y.floor());
    let (fx, fy) = (x - i0, y - j0);
    let (i0, j0) = (i0 as i64, j0 as i64);
    let t = |i, j| f64::from(s.texel(i, j));
    let top = t(i0, j0) + (t(i0 + 1, j0) - t(i0, j0)) * fx;
    let bot = t(i0, j0 + 1) + (t(i0 + 1, j0 + 1) - t(i0, j0 + 1)) * fx;
    top + (bot - top) * fy
}

/// The referee's verdict for the world ray `origin + τ·dir` (τ ≥ 0).
fn referee(s: &Surface, origin: [f32; 3], dir: [f32; 3]) -> Verdict {
    let k = [
        1.0,
        -(s.width as f64 / s.height as f64),
        1.0 / f64::from(s.depth),
    ];
    let o: [f64; 3] = std::array::from_fn(|i| f64::from(origin[i]) * k[i]);
    let d: [f64; 3] = std::array::from_fn(|i| f64::from(dir[i]) * k[i]);
    // Slab test in f64, remembering which face the ray enters and leaves by.
    let (mut t_in, mut t_out) = (0.0f64, f64::INFINITY);
    let (mut in_face, mut out_face) = (None::<(usize, f64)>, None::<(usize, f64)>);
    for a in 0..3 {
        if d[a] == 0.0 {
            if !(0.0..=1.0).contains(&o[a]) {
                return Verdict::Outside;
            }
            continue;
        }
        let (lo_face, hi_face) = if d[a] > 0.0 { (0.0, 1.0) } else { (1.0, 0.0) };
        let (t0, t1) = ((lo_face - o[a]) / d[a], (hi_face - o[a]) / d[a]);
        if t0 > t_in {
            t_in = t0;
            in_face = Some((a, lo_face));
        }
        if t1 < t_out {
            t_out = t1;
            out_face = Some((a, hi_face));
        }
    }
    // Also true when either is NaN.
    if t_in.partial_cmp(&t_out) != Some(std::cmp::Ordering::Less) {
        return Verdict::Outside;
    }
    let point = |t: f64, face: Option<(usize, f64)>| {
        let mut p: [f64; 3] = std::array::from_fn(|i| o[i] + t * d[i]);
        if let Some((a, v)) = face {
            p[a] = v;
        }
        p
    };
    let f = |p: [f64; 3]| p[2] - m64(s, p[0], p[1]);
    let entry = point(t_in, in_face);
    let f_in = f(entry);
    let through_lid = in_face.is_some_and(|(a, _)| a == 2);
    if through_lid {
        if f_in <= 0.0 {
            return Verdict::Hit; // z = 1 exactly and M = 1 there
        }
    } else if f_in < -TOL {
        return Verdict::Miss; // side wall (or eye) below the surface
    } else if f_in <= TOL {
        return Verdict::Unsure;
    }
    let len = t_out - t_in;
    let n = ((len * 16.0 * s.width.max(s.height) as f64).ceil() as usize).max(16);
    let mut grazed = false;
    for i in 1..=n {
        let (t, face) = if i == n {
            (t_out, out_face)
        } else {
            (t_in + len * i as f64 / n as f64, None)
        };
        let v = f(point(t, face));
        if v < -TOL || (face.is_some() && v <= 0.0) {
            return Verdict::Hit;
        }
        grazed |= v <= TOL;
    }
    if grazed {
        Verdict::Unsure
    } else {
        Verdict::Miss
    }
}

/// Counts, over a `size²` image, the pixels the referee hits robustly that
/// `method` misses, and the reverse; returns (robust referee hits, missed, extra).
fn compare(
    s: &Surface,
    angle: f32,
    size: u32,
    method: Method,
    params: &MarchParams,
) -> (usize, usize, usize) {
    let spec = CameraSpec::Orbit {
        angle_deg: angle,
        azimuth_deg: -60.0,
        distance: 1.6,
        fov_deg: 40.0,
    };
    let cam = Camera::new(&spec, s.width, s.height, s.depth, size, size).unwrap();
    let recs = trace_pixels(s, &cam, method, params);
    let _ = world_to_prism; // the referee derives its own scaling (design §1)
    let (mut hits, mut missed, mut extra) = (0, 0, 0);
    for (i, r) in recs.iter().enumerate() {
        let (px, py) = ((i as u32) % size, (i as u32) / size);
        let (o, d) = cam.pixel_ray(px, py, size, size);
        match referee(s, o, d) {
            Verdict::Hit => {
                hits += 1;
                missed += (!r.hit) as usize;
            }
            Verdict::Miss => extra += r.hit as usize,
            Verdict::Outside | Verdict::Unsure => {}
        }
    }
    (hits, missed, extra)
}

fn map(w: usize, h: usize, border: Border, f: impl Fn(usize, usize) -> f32) -> Surface {
    let heights = (0..w * h).map(|k| f(k % w, k / w)).collect();
    // With the maximum pyramid, for maxmip (the other methods ignore it).
    Surface::from_heights(w, h, border, heights, 0.1).with_maxmip()
}

fn plateau_maps() -> Vec<(&'static str, Surface)> {
    let n = 48;
    let mut v = vec![
        ("whole map at 1", map(n, n, Border::Wrap, |_, _| 1.0)),
        (
            "large plateau",
            map(n, n, Border::Clamp, |i, j| {
                if (8..40).contains(&i) && (10..36).contains(&j) {
                    1.0
                } else {
                    0.3
                }
            }),
        ),
        (
            "single texel at 1",
            map(n, n, Border::Wrap, |i, j| {
                if (i, j) == (20, 20) {
                    1.0
                } else {
                    0.2
                }
            }),
        ),
    ];
    for border in [Border::Wrap, Border::Clamp] {
        v.push((
            if border == Border::Wrap {
                "border plateau (wrap)"
            } else {
                "border plateau (clamp)"
            },
            map(
                n,
                n,
                border,
                |i, j| if i < 12 || j >= 40 { 1.0 } else { 0.4 },
            ),
        ));
    }
    v
}

fn methods() -> Vec<(Method, MarchParams)> {
    let p = |k| MarchParams::new(200.0, 8, k).unwrap();
    vec![
        (Method::Exact, p(Skips::Count(0))),
        (Method::Linear, p(Skips::Count(0))),
        (Method::Relief, p(Skips::Count(0))),
        (Method::Pom, p(Skips::Count(0))),
        (Method::Zones, p(Skips::Count(0))),
        (Method::MaxMip, p(Skips::Count(0))),
    ]
}

/// Every method hits every pixel the referee hits on plateau maps at 0° and
/// 40°, and hits nothing the referee misses. (Before the entry point was put
/// exactly on the lid, lid entries at z ≈ 1 − 2⁻¹⁹ were "below" a full-height
/// surface and discarded: the whole-map case lost most of its pixels.)
#[test]
fn plateau_rays_through_the_lid_hit() {
    for (name, s) in plateau_maps() {
        for angle in [0.0f32, 40.0] {
            for (method, params) in methods() {
                let (hits, missed, extra) = compare(&s, angle, 64, method, &params);
                assert!(
                    hits > 100,
                    "{name} {angle}°: only {hits} robust referee hits"
                );
                assert_eq!(
                    (missed, extra),
                    (0, 0),
                    "{name} at {angle}°, {}: {missed} of {hits} referee hits missed, {extra} extra hits",
                    method.name()
                );
            }
        }
    }
}

/// The shipped cube depth map (rim at h = 1) through mapgen, at 0° and 40°:
/// the `mapview` default method and the exact oracle hit every ray the
/// referee hits (issue 9: 4.5% of the prism's pixels were holes at 96²).
#[test]
fn cube_sample_has_no_holes() {
    let tmp = tempfile::tempdir().unwrap();
    let src =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../testdata/cube_depth.png");
    let out = tmp.path().join("cube");
    let mut opts = mapgen::BuildOptions::default();
    opts.decode.invert = true;
    opts.maps.push(mapgen::MapKind::MaxMip);
    mapgen::build(&src, &out, &opts, &|_| {}).unwrap();
    let s = view::load_surface(&out, None).unwrap();
    let zones = MarchParams::new(75.0, 8, Skips::UntilNoProgress).unwrap();
    for angle in [0.0f32, 40.0] {
        for (method, params) in [
            (Method::Exact, zones),
            (Method::Zones, zones),
            (Method::MaxMip, zones),
        ] {
            let (hits, missed, extra) = compare(&s, angle, 96, method, &params);
            assert!(
                hits > 1000,
                "cube {angle}°: only {hits} robust referee hits"
            );
            assert_eq!(
                (missed, extra),
                (0, 0),
                "cube at {angle}°, {}: {missed} of {hits} referee hits missed, {extra} extra",
                method.name()
            );
        }
    }
}
