//! simoun's Farneback flow against OpenCV's `calcOpticalFlowFarneback` on rendered
//! DMControl frames: the same grey frames go to both, and the flow fields must agree
//! within the tolerance docs/performance.md states.

use rand::{Rng, SeedableRng, rngs::StdRng};
use simoun_envs::dmc::{DmcConfig, DmcEnv, task_info};
use simoun_envs::optical_flow::{FarnebackParams, FlowField, GreyImage, farneback};
use simoun_envs::{Env, Observation};
use simoun_tests::{run_python, scratch_dir};

const FRAMES: usize = 16;

/// `FRAMES` grey frames of `task` under random actions, one per agent step (the task's
/// default action repeat, 8 control steps for cartpole; 84x84, the paper's frame size),
/// after 20 control steps so that things move.
fn grey_frames(task: &str) -> (Vec<Vec<u8>>, usize) {
    let mut env = DmcEnv::new(&DmcConfig::pixels(task)).unwrap();
    let dim = env.spec().action.dim;
    let mut rng = StdRng::seed_from_u64(5);
    let mut obs = env.reset(Some(11)).unwrap();
    let mut frames = Vec::new();
    let repeat = task_info(task).unwrap().default_action_repeat;
    for t in 0..20 + repeat * FRAMES {
        if t >= 20 && t % repeat == 0 && frames.len() < FRAMES {
            let Observation::Pixels(p) = &obs else {
                panic!("pixels")
            };
            frames.push(GreyImage::grey_bytes_of_rgb(p.latest(), p.width, p.height));
        }
        let action: Vec<f32> = (0..dim).map(|_| rng.random_range(-1.0..=1.0)).collect();
        obs = env.step(&action).unwrap().observation;
    }
    let Observation::Pixels(p) = &obs else {
        panic!("pixels")
    };
    (frames, p.width)
}

#[test]
fn farneback_flow_matches_opencv_on_dmcontrol_frames() {
    let dir = scratch_dir("farneback");
    let mut report = Vec::new();
    for task in [
        "cartpole-swingup",
        "cheetah-run",
        "walker-walk",
        "finger-spin",
    ] {
        let (frames, side) = grey_frames(task);
        let bytes: Vec<u8> = frames.concat();
        let input = dir.join(format!("{task}.u8"));
        let output = dir.join(format!("{task}.f32"));
        std::fs::write(&input, &bytes).unwrap();
        run_python(
            "farneback_reference.py",
            &[
                input.to_str().unwrap(),
                &FRAMES.to_string(),
                &side.to_string(),
                &side.to_string(),
                output.to_str().unwrap(),
            ],
        );
        let reference: Vec<f32> = std::fs::read(&output)
            .unwrap()
            .chunks(4)
            .map(|b| f32::from_le_bytes(b.try_into().unwrap()))
            .collect();
        let per = 2 * side * side;
        assert_eq!(reference.len(), (FRAMES - 1) * per);
        let (mut mean_sum, mut worst, mut magnitude, mut fastest) = (0.0, 0.0f64, 0.0, 0.0f64);
        for i in 0..FRAMES - 1 {
            let image = |f: &[u8]| GreyImage::from_bytes(f, side, side);
            let ours = farneback(
                &image(&frames[i]),
                &image(&frames[i + 1]),
                &FarnebackParams::default(),
            );
            let theirs = FlowField {
                width: side,
                height: side,
                data: reference[i * per..(i + 1) * per].to_vec(),
            };
            let (mean, max) = ours.endpoint_error(&theirs);
            mean_sum += mean;
            worst = worst.max(max);
            let (mean_motion, most) = theirs.endpoint_error(&FlowField::zeros(side, side));
            magnitude += mean_motion;
            fastest = fastest.max(most);
        }
        let n = (FRAMES - 1) as f64;
        report.push(format!(
            "{task}: |flow| mean {:.3} px, largest {:.2} px; endpoint error mean {:.2e} px, \
             largest {:.2e} px",
            magnitude / n,
            fastest,
            mean_sum / n,
            worst
        ));
        assert!(fastest > 0.5, "the frames move: {report:?}");
        assert!(mean_sum / n < 1e-4, "{report:?}");
        assert!(worst < 1e-2, "{report:?}");
    }
    println!("{}", report.join("\n"));
    std::fs::remove_dir_all(dir).unwrap();
}

/// The flow wrapper's planes are the quantised flow between its own consecutive RGB
/// frames, zero at each episode's start (also at a reset within a run), and the RGB
/// planes are the inner env's frames untouched.
#[test]
fn flow_planes_are_the_quantised_flow_of_consecutive_frames() {
    use simoun_envs::optical_flow::{FLOW_ZERO_BYTE, flow_planes};
    use simoun_envs::wrappers::{ActionRepeat, FrameStack, OpticalFlowPlanes};
    let make = || {
        ActionRepeat::new(
            DmcEnv::new(&DmcConfig::pixels("cartpole-swingup")).unwrap(),
            8,
        )
        .unwrap()
    };
    let mut plain = make();
    let mut env = FrameStack::new(
        OpticalFlowPlanes::new(make(), FarnebackParams::default()).unwrap(),
        3,
    )
    .unwrap();
    let simoun_envs::ObservationKind::Pixels {
        channels, frames, ..
    } = env.spec().observation
    else {
        panic!("pixels")
    };
    assert_eq!((channels, frames), (5, 3));
    let mut rng = StdRng::seed_from_u64(2);
    for episode in 0..2 {
        let first = env.reset(Some(episode)).unwrap();
        let plain_first = plain.reset(Some(episode)).unwrap();
        let (p, q) = (first.pixels().unwrap(), plain_first.pixels().unwrap());
        let n = p.height * p.width;
        for f in 0..3 {
            assert_eq!(&p.frame(f)[..3 * n], q.latest(), "RGB untouched");
            assert!(
                p.frame(f)[3 * n..].iter().all(|&b| b == FLOW_ZERO_BYTE),
                "no flow at a start"
            );
        }
        let mut previous = q.latest().to_vec();
        let mut moved = 0usize;
        for _ in 0..6 {
            let action = [rng.random_range(-1.0..=1.0f32)];
            let obs = env.step(&action).unwrap().observation;
            let rgb = plain.step(&action).unwrap().observation;
            let (p, q) = (obs.pixels().unwrap(), rgb.pixels().unwrap());
            let newest = p.latest();
            assert_eq!(&newest[..3 * n], q.latest());
            let grey = |f: &[u8]| {
                GreyImage::from_bytes(
                    &GreyImage::grey_bytes_of_rgb(f, p.width, p.height),
                    p.width,
                    p.height,
                )
            };
            let expected = flow_planes(&farneback(
                &grey(&previous),
                &grey(q.latest()),
                &FarnebackParams::default(),
            ));
            assert_eq!(&newest[3 * n..], &expected[..], "the newest frame's flow");
            moved += expected.iter().filter(|&&b| b != FLOW_ZERO_BYTE).count();
            previous = q.latest().to_vec();
        }
        assert!(moved > 100, "cartpole moves: {moved} non-zero flow bytes");
    }
}
