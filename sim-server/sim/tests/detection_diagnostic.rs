//! Why a baseline scores what it scores under the detection model (issue 13): the head's
//! angular speed at each frame, detection rates against blur and range, how long robots go
//! undetected, where the robots are, and the confidence while the ball is tracked. It plays
//! exactly the games (and policy streams) of `lookout-worker baselines --seed 1000000` and
//! prints; it asserts nothing, so it is ignored by default:
//!
//! ```sh
//! cargo test --release --locked -p lookout-sim --test detection_diagnostic -- --ignored --nocapture
//! ```
//! `DIAG_GAMES` (default 20) sets the number of games.

use std::sync::Arc;

use lookout_sim::{episode_rng, BaselineKind, EnvConfig, ObservationOut, Profile, SoccerEnv};

/// The evaluation's policy stream salt (`baselines::POLICY_STREAM_SALT`), so the policies
/// draw what they draw in `evaluate_baseline`.
const POLICY_STREAM_SALT: u64 = 0x706F_6C69_6379;
/// The evaluation games' seed (`lookout eval`'s default).
const SEED: u64 = 1_000_000;

/// Counts in bins with upper edges `edges` (the last bin is open).
struct Hist {
    edges: &'static [f64],
    counts: Vec<u64>,
}

impl Hist {
    fn new(edges: &'static [f64]) -> Self {
        Self { edges, counts: vec![0; edges.len() + 1] }
    }
    fn bin(&self, x: f64) -> usize {
        self.edges.iter().position(|&e| x < e).unwrap_or(self.edges.len())
    }
    fn add(&mut self, x: f64) {
        let i = self.bin(x);
        self.counts[i] += 1;
    }
    fn label(&self, i: usize) -> String {
        let lo = if i == 0 { 0.0 } else { self.edges[i - 1] };
        match self.edges.get(i) {
            Some(hi) => format!("[{lo},{hi})"),
            None => format!("[{lo},inf)"),
        }
    }
    fn shares(&self, name: &str) {
        let total = self.counts.iter().sum::<u64>().max(1) as f64;
        let bins: Vec<String> = (0..self.counts.len())
            .map(|i| format!("{} {:.3}", self.label(i), self.counts[i] as f64 / total))
            .collect();
        println!("{name}: {}", bins.join(" "));
    }
}

/// In-view steps and detections per bin.
struct Rates {
    in_view: Hist,
    detected: Hist,
}

impl Rates {
    fn new(edges: &'static [f64]) -> Self {
        Self { in_view: Hist::new(edges), detected: Hist::new(edges) }
    }
    fn add(&mut self, x: f64, hit: bool) {
        self.in_view.add(x);
        if hit {
            self.detected.add(x);
        }
    }
    fn print(&self, name: &str) {
        let total = self.in_view.counts.iter().sum::<u64>().max(1) as f64;
        let bins: Vec<String> = (0..self.in_view.counts.len())
            .map(|i| {
                let n = self.in_view.counts[i];
                format!("{} {:.3}/{:.3}", self.in_view.label(i), n as f64 / total, self.detected.counts[i] as f64 / n.max(1) as f64)
            })
            .collect();
        println!("{name} (share of in-view steps / detection rate): {}", bins.join(" "));
    }
}

const SPEED_EDGES: &[f64] = &[0.5, 1.0, 2.0, 4.0, 6.0, 8.0, 10.0, 11.0];
const RATIO_EDGES: &[f64] = &[0.25, 0.5, 0.75, 1.0];
const RANGE_EDGES: &[f64] = &[1.0, 2.0, 3.0, 4.0, 6.0];

fn diagnose(kind: BaselineKind, profile: Profile, games: u64) {
    let cfg = Arc::new(EnvConfig::preset("position_base", profile).unwrap());
    let mut speeds = Vec::new();
    let mut speed_hist = Hist::new(SPEED_EDGES);
    let mut robot_by_speed = Rates::new(SPEED_EDGES);
    let mut robot_by_ratio = Rates::new(RATIO_EDGES);
    let mut robot_by_range = Rates::new(RANGE_EDGES);
    let mut ball_by_ratio = Rates::new(RATIO_EDGES);
    let mut robot_distance = Hist::new(RANGE_EDGES);
    let mut ball_distance = Hist::new(RANGE_EDGES);
    let mut gaps: Vec<u32> = Vec::new();
    let (mut steps, mut ball_conf, mut robot_conf, mut known_robots) = (0u64, 0.0, 0.0, 0u64);
    let (mut tracked_steps, mut tracked_robot_conf) = (0u64, 0.0);
    let mut conf_by_robot = [0.0; 4];
    let (mut ball_refreshes, mut phantom_refreshes) = (0u64, 0u64);
    let detection = cfg.detection.clone();
    for game in 0..games {
        let mut env = SoccerEnv::new(Arc::clone(&cfg), Arc::from(vec![]), SEED, game).unwrap();
        let mut policy = kind.policy(episode_rng(SEED ^ POLICY_STREAM_SALT, game, 0));
        policy.reset();
        let mut obs = vec![0.0; env.layout().dim()];
        let mut action = [0.0f32; 2];
        let mut last_detection = [None::<u32>; 3];
        loop {
            policy.act(&env.view(), &mut action);
            let outcome = env.step_capped(&action, policy.speed_cap_rad_s(), ObservationOut { vec: &mut obs, maps: None });
            let v = env.view();
            let [pan_rad_s, tilt_rad_s] = v.neck_velocity_rad_s();
            let w = pan_rad_s.hypot(tilt_rad_s);
            speeds.push(w);
            speed_hist.add(w);
            let pose = v.camera_pose();
            let blur_px = w * detection.exposure_s * detection.focal_length_px;
            let centre = pose.optical_centre_m();
            let range = |x: f64, y: f64| (x - centre.x).hypot(y - centre.y).hypot(centre.z);
            let wm = v.world_model();
            let agent = v.robots()[0];
            steps += 1;
            ball_conf += wm.ball.confidence;
            robot_conf += wm.mean_robot_confidence();
            if wm.ball.confidence >= 0.5 {
                tracked_steps += 1;
                tracked_robot_conf += wm.mean_robot_confidence();
            }
            for (slot, &robot) in v.slot_robot().iter().enumerate() {
                let p = v.robots()[robot];
                let estimate = &wm.robots[slot];
                // Confidence 1 after a step means a detection in it (SPEC 5, 12.1).
                let hit = estimate.confidence == 1.0;
                conf_by_robot[robot] += estimate.confidence;
                known_robots += u64::from(estimate.confidence > 0.0);
                robot_distance.add((p.x_m - agent.x_m).hypot(p.y_m - agent.y_m));
                if v.robot_visible()[slot] {
                    let r = range(p.x_m, p.y_m);
                    let size_px = detection.focal_length_px * detection.robot_size_m / r;
                    robot_by_speed.add(w, hit);
                    robot_by_ratio.add(blur_px / size_px, hit);
                    robot_by_range.add(r, hit);
                }
                if hit {
                    if let Some(last) = last_detection[slot] {
                        gaps.push(v.step_index() - last);
                    }
                    last_detection[slot] = Some(v.step_index());
                }
            }
            let b = v.ball_m();
            if wm.ball.confidence == 1.0 {
                // A refresh more than 1 m off the ball (over 3 sigma of a detection up to
                // 5 m) is a phantom.
                ball_refreshes += 1;
                phantom_refreshes += u64::from((wm.ball.position_m - b).norm() > 1.0);
            }
            ball_distance.add((b.x - agent.x_m).hypot(b.y - agent.y_m));
            if v.ball_visible() {
                let size_px = detection.focal_length_px * detection.ball_size_m / range(b.x, b.y);
                ball_by_ratio.add(blur_px / size_px, wm.ball.confidence == 1.0);
            }
            if outcome.done() {
                break;
            }
        }
    }
    let n = steps as f64;
    speeds.sort_by(f64::total_cmp);
    let q = |f: f64| speeds[((speeds.len() - 1) as f64 * f) as usize];
    gaps.sort_unstable();
    let g = |f: f64| gaps[((gaps.len() - 1) as f64 * f) as usize];
    println!("=== {} ({} profile, position_base, {games} games, seed {SEED})", kind.name(), profile.name());
    println!(
        "head speed |(dpan, dtilt)|/dt, rad/s: mean {:.2}, p10 {:.2}, p25 {:.2}, median {:.2}, p75 {:.2}, p90 {:.2}, max {:.2}",
        speeds.iter().sum::<f64>() / n,
        q(0.1),
        q(0.25),
        q(0.5),
        q(0.75),
        q(0.9),
        q(1.0)
    );
    speed_hist.shares("head speed, share of steps");
    robot_by_speed.print("robots by head speed rad/s");
    robot_by_ratio.print("robots by blur/size b/s");
    robot_by_range.print("robots by range m");
    ball_by_ratio.print("ball by blur/size b/s");
    let in_view = |r: &Rates| r.in_view.counts.iter().sum::<u64>() as f64;
    let detected = |r: &Rates| r.detected.counts.iter().sum::<u64>() as f64;
    println!(
        "per step: robots in view {:.3}, detected {:.3}; ball in view {:.3}, detected {:.3}",
        in_view(&robot_by_ratio) / n,
        detected(&robot_by_ratio) / n,
        in_view(&ball_by_ratio) / n,
        detected(&ball_by_ratio) / n
    );
    println!(
        "ball estimate refreshed in {:.4} of the steps, {:.3} of those by a phantom (> 1 m off the ball)",
        ball_refreshes as f64 / n,
        phantom_refreshes as f64 / ball_refreshes.max(1) as f64
    );
    println!(
        "steps between detections of a robot: mean {:.1}, median {}, p90 {}, share >= 100 (confidence reached 0) {:.3}",
        gaps.iter().map(|&x| f64::from(x)).sum::<f64>() / gaps.len() as f64,
        g(0.5),
        g(0.9),
        gaps.iter().filter(|&&x| x >= 100).count() as f64 / gaps.len() as f64
    );
    println!(
        "mean confidence: ball {:.3}, robots {:.3} (by robot: team-mate {:.3}, opponents {:.3} {:.3}); robot-steps with confidence > 0: {:.3}",
        ball_conf / n,
        robot_conf / n,
        conf_by_robot[1] / n,
        conf_by_robot[2] / n,
        conf_by_robot[3] / n,
        known_robots as f64 / (3.0 * n)
    );
    println!(
        "steps with ball confidence >= 0.5 (track-search tracks): {:.3}; mean robot confidence then {:.3}",
        tracked_steps as f64 / n,
        tracked_robot_conf / tracked_steps.max(1) as f64
    );
    robot_distance.shares("observed robots' distance from the agent m");
    ball_distance.shares("ball's distance from the agent m");
}

#[test]
#[ignore = "a diagnostic that prints; run with --ignored --nocapture"]
fn detection_diagnostic() {
    let games = std::env::var("DIAG_GAMES").ok().and_then(|s| s.parse().ok()).unwrap_or(20);
    for profile in [Profile::Game, Profile::Thesis] {
        for kind in [BaselineKind::Random, BaselineKind::TrackSearch, BaselineKind::StaticPattern] {
            diagnose(kind, profile, games);
        }
    }
}
