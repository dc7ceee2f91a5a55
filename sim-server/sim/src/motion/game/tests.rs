//! What a game must look like, measured over seeded games: the ball mostly near robots, kicks
//! towards the goal the kicker attacks, robots on the field, and the ball speed and kick rate
//! in the ranges the parameters imply.

use nalgebra::Vector2;

use super::*;
use crate::field::is_inside_field;
use crate::rng::episode_rng;

const DT_S: f64 = 0.1;
/// Steps per game: 400 s, one thesis episode.
const STEPS: usize = 4000;
const GAMES: u64 = 8;

/// Per-step records of one game.
struct Played {
    balls_m: Vec<Vector2<f64>>,
    robots: Vec<[Pose2; NUM_ROBOTS]>,
    kicks: Vec<Kick>,
    in_play: Vec<bool>,
}

fn play(cfg: &GameSceneConfig, seed: u64) -> Played {
    let mut rng = episode_rng(seed, 0, 0);
    let mut scene = GameScene::new(cfg, DT_S, &mut rng);
    let mut played = Played { balls_m: vec![], robots: vec![], kicks: vec![], in_play: vec![] };
    for _ in 0..STEPS {
        let (ball_m, robots) = scene.step(cfg, DT_S, &mut rng);
        played.balls_m.push(ball_m);
        played.robots.push(robots);
        played.kicks.extend(scene.last_kick());
        played.in_play.push(scene.ball_in_play());
    }
    played
}

fn games() -> Vec<Played> {
    (0..GAMES).map(|seed| play(&GameSceneConfig::spec(), seed)).collect()
}

#[test]
fn the_same_stream_gives_the_same_game() {
    let cfg = GameSceneConfig::spec();
    let (a, b, c) = (play(&cfg, 5), play(&cfg, 5), play(&cfg, 6));
    assert_eq!((&a.balls_m, &a.robots, &a.kicks), (&b.balls_m, &b.robots, &b.kicks));
    assert_ne!(a.balls_m, c.balls_m);
}

#[test]
fn kick_off_puts_each_team_in_its_own_half_and_the_ball_on_the_centre_spot() {
    let cfg = GameSceneConfig::spec();
    for seed in 0..20 {
        let scene = GameScene::new(&cfg, DT_S, &mut episode_rng(seed, 1, 0));
        let (ball_m, robots) = scene.current();
        assert_eq!(ball_m, Vector2::new(4.5, 3.0));
        assert!(robots[..2].iter().all(|r| r.position_m.x < 4.5 && r.yaw_rad == 0.0));
        assert!(robots[2..].iter().all(|r| r.position_m.x > 4.5));
    }
}

#[test]
fn robots_stay_on_the_field_and_the_ball_mostly_near_them() {
    let mut near = 0;
    let mut steps = 0;
    for game in games() {
        for (ball_m, robots) in game.balls_m.iter().zip(&game.robots) {
            assert!(robots.iter().all(|r| is_inside_field(r.position_m) && r.yaw_rad.is_finite()));
            assert!(is_inside_field(*ball_m));
            let nearest_m = robots.iter().map(|r| (r.position_m - ball_m).norm()).fold(f64::INFINITY, f64::min);
            near += usize::from(nearest_m < 1.5);
            steps += 1;
        }
    }
    // Independent random walks put a robot within 1.5 m of the ball about 30 % of the time
    // (4 robots, 7 m^2 each of a 54 m^2 field); strikers chase it.
    let fraction = near as f64 / steps as f64;
    assert!(fraction > 0.6, "a robot within 1.5 m of the ball in {fraction:.3} of the steps");
}

#[test]
fn kicks_go_towards_the_goal_the_kicker_attacks() {
    let kicks: Vec<Kick> = games().into_iter().flat_map(|g| g.kicks).collect();
    assert!(kicks.len() > 100, "{} kicks", kicks.len());
    let mut within_3_sigma = 0;
    for kick in &kicks {
        let to_goal = attacked_goal_m(team_of(kick.robot)) - kick.from_m;
        let cos = kick.velocity_m_s.dot(&to_goal) / (kick.velocity_m_s.norm() * to_goal.norm());
        let off_deg = cos.clamp(-1.0, 1.0).acos().to_degrees();
        assert!(off_deg < 5.0 * 15.0, "kick {off_deg:.1} deg off the goal direction: {kick:?}");
        within_3_sigma += usize::from(off_deg < 3.0 * 15.0);
        let speed = kick.velocity_m_s.norm();
        assert!((1.5..=3.5).contains(&speed), "{speed} m/s");
    }
    let fraction = within_3_sigma as f64 / kicks.len() as f64;
    assert!(fraction > 0.98, "{fraction:.3} of the kicks within 45 deg (N(0, 15 deg): 0.997)");
    let teams_kick = |team| kicks.iter().any(|k| team_of(k.robot) == team);
    assert!(teams_kick(0) && teams_kick(1), "both teams kick");
}

#[test]
fn ball_speed_and_kick_rate_are_in_the_ranges_the_parameters_imply() {
    let cfg = GameSceneConfig::spec();
    let played = games();
    let minutes = (GAMES as usize * STEPS) as f64 * DT_S / 60.0;
    let kicks: usize = played.iter().map(|g| g.kicks.len()).sum();
    let kicks_per_min = kicks as f64 / minutes;
    // At most one kick per wait (>= 1 s) and roll (>= 1.5 / 0.6 = 2.5 s) per team: 2 teams x
    // 60 / 3.5 s = 34 per minute. At least one per wait (<= 3 s) plus the walk to where the
    // ball stops, at most the field's diagonal (10.8 m) at the slowest pace (0.2 m/s): 60 /
    // 57 s = 1.05 per minute.
    assert!((1.05..34.0).contains(&kicks_per_min), "{kicks_per_min:.2} kicks per minute");
    // Every metre the ball rolls comes from a kick: E[v^2] / (2 a) = (2.5^2 + 2^2 / 12) / 1.2 =
    // 5.49 m per kick, less when a ball leaves the field first.
    let mean_roll_m = (2.5_f64.powi(2) + 2.0_f64.powi(2) / 12.0) / (2.0 * cfg.ball_deceleration_m_s2);
    let implied_m_s = kicks_per_min / 60.0 * mean_roll_m;
    let mut rolled_m = 0.0;
    for game in &played {
        for (i, pair) in game.balls_m.windows(2).enumerate() {
            if game.in_play[i] && game.in_play[i + 1] {
                rolled_m += (pair[1] - pair[0]).norm();
            }
        }
    }
    let mean_speed_m_s = rolled_m / (minutes * 60.0);
    assert!(
        mean_speed_m_s <= implied_m_s * 1.05 && mean_speed_m_s >= implied_m_s * 0.5,
        "mean ball speed {mean_speed_m_s:.3} m/s, implied {implied_m_s:.3} m/s ({kicks_per_min:.2} kicks/min)"
    );
}

#[test]
fn robots_fall_and_lie_still() {
    let cfg = GameSceneConfig { fall_probability: 1.0, ..GameSceneConfig::spec() };
    let mut rng = episode_rng(0, 0, 0);
    let mut scene = GameScene::new(&cfg, DT_S, &mut rng);
    let (_, start) = scene.current();
    for _ in 0..49 {
        let (_, robots) = scene.step(&cfg, DT_S, &mut rng);
        assert_eq!(robots, start, "fallen robots lie still for at least 5 s");
    }
}

#[test]
fn validate_names_the_bad_key() {
    let bad = |edit: fn(&mut GameSceneConfig)| {
        let mut cfg = GameSceneConfig::spec();
        edit(&mut cfg);
        cfg.validate().unwrap_err().0
    };
    assert_eq!(GameSceneConfig::spec().validate(), Ok(()));
    assert_eq!(bad(|c| c.kick_speed_max_m_s = 1.0), "kick_speed_max_m_s");
    assert_eq!(bad(|c| c.fall_probability = 2.0), "fall_probability");
    assert_eq!(bad(|c| c.walk_speed_m_s = 0.0), "walk_speed_m_s");
    assert_eq!(bad(|c| c.goal_width_m = 7.0), "goal_width_m");
}
